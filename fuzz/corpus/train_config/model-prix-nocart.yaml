# Ablation: no transformer; each stage adds its own pooled-then-upsampled features. 30,098,319 parameters.
name: prix-nocart
backbone: resnet34
cart_mode: none
