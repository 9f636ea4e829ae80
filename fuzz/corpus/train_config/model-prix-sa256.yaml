# Ablation: shared CaRT of width 256. 32,237,391 parameters.
name: prix-sa256
backbone: resnet34
cart_mode: shared
cart_dim: 256
