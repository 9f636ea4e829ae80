#include "prix/model/trajectory_head.h"

#include <torch/nn/functional/vision.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/conv.h>
#include <torch/torch.h>

#include <cmath>

#include "prix/model/camera_sampling.h"
#include "prix/torchutil/sample_rng.h"

namespace prix::model {

namespace F = torch::nn::functional;
using torch::indexing::Slice;

// ---------------- cross BEV attention ----------------
GridSampleCrossBEVAttentionImpl::GridSampleCrossBEVAttentionImpl(int64_t d, int64_t num_points, double p, double range,
                                                                 bool camera)
    : range_m(range), camera_sampling(camera) {
  attention_weights = register_module("attention_weights", torch::nn::Linear(d, num_points));
  output_proj = register_module("output_proj", torch::nn::Linear(d, d));
  dropout = register_module("dropout", Dropout(p));
  value_proj = register_module("value_proj", torch::nn::Sequential(
                                                 torch::nn::Conv2d(torch::nn::Conv2dOptions(d, d, 3).padding(1)),
                                                 torch::nn::ReLU()));
  torch::NoGradGuard g;  // DiffusionDrive init: zero sampling weights, xavier output projection
  attention_weights->weight.zero_();
  attention_weights->bias.zero_();
  torch::nn::init::xavier_uniform_(output_proj->weight);
  output_proj->bias.zero_();
}

torch::Tensor GridSampleCrossBEVAttentionImpl::forward(const torch::Tensor& f, const torch::Tensor& pts,
                                                       const torch::Tensor& value) {
  const int64_t B = pts.size(0), K = pts.size(1), T = pts.size(2);
  auto grid = sampling_grid(pts, value.size(2));
  auto w = attention_weights(f).view({B, K, T}).softmax(-1);
  auto sampled = F::grid_sample(value, grid, F::GridSampleFuncOptions().mode(torch::kBilinear)
                                                 .padding_mode(torch::kZeros).align_corners(false));  // [B,E,K,T]
  auto out = (w.unsqueeze(1) * sampled).sum(-1).permute({0, 2, 1});
  return dropout(output_proj(out)) + f;
}

torch::Tensor GridSampleCrossBEVAttentionImpl::sampling_grid(const torch::Tensor& pts, int64_t grid_rows) const {
  if (camera_sampling) return stitched_image_coords(pts, grid_rows);
  // grid (u, v) = (y / range_m, x / range_m) (official range_m 32): u indexes G's width, v its height.
  return torch::stack({pts.select(-1, 1) / range_m, pts.select(-1, 0) / range_m}, -1);
}

// ---------------- decoder layer ----------------
DiffDecoderLayerImpl::DiffDecoderLayerImpl(const ModelConfig& c) : num_poses(c.num_poses) {
  const int64_t E = c.d_model;
  cross_bev_attention = register_module("cross_bev_attention", GridSampleCrossBEVAttention(E, c.num_poses, c.diff_dropout, c.planner_grid_range_m,
                                                                                           c.planner_grid_sampling == "camera"));
  cross_agent_attention = register_module("cross_agent_attention", MultiheadAttention(E, c.diff_heads));
  cross_ego_attention = register_module("cross_ego_attention", MultiheadAttention(E, c.diff_heads));
  ffn = register_module("ffn", torch::nn::Sequential(torch::nn::Linear(E, c.diff_ffn), torch::nn::ReLU(),
                                                     torch::nn::Linear(c.diff_ffn, E)));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({E})));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({E})));
  norm3 = register_module("norm3", torch::nn::LayerNorm(torch::nn::LayerNormOptions({E})));
  auto tm = register_module("time_modulation", std::make_shared<torch::nn::Module>());
  scale_shift_mlp = tm->register_module("scale_shift_mlp", torch::nn::Sequential(Mish(), torch::nn::Linear(E, 2 * E)));
  auto td = register_module("task_decoder", std::make_shared<torch::nn::Module>());
  auto ln = [&] { return torch::nn::LayerNorm(torch::nn::LayerNormOptions({E})); };
  plan_cls_branch = td->register_module(
      "plan_cls_branch", torch::nn::Sequential(torch::nn::Linear(E, E), torch::nn::ReLU(), ln(), torch::nn::Linear(E, E),
                                               torch::nn::ReLU(), ln(), torch::nn::Linear(E, 1)));
  plan_reg_branch = td->register_module(
      "plan_reg_branch", torch::nn::Sequential(torch::nn::Linear(E, E), torch::nn::ReLU(), torch::nn::Linear(E, E),
                                               torch::nn::ReLU(), torch::nn::Linear(E, c.num_poses * 3)));
  dropout = register_module("dropout", Dropout(c.diff_dropout));
  dropout1 = register_module("dropout1", Dropout(c.diff_dropout));
  torch::NoGradGuard g;  // bias_init_with_prob(0.01) on the classification output
  plan_cls_branch[6]->as<torch::nn::LinearImpl>()->bias.fill_(-std::log((1 - 0.01) / 0.01));
}

std::pair<torch::Tensor, torch::Tensor> DiffDecoderLayerImpl::forward(torch::Tensor f, const torch::Tensor& points,
                                                                      const torch::Tensor& value, const HeadInputs& in,
                                                                      const torch::Tensor& temb) {
  const int64_t B = f.size(0), K = f.size(1);
  f = cross_bev_attention(f, points, value);
  f = norm1(f + dropout(cross_agent_attention(f, in.agents_query, in.agents_query)));
  f = norm2(f + dropout1(cross_ego_attention(f, in.ego_query, in.ego_query)));
  f = norm3(ffn->forward(f));  // no residual around the FFN (official)
  auto ss = scale_shift_mlp->forward(temb).chunk(2, -1);
  f = f * (1 + ss[0]) + ss[1];
  auto cls = plan_cls_branch->forward(f).squeeze(-1);
  auto reg = plan_reg_branch->forward(f).reshape({B, K, num_poses, 3});
  auto xy = reg.index({"...", Slice(0, 2)}) + points;
  auto h = torch::tanh(reg.index({"...", Slice(2, 3)})) * M_PI;
  return {torch::cat({xy, h}, -1), cls};
}

// ---------------- head ----------------
DiffusionTrajectoryHeadImpl::DiffusionTrajectoryHeadImpl(const ModelConfig& c) : cfg(c) {
  const int64_t E = c.d_model;
  plan_anchor = register_parameter("plan_anchor", default_anchors(c.num_anchors, c.num_poses), /*requires_grad=*/false);
  plan_anchor_encoder = register_module(
      "plan_anchor_encoder", torch::nn::Sequential(torch::nn::Linear(c.num_poses * 64, E), torch::nn::ReLU(),
                                                   torch::nn::LayerNorm(torch::nn::LayerNormOptions({E})),
                                                   torch::nn::Linear(E, E)));
  time_mlp = register_module("time_mlp", torch::nn::Sequential(SinusoidalPosEmb(E), torch::nn::Linear(E, 4 * E), Mish(),
                                                               torch::nn::Linear(4 * E, E)));
  auto dd = register_module("diff_decoder", std::make_shared<torch::nn::Module>());
  diff_layers = dd->register_module("layers", torch::nn::ModuleList());
  for (int i = 0; i < c.diff_layers; ++i) diff_layers->push_back(DiffDecoderLayer(c));
}

HeadOutput DiffusionTrajectoryHeadImpl::plan(const HeadInputs& in, const HeadOptions& opt) {
  return is_training() ? forward_train(in, opt.timesteps, opt.noise_tensor) : forward_test(in, opt.noise, opt.noise_tensor, opt.fast, opt.denoising_steps);
}

void DiffusionTrajectoryHeadImpl::set_anchors(const torch::Tensor& a) {
  TORCH_CHECK(a.sizes() == plan_anchor.sizes(), "anchors must be ", plan_anchor.sizes(), ", got ", a.sizes());
  torch::NoGradGuard g;
  plan_anchor.copy_(a);
}

torch::Tensor DiffusionTrajectoryHeadImpl::trajectory_features(const torch::Tensor& points) {
  const int64_t B = points.size(0), K = points.size(1);
  auto emb = sine_embed_position(points, 64).flatten(-2);  // [B,K,T*64], point-major
  return plan_anchor_encoder->forward(emb).view({B, K, -1});
}

torch::Tensor DiffusionTrajectoryHeadImpl::time_embedding(const torch::Tensor& t) {
  return time_mlp->forward(t).view({t.size(0), 1, -1});
}

std::vector<std::pair<torch::Tensor, torch::Tensor>> DiffusionTrajectoryHeadImpl::run_decoder(
    const torch::Tensor& f, const torch::Tensor& points, const HeadInputs& in, const torch::Tensor& temb,
    const std::vector<torch::Tensor>* values) {
  std::vector<std::pair<torch::Tensor, torch::Tensor>> out;
  torch::Tensor pts = points;
  for (size_t i = 0; i < diff_layers->size(); ++i) {
    auto layer = diff_layers[i]->as<DiffDecoderLayerImpl>();
    torch::Tensor value = values ? (*values)[i] : layer->cross_bev_attention->value_proj->forward(in.grid);
    out.push_back(layer->forward(f, pts, value, in, temb));
    pts = out.back().first.index({"...", Slice(0, 2)}).detach();  // refine points, stop gradient
  }
  return out;
}

static void check_inputs(const HeadInputs& in, const ModelConfig& c) {
  TORCH_CHECK(in.grid.dim() == 4 && in.grid.size(1) == c.d_model, "trajectory head: grid must be [B,", c.d_model,
              ",h,w], got ", in.grid.sizes());
  TORCH_CHECK(in.ego_query.dim() == 3 && in.ego_query.size(1) == 1, "trajectory head: ego query must be [B,1,E]");
  TORCH_CHECK(in.agents_query.dim() == 3, "trajectory head: agent queries must be [B,A,E]");
}

HeadOutput DiffusionTrajectoryHeadImpl::forward_train(const HeadInputs& in, const torch::Tensor& t_override,
                                                      const torch::Tensor& noise_override) {
  check_inputs(in, cfg);
  const int64_t B = in.grid.size(0);
  auto anchors = plan_anchor.unsqueeze(0).repeat({B, 1, 1, 1});
  auto x0 = normalize_xy(anchors);
  auto t = t_override.defined() ? t_override.to(torch::kLong)
                                : torchutil::randint(50, {B}, torch::TensorOptions().dtype(torch::kLong).device(x0.device()));
  auto eps = noise_override.defined() ? noise_override : torchutil::randn(x0.sizes(), x0.options());
  TORCH_CHECK(eps.sizes() == x0.sizes(), "noise must be ", x0.sizes(), ", got ", eps.sizes());
  auto pts = denormalize_xy(schedule.add_noise(x0, eps, t).clamp(-1, 1));
  auto f = trajectory_features(pts);
  auto temb = time_embedding(t);
  auto layers = run_decoder(f, pts, in, temb, nullptr);
  HeadOutput o;
  for (auto& [r, c] : layers) o.layer_trajectories.push_back(r), o.layer_scores.push_back(c);
  o.modes = layers.back().first;
  o.scores = layers.back().second;
  o.trajectory = select_best_mode(o.modes, o.scores);
  return o;
}

HeadOutput DiffusionTrajectoryHeadImpl::forward_test(const HeadInputs& in, NoiseMode mode, const torch::Tensor& noise,
                                                     const HeadFastPath& fast, int num_steps) {
  check_inputs(in, cfg);
  const auto steps = roll_timesteps(num_steps);
  const int64_t B = in.grid.size(0);
  auto anchors = plan_anchor.unsqueeze(0).repeat({B, 1, 1, 1});
  auto x = normalize_xy(anchors);
  torch::Tensor eps;
  if (noise.defined()) {
    TORCH_CHECK(noise.sizes() == x.sizes(), "noise must be ", x.sizes(), ", got ", noise.sizes());
    eps = noise.to(x.device(), x.scalar_type());
  } else if (mode == NoiseMode::Gaussian) {
    eps = torch::randn(x.sizes(), x.options());
  } else {
    eps = torch::zeros_like(x);
  }
  x = schedule.add_noise(x, eps, torch::full({B}, 8, torch::TensorOptions().dtype(torch::kLong).device(x.device())));
  std::vector<torch::Tensor> values;
  if (fast.cache_value_proj)
    for (auto& m : *diff_layers) values.push_back(m->as<DiffDecoderLayerImpl>()->cross_bev_attention->value_proj->forward(in.grid));
  HeadOutput o;
  for (size_t s = 0; s < steps.size(); ++s) {
    const int64_t k = steps[s];
    auto pts = denormalize_xy(x.clamp(-1, 1));
    auto f = trajectory_features(pts);
    auto temb = time_embedding(torch::full({B}, k, torch::TensorOptions().dtype(torch::kLong).device(x.device())));
    auto layers = run_decoder(f, pts, in, temb, fast.cache_value_proj ? &values : nullptr);
    o.layer_trajectories.clear(), o.layer_scores.clear();
    for (auto& [r, c] : layers) o.layer_trajectories.push_back(r), o.layer_scores.push_back(c);
    o.modes = layers.back().first;
    o.scores = layers.back().second;
    if (s + 1 == steps.size() && fast.skip_last_ddim) break;
    x = schedule.step(normalize_xy(o.modes), k, x);
  }
  o.trajectory = select_best_mode(o.modes, o.scores);
  return o;
}

std::vector<int64_t> roll_timesteps(int steps) {
  if (steps < 1 || steps > 20) throw std::invalid_argument("denoising steps must be in 1..20, got " + std::to_string(steps));
  std::vector<int64_t> t;
  const double ratio = 20.0 / steps;
  for (int i = steps - 1; i >= 0; --i) t.push_back((int64_t)std::nearbyint(i * ratio));  // numpy round: half to even
  return t;
}

torch::Tensor default_anchors(int64_t K, int64_t T) {
  // K arcs: speeds 0..14 m/s, yaw rates spanning +-0.25 rad/s, integrated exactly at 0.5 s.
  auto a = torch::zeros({K, T, 2});
  auto acc = a.accessor<float, 3>();
  const int speeds_n = std::max<int64_t>(1, (K + 3) / 4);
  for (int64_t k = 0; k < K; ++k) {
    const double v = 14.0 * (double)(k % speeds_n + 1) / speeds_n;
    const double w = -0.25 + 0.5 * (double)(k / speeds_n) / std::max<int64_t>(1, (K - 1) / speeds_n);
    for (int64_t t = 0; t < T; ++t) {
      const double tt = 0.5 * (t + 1);
      if (std::abs(w) < 1e-9) {
        acc[k][t][0] = (float)(v * tt);
        acc[k][t][1] = 0.f;
      } else {
        acc[k][t][0] = (float)(v / w * std::sin(w * tt));
        acc[k][t][1] = (float)(v / w * (1 - std::cos(w * tt)));
      }
    }
  }
  return a;
}

}  // namespace prix::model
