# Ablation: shared CaRT of width 768 (the official code's shared768). 45,950,799 parameters.
name: prix-sa768
backbone: resnet34
cart_mode: shared
cart_dim: 768
