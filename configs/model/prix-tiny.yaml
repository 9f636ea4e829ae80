# Small PRIX for CPU training in minutes: same architecture and names, narrower and on a
# 512x128 stitched image (tokens 4x16), ResNet-18 blocks at base width 16, shared CaRT 64,
# d_model 64, 16x32 planner grid... see docs/model.md for its size and speed.
name: prix-tiny
backbone: resnet18
backbone_base_width: 16
cart_mode: shared
cart_dim: 64
cart_heads: 4
cart_pool_h: 4
cart_pool_w: 16
fpn_dim: 32
grid_h: 32
grid_w: 32
image_h: 128
image_w: 512
d_model: 64
tf_heads: 4
tf_ffn: 256
tf_layers: 2
diff_heads: 4
diff_ffn: 256
agent_mlp_hidden: 128
bev_h: 64
bev_w: 128
# Speed (~10 m/s) /10, so that the command one-hot and the accelerations (~1) are not drowned in
# the status token: without it prix-tiny ignored the lateral acceleration entirely (same plan with
# a_y zeroed) and followed curves worse than the blind MLP (docs/training.md). Folds into
# _status_encoding.weight for export (PrixModel::fold_status_scale); the official prix has none.
status_scale: [1, 1, 1, 1, 0.1, 0.1, 1, 1]
# The head reads the planner grid where the cameras see each plan point (camera_sampling.h), not
# at the official (y / 32, x / 32), which maps a point 20 m ahead onto the image of the road ~9 m
# ahead and the far half of a plan onto zeros: +3.5 to +6.3 PDMS at demo seeds 0-6 (mean +4.8),
# mostly lane_follow curves and obstacles; margin over the blind MLP +12.0 to +17.7 (docs/
# training.md, "The head reads the image where the plan is"). No new parameters; the official
# presets keep `metric`.
planner_grid_sampling: camera
