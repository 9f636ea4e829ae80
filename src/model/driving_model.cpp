#include "prix/model/driving_model.h"

#include <torch/torch.h>

#include "prix/core/error.h"
#include "prix/model/ego_status_mlp.h"
#include "prix/model/prix_model.h"

namespace prix::model {

DrivingModelImpl::DrivingModelImpl(const ModelConfig& c) : cfg_(c) { c.validate("model config"); }

void DrivingModelImpl::set_anchors(const torch::Tensor&) {
  throw Error("model " + cfg_.name + " has no anchors (only planner: diffusion has)");
}

void DrivingModelImpl::check_status(const torch::Tensor& status) const {
  TORCH_CHECK(status.dim() == 2 && status.size(1) == cfg_.status_dim, "status_feature must be [B,", cfg_.status_dim,
              "], got ", status.sizes());
}

torch::Tensor DrivingModelImpl::scaled_status(const torch::Tensor& status) const {
  if (cfg_.status_scale.empty()) return status;
  auto scale = torch::tensor(cfg_.status_scale, torch::kDouble).to(status.options());
  return status * scale;
}

void DrivingModelImpl::fold_status_scale_into(torch::Tensor w) {
  if (cfg_.status_scale.empty()) return;
  torch::NoGradGuard ng;
  w.mul_(torch::tensor(cfg_.status_scale, torch::kDouble).to(w.options()).unsqueeze(0));
  cfg_.status_scale.clear();
}

namespace {
struct ArchitectureEntry {
  std::string name;
  DrivingModel (*make)(const ModelConfig&);
};
const std::vector<ArchitectureEntry>& registry() {
  static const std::vector<ArchitectureEntry> r = {
      {"prix", [](const ModelConfig& c) -> DrivingModel { return PrixModel(c); }},
      {"ego_status_mlp", [](const ModelConfig& c) -> DrivingModel { return EgoStatusMlp(c); }}};
  return r;
}
}  // namespace

const std::vector<std::string>& architecture_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (auto& e : registry()) n.push_back(e.name);
    return n;
  }();
  return names;
}

DrivingModel create_model(const ModelConfig& cfg) {
  for (auto& e : registry())
    if (e.name == cfg.architecture) return e.make(cfg);
  std::string known;
  for (auto& n : architecture_names()) known += (known.empty() ? "" : ", ") + n;
  throw ConfigError("model config " + cfg.name, "architecture",
                    "unknown architecture '" + cfg.architecture + "' (known: " + known + ")");
}

int64_t count_parameters(const torch::nn::Module& m, bool trainable_only) {
  int64_t n = 0;
  for (auto& p : m.parameters())
    if (!trainable_only || p.requires_grad()) n += p.numel();
  return n;
}

}  // namespace prix::model
