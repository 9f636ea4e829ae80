# Ablation: one CaRT ("TinyGPT", `_backbone.gpts.i`) per stage at the stage's own width.
# 38,726,799 parameters.
name: prix-separate
backbone: resnet34
cart_mode: separate
