# The recipe the PRIX paper states (spec §7, §12.1 item 9).
epochs: 100
batch_size: 64
seed: 0
val_every_epochs: 1
checkpoint_every_epochs: 1
log_every_steps: 10
max_steps_per_epoch: 0
mixed_precision: false
anchors: ""
optimizer:
  lr: 1.0e-5
  weight_decay: 1.0e-3
  betas: [0.9, 0.999]
  eps: 1.0e-8
  encoder_lr_mult: 0.5   # really applied to _backbone.encoder.*
  encoder_prefix: "_backbone.encoder."
  grad_clip_norm: 0.0
  grad_accum_steps: 1
schedule:
  type: multistep
  warmup_epochs: 0
  cosine_epochs: 0
  min_lr: 0.0
  milestones: [70]
  gamma: 0.1
loss:
  trajectory_weight: 12.0
  agent_class_weight: 10.0
  agent_box_weight: 1.0
  bev_semantic_weight: 14.0
  trajectory_cls_weight: 10.0
  trajectory_reg_weight: 8.0
  focal_gamma: 2.0
  focal_alpha: 0.25
data:
  num_workers: 4
  prefetch_batches: 1
  feature_cache: ""
