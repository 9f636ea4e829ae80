# prix-tiny on a 2-core CPU in minutes (the demo). The official losses with these CPU-budget changes
# (docs/training.md, "Why the official recipe does not learn in minutes"):
#  * trajectory_cls_weight 200 (official 10): at initialisation the status and image reach the
#    planner head ~100x attenuated; with the official weight, 1k steps leave the plan
#    input-independent (mode classification stuck at its prior). A strong mode-classification
#    signal makes the trunk carry the command, speed and scene to the head within minutes.
#  * trajectory_reg_weight 48 (official 8): keeps the regression from drowning under the 20x
#    classification weight (official ratio reg/cls 0.8, here 0.24). With 8 the modes were chosen
#    well but refined coarsely: on curves the plan ran ~5 m too far along the arc at the scene's
#    speed and left the road (DAC). Seed-2 demo world, 15 epochs: reg 8 / 24 / 48 / 80 / 160 scored
#    79.2 / 81.8 / 84.4 / 83.5 / 70.1 PDMS (160 starves the mode choice). docs/training.md.
#  * diffusion_t_max 11 (official 50): train on anchors noised about as much as inference noises
#    them (t = 8, denoising steps labelled 10 and 0), which lowers the regression's noise floor
#    from ~0.95 m to ~0.6 m. It must exceed 10 so that the first inference step's timestep label
#    is one the time embedding has seen.
#  * lr_mults 10 on _status_encoding / _keyval_embedding: the raw status vector is dominated by
#    the speed (~10 m/s) while the command one-hot and lateral acceleration are ~1; Adam moves a
#    weight by at most ~lr per step, so in 1k steps the command never grew into the status token
#    and prix-tiny planned the same path for "left" and "right" (docs/training.md). With the
#    multiplier it follows the command. (prix-tiny.yaml's status_scale does the same for the
#    lateral acceleration, which the multiplier alone did not reach.)
#  * 18 epochs: the demo must finish in 15 minutes on a machine 1.7x slower than the 2-core dev
#    box, i.e. in ~8.8 min here. The demo trains on 2 processes x 4 (the global batch stays 8;
#    `prix demo --procs`), 35-58 samples/s depending on the day, 14-24 s per epoch of the curated
#    world's ~825 training scenes. Margin over the blind MLP at demo seeds 0-4: 15 epochs
#    +15.3 / +11.0 / +11.5 / +12.6 / +9.1, 18 epochs +14.6 / +13.0 / +11.5 / +12.5 / +10.4, and at
#    the fresh seeds 5 / 6 +9.5 / +11.3 (docs/training.md, "Eighteen epochs").
epochs: 18
batch_size: 8
seed: 0
val_every_epochs: 5
checkpoint_every_epochs: 1
log_every_steps: 5
max_steps_per_epoch: 0
mixed_precision: false
sync_batchnorm: false   # several processes: BatchNorm statistics over the global batch (docs/training.md)
per_sample_rng: true    # noise / timesteps / dropout per sample, the same at any world size
diffusion_t_max: 11
anchors: ""
optimizer:
  lr: 1.0e-3
  weight_decay: 1.0e-4
  betas: [0.9, 0.999]
  eps: 1.0e-8
  encoder_lr_mult: 1.0
  encoder_prefix: "_backbone.encoder."
  lr_mults: {"_status_encoding.": 10.0, "_keyval_embedding.": 10.0}
  grad_clip_norm: 5.0
  grad_accum_steps: 1
schedule:
  type: warmup_cos
  warmup_epochs: 1
  cosine_epochs: 0       # = epochs
  min_lr: 1.0e-5
  milestones: [8]
  gamma: 0.1
loss:
  trajectory_weight: 12.0
  agent_class_weight: 10.0
  agent_box_weight: 1.0
  bev_semantic_weight: 14.0
  trajectory_cls_weight: 200.0
  trajectory_reg_weight: 48.0
  focal_gamma: 2.0
  focal_alpha: 0.25
data:
  num_workers: 2
  prefetch_batches: 1
  feature_cache: ""
  # Class-balanced sampling by command (left, straight, right, unknown); [2, 1, 2, 1] fixed the
  # turns at seed 4 but lost 1-4 PDMS overall at seeds 1, 2, 4 (docs/training.md): off.
  command_repeats: [1, 1, 1, 1]
