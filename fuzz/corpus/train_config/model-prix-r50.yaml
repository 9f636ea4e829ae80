# ResNet-50 backbone (the paper's nuScenes model), shared CaRT 512.
name: prix-r50
backbone: resnet50
cart_mode: shared
cart_dim: 512
