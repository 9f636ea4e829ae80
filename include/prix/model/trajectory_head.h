// `planner: diffusion`, the official `_trajectory_head`: DiffusionDrive's truncated-diffusion
// planner as PRIX uses it (spec §5.3), one implementation of PlannerHead (planner_head.h).
// Shapes: K anchors/modes (20), T poses (8), E = d_model (256), grid G [B,E,gh,gw].
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include "prix/model/dropout.h"
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <optional>
#include <vector>

#include "prix/model/config.h"
#include "prix/model/diffusion.h"
#include "prix/model/layers.h"
#include "prix/model/planner_head.h"

namespace prix::model {

// Deformable-style single-head point sampler on G.
class GridSampleCrossBEVAttentionImpl : public torch::nn::Module {
 public:
  GridSampleCrossBEVAttentionImpl(int64_t dim, int64_t num_points, double dropout, double range_m = 32.0,
                                  bool camera_sampling = false);
  // f [B,K,E], points [B,K,T,2] metres (x fwd, y left), value = value_proj(G) [B,E,gh,gw]
  torch::Tensor forward(const torch::Tensor& f, const torch::Tensor& points, const torch::Tensor& value);
  torch::nn::Linear attention_weights{nullptr}, output_proj{nullptr};
  Dropout dropout{nullptr};
  torch::nn::Sequential value_proj{nullptr};
  double range_m = 32.0;  // ModelConfig::planner_grid_range_m
  bool camera_sampling = false;  // ModelConfig::planner_grid_sampling == "camera"
  // The grid_sample coordinates of `points` on a grid of `grid_rows` rows.
  torch::Tensor sampling_grid(const torch::Tensor& points, int64_t grid_rows) const;
};
TORCH_MODULE(GridSampleCrossBEVAttention);

class DiffDecoderLayerImpl : public torch::nn::Module {
 public:
  DiffDecoderLayerImpl(const ModelConfig& cfg);
  // Returns (reg [B,K,T,3], cls [B,K]); `value` = cross_bev_attention.value_proj(G) (may be cached).
  std::pair<torch::Tensor, torch::Tensor> forward(torch::Tensor f, const torch::Tensor& points,
                                                  const torch::Tensor& value, const HeadInputs& in,
                                                  const torch::Tensor& time_embed);
  GridSampleCrossBEVAttention cross_bev_attention{nullptr};
  MultiheadAttention cross_agent_attention{nullptr}, cross_ego_attention{nullptr};
  torch::nn::Sequential ffn{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};
  torch::nn::Sequential scale_shift_mlp{nullptr};  // time_modulation.scale_shift_mlp
  torch::nn::Sequential plan_cls_branch{nullptr}, plan_reg_branch{nullptr};  // task_decoder.*
  Dropout dropout{nullptr}, dropout1{nullptr};
  int64_t num_poses;
};
TORCH_MODULE(DiffDecoderLayer);

class DiffusionTrajectoryHeadImpl : public PlannerHead {
 public:
  explicit DiffusionTrajectoryHeadImpl(const ModelConfig& cfg);

  // train(): forward_train(in, opt.timesteps, opt.noise_tensor); eval(): forward_test(in,
  // opt.noise, opt.noise_tensor, opt.fast).
  HeadOutput plan(const HeadInputs& in, const HeadOptions& opt) override;
  int64_t num_modes() const override { return plan_anchor.size(0); }
  torch::Tensor anchors() const override { return plan_anchor; }
  void set_anchors(const torch::Tensor& a) override;  // copied into plan_anchor (same shape)
  bool uses_diffusion_timesteps() const override { return true; }

  // Training pass: t ~ U{0..49} (torch::randint) then eps ~ N(0,I) (torch::randn), unless given.
  HeadOutput forward_train(const HeadInputs& in, const torch::Tensor& t_override = {},
                           const torch::Tensor& noise_override = {});
  // Inference (spec §5.3): truncate-noise at t=8, denoise at roll_timesteps(steps) (official 2
  // steps: timesteps 10 and 0), argmax mode.
  // `noise` [B,K,T,2] overrides the mode; else Zero -> eps = 0, Gaussian -> torch::randn.
  HeadOutput forward_test(const HeadInputs& in, NoiseMode mode, const torch::Tensor& noise = {},
                          const HeadFastPath& fast = {}, int steps = 2);

  torch::Tensor trajectory_features(const torch::Tensor& points);  // [B,K,T,2] m -> [B,K,E]
  torch::Tensor time_embedding(const torch::Tensor& t);            // [B] -> [B,1,E]

  ModelConfig cfg;
  DdimSchedule schedule;
  torch::Tensor plan_anchor;  // [K,T,2], requires_grad = false
  torch::nn::Sequential plan_anchor_encoder{nullptr}, time_mlp{nullptr};
  torch::nn::ModuleList diff_layers{nullptr};  // registered as diff_decoder.layers

 private:
  std::vector<std::pair<torch::Tensor, torch::Tensor>> run_decoder(const torch::Tensor& f, const torch::Tensor& points,
                                                                   const HeadInputs& in, const torch::Tensor& temb,
                                                                   const std::vector<torch::Tensor>* values);
};
TORCH_MODULE(DiffusionTrajectoryHead);

// DiffusionDrive's inference timesteps for `steps` denoising steps over the first 20 training
// steps: round(arange(steps) * 20 / steps), reversed. 2 -> {10, 0} (official), 1 -> {0},
// 4 -> {15, 10, 5, 0}. steps in [1, 20], else std::invalid_argument.
std::vector<int64_t> roll_timesteps(int steps);

// A deterministic default anchor set [K,T,2]: constant-speed, constant-curvature arcs. Used by
// `weights init` until k-means anchors (`prix anchors`) are loaded; official checkpoints carry theirs.
torch::Tensor default_anchors(int64_t K, int64_t T);

}  // namespace prix::model
