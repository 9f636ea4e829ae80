# NAVSIM's ego-status MLP baseline on the synthetic world (blind: status vector only). It is tiny
# and fast, so it gets many epochs; L1 on the trajectory is its only loss.
epochs: 40
batch_size: 32
seed: 0
val_every_epochs: 0
checkpoint_every_epochs: 10
log_every_steps: 5
optimizer:
  lr: 1.0e-3
  weight_decay: 1.0e-4
  grad_clip_norm: 0.0
schedule:
  type: warmup_cos
  warmup_epochs: 1
  min_lr: 1.0e-5
data:
  num_workers: 2
