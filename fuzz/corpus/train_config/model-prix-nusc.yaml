# PRIX on nuScenes: OUR CHOICE (the paper does not publish its nuScenes input; docs/datasets.md).
# ResNet-50 backbone (the paper's nuScenes model), shared CaRT 512, and a SparseDrive-style
# camera setup: all six 1600x900 views, each resized by 0.44 and bottom-cropped to 704 x 256
# (SparseDrive's test-time rule, spec nuscenes.md §3.3), stitched side by side as a clockwise
# panorama FRONT_LEFT | FRONT | FRONT_RIGHT | BACK_RIGHT | BACK | BACK_LEFT -> 4224 x 256.
# The layout follows from the scene's cameras (data/features.h); image_w must be 6 x 704.
# Status input: command one-hot + ego velocity / acceleration, from the CAN bus where present
# (an input, spec §2.3 item 5 / §3.2).
name: prix-nusc
backbone: resnet50
cart_mode: shared
cart_dim: 512
image_w: 4224
image_h: 256
