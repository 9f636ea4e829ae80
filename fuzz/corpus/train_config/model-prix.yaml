# The paper's main model = the official code's default: ResNet-34, one shared CaRT of width 512,
# truncated-diffusion planner (20 anchors, 2 steps). 37,521,231 parameters.
name: prix
backbone: resnet34
cart_mode: shared
cart_dim: 512
planner: diffusion
