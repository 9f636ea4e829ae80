// PRIX model configuration: one struct, loaded from YAML (configs/model/*.yaml). Defaults are
// the paper's main model (ResNet-34, shared CaRT 512, diffusion head), which equals the official
// code's V2TransfuserModel + TransfuserBackboneShared (spec prix-model.md §3-§5).
#pragma once
#include <string>
#include <vector>

namespace prix::model {

struct ModelConfig {
  std::string name = "prix";
  // prix = the PRIX network; ego_status_mlp = NAVSIM's blind baseline (status vector only, an
  // MLP `_mlp` of ego_mlp_hidden units x 3 hidden layers to num_poses x 3).
  std::string architecture = "prix";
  int ego_mlp_hidden = 512;
  // Backbone
  std::string backbone = "resnet34";        // resnet18 | resnet34 | resnet50
  int backbone_base_width = 64;             // 64 = standard ResNet; smaller for tiny presets
  std::string cart_mode = "shared";         // shared | separate | none
  int cart_dim = 512;                       // width D of the shared CaRT (shared mode)
  int cart_blocks = 2;
  int cart_heads = 4;
  int cart_mlp_ratio = 4;
  double cart_dropout = 0.1;
  int cart_pool_h = 8, cart_pool_w = 32;    // AdaptiveAvgPool2d target for every stage
  int fpn_dim = 64;                         // P3 channels
  int grid_h = 64, grid_w = 64;             // P3 / planner grid size (up2fix)
  // Input image
  int image_h = 256, image_w = 1024;
  // Token memory + transformer decoder
  int d_model = 256;
  int tf_heads = 8;
  int tf_ffn = 1024;
  int tf_layers = 3;
  int num_agents = 30;
  int status_dim = 8;
  // Fixed per-entry factors applied to the status vector before `_status_encoding`; empty = none
  // (the official model). Not a new function class (it folds into the encoder's weight columns,
  // `fold_status_scale`), but it changes how fast Adam can grow each column's effect: raw speed
  // (~10 m/s) otherwise drowns the command and lateral acceleration (~1) for the first thousands
  // of steps (docs/training.md).
  std::vector<double> status_scale;
  // BEV semantic head
  int bev_classes = 7;
  int bev_h = 128, bev_w = 256;
  // Planner head
  std::string planner = "diffusion";        // diffusion | mlp | transformer | lstm
  int num_poses = 8;
  int num_anchors = 20;
  int diff_layers = 2;
  int diff_heads = 8;
  int diff_ffn = 1024;
  double diff_dropout = 0.1;
  int agent_mlp_hidden = 1024;
  // Half size (m) of the square that the head's cross_bev_attention maps onto the planner grid
  // (u = y / range, v = x / range; points outside sample zeros). Official 32, where a 4 s plan at
  // 12 m/s leaves the grid after ~2.7 s. PRIX's grid is learned, not a BEV raster, so any range
  // is a valid layout. No preset sets it (tried at 64 on the demo's world: docs/training.md).
  double planner_grid_range_m = 32.0;
  // Where the diffusion head's cross_bev_attention samples the planner grid: `metric` (official:
  // u = y / range, v = x / range) or `camera` (the point's pixel in the stitched l0 | f0 | r0
  // image, through the nominal NAVSIM rig: camera_sampling.h; the 3-camera stitch only, not
  // nuScenes). The mlp / transformer / lstm heads pool G instead and do not use it.
  std::string planner_grid_sampling = "metric";

  int tokens_h() const;  // C5 height = image_h / 32
  int tokens_w() const;
  int num_tokens() const { return tokens_h() * tokens_w(); }
  std::vector<int> stage_channels() const;  // C_1..C_4 of the ResNet
  int c5_channels() const { return stage_channels().back(); }

  // Throws prix::ConfigError for inconsistent values.
  void validate(const std::string& source) const;
  std::string to_yaml() const;
};

ModelConfig load_model_config(const std::string& path);
ModelConfig model_config_from_yaml(const std::string& yaml, const std::string& source);

}  // namespace prix::model
