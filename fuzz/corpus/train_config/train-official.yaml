# The official PRIX code's recipe (spec §7, maxiuw/prix @ 29418161), as it behaves.
epochs: 100              # the cosine assumes 100 (default_training.yaml says 24, overridden in practice)
batch_size: 64           # per GPU; 8 GPUs in the paper -> 512 global
seed: 0
val_every_epochs: 1
checkpoint_every_epochs: 1
log_every_steps: 10
max_steps_per_epoch: 0
mixed_precision: true    # Lightning "16-mixed" (fp16 + loss scaling); here bf16 autocast, CPU or CUDA
anchors: ""
optimizer:
  lr: 6.0e-4
  weight_decay: 1.0e-4
  betas: [0.9, 0.999]
  eps: 1.0e-8
  encoder_lr_mult: 1.0   # the code's 0.5 group matches no parameter, so effectively 1.0
  encoder_prefix: "_backbone.encoder."
  grad_clip_norm: 0.0
  grad_accum_steps: 1
schedule:
  type: warmup_cos       # WarmupCosLR, stepped per epoch
  warmup_epochs: 3
  cosine_epochs: 100
  min_lr: 1.0e-6
  milestones: [70]       # present in the config, unused by warmup_cos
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
