#include "prix/infer/planner.h"

#include "prix/data/status_layout.h"

#include <cmath>
#include <cstdio>

#include <torch/torch.h>

#include "prix/core/error.h"
#include "prix/core/safetensors.h"
#include "prix/model/weights.h"
#include "prix/torchutil/autocast.h"
#include "prix/torchutil/runtime.h"

namespace prix::infer {

PlannerOptions PlannerOptions::faithful() {
  PlannerOptions o;
  o.fold_batchnorm = o.inference_mode = o.cache_value_proj = o.skip_last_ddim = false;
  o.aux_heads = true;
  return o;
}

model::ModelConfig config_from_weights(const std::string& weights) {
  auto st = read_safetensors(weights);
  auto it = st.metadata.find("model_config");
  if (it == st.metadata.end())
    throw FileError(weights, "no model_config in the metadata: pass the model config explicitly (--model)");
  return model::model_config_from_yaml(it->second, weights + ":__metadata__.model_config");
}

Planner::Planner(const std::string& weights, const std::string& model_config, PlannerOptions opts) : opts_(opts) {
  auto cfg = model_config.empty() ? config_from_weights(weights) : model::load_model_config(model_config);
  model_ = model::create_model(cfg);
  model::load_weights(weights, *model_);
  prepare();
}

Planner::Planner(model::DrivingModel m, PlannerOptions opts) : model_(std::move(m)), opts_(opts) { prepare(); }

void Planner::prepare() {
  set_threads(opts_.threads);
  if (opts_.device == "cuda") {
    if (!torch::cuda::is_available()) throw Error("--device cuda: this LibTorch build has no usable CUDA device");
    device_ = torch::Device(torch::kCUDA);
  } else if (opts_.device != "cpu") {
    throw Error("unknown device '" + opts_.device + "' (valid: cpu, cuda)");
  }
  if (opts_.precision == "fp16" && opts_.device != "cuda") throw Error("--precision fp16 needs --device cuda");
  if (opts_.precision != "fp32" && opts_.precision != "fp16" && opts_.precision != "bf16")
    throw Error("unknown precision '" + opts_.precision + "' (valid: fp32, fp16, bf16)");
  model_->eval();
  for (auto& p : model_->parameters()) p.set_requires_grad(false);
  if (opts_.fold_batchnorm) model_->fold_batchnorm();
  model_->to(device_);
}

PlanResult Planner::plan(const torch::Tensor& camera, const torch::Tensor& status) {
  const auto& c = model_->config();
  TORCH_CHECK(camera.dim() == 4 && camera.size(1) == 3 && camera.size(2) == c.image_h && camera.size(3) == c.image_w,
              "camera must be [B,3,", c.image_h, ",", c.image_w, "], got ", camera.sizes());
  TORCH_CHECK(status.dim() == 2 && status.size(1) == c.status_dim && status.size(0) == camera.size(0),
              "status must be [B,", c.status_dim, "] with the camera's batch, got ", status.sizes());
  model::ForwardOptions fo;
  fo.noise = opts_.noise;
  fo.aux_heads = opts_.aux_heads;
  fo.fast.cache_value_proj = opts_.cache_value_proj;
  fo.fast.skip_last_ddim = opts_.skip_last_ddim;
  fo.denoising_steps = opts_.denoising_steps;
  auto run = [&] {
    auto cam = camera.to(device_, torch::kFloat32);
    auto st = status.to(device_, torch::kFloat32);
    AutocastScope amp(device_, opts_.precision);  // conv/matmul in bf16/fp16, the rest float32
    auto out = model_->forward(cam, st, fo);
    return out;
  };
  model::PrixOutputs out;
  if (opts_.inference_mode) {
    torch::InferenceMode g;
    out = run();
  } else {
    torch::NoGradGuard g;
    out = run();
  }
  auto cpu = [](const torch::Tensor& t) { return t.defined() ? t.to(torch::kCPU, torch::kFloat32) : t; };
  PlanResult r;
  r.trajectory = cpu(out.trajectory);
  r.modes = cpu(out.trajectory_modes);
  r.scores = cpu(out.trajectory_scores);
  r.agent_states = cpu(out.agent_states);
  r.agent_labels = cpu(out.agent_labels);
  r.bev_semantic_map = cpu(out.bev_semantic_map);
  check_outputs_finite({{"trajectory", r.trajectory}, {"trajectory_modes", r.modes}, {"trajectory_scores", r.scores}}, status);
  return r;
}

void check_outputs_finite(const std::vector<std::pair<std::string, torch::Tensor>>& outputs, const torch::Tensor& status) {
  for (auto& [name, t] : outputs) {
    if (!t.defined() || t.numel() == 0) continue;
    const auto bad = (~torch::isfinite(t.to(torch::kCPU).to(torch::kFloat32))).reshape({t.size(0), -1}).any(1);
    if (!bad.any().item<bool>()) continue;
    const int64_t b = bad.nonzero()[0][0].item<int64_t>();
    std::string row;
    if (status.defined() && status.dim() == 2 && b < status.size(0)) {
      const auto st = status[b].to(torch::kCPU).to(torch::kDouble).contiguous();
      for (int64_t i = 0; i < st.numel(); ++i) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%s%g", i ? " " : "", st.data_ptr<double>()[i]);
        row += buf;
      }
    }
    throw Error("planner output " + name + " of sample " + std::to_string(b) + " is not finite (NaN/Inf)" +
                (row.empty() ? std::string() : "; its status was [" + row + "] (cmd one-hot, vx vy, ax ay)") +
                " - check the inputs for huge or corrupt values");
  }
}

std::vector<std::string> status_warnings(const torch::Tensor& status) {
  std::vector<std::string> out;
  if (!status.defined() || status.dim() != 2 || status.size(1) < 8) return out;
  const auto st = status.to(torch::kCPU).to(torch::kDouble).contiguous();
  for (int64_t b = 0; b < st.size(0); ++b) {
    const double* v = st.data_ptr<double>() + b * st.size(1);
    namespace sl = data::status_layout;
    const double speed = std::hypot(v[sl::kVx], v[sl::kVy]), accel = std::hypot(v[sl::kAx], v[sl::kAy]);
    double ones = 0, sum = 0;
    for (int i = sl::kCommand; i < sl::kCommand + sl::kCommands; ++i) ones += v[i] == 1.0, sum += v[i];
    const std::string who = "status of sample " + std::to_string(b) + ": ";
    if (!(speed <= 60)) out.push_back(who + "velocity " + std::to_string(speed) + " m/s is far outside any training data");
    if (!(accel <= 20)) out.push_back(who + "acceleration " + std::to_string(accel) + " m/s^2 is far outside any training data");
    if (ones != 1 || sum != 1) out.push_back(who + "driving command is not one-hot");
  }
  return out;
}

}  // namespace prix::infer
