#include "prix/model/planner_head.h"

#include <torch/torch.h>

#include <cmath>

#include "prix/core/error.h"
#include "prix/model/lstm_planner_head.h"
#include "prix/model/mlp_planner_head.h"
#include "prix/model/trajectory_head.h"
#include "prix/model/transformer_planner_head.h"

namespace prix::model {

using torch::indexing::Slice;

namespace {
struct HeadEntry {
  std::string name;
  std::shared_ptr<PlannerHead> (*make)(const ModelConfig&);
};
template <class Head>
std::shared_ptr<PlannerHead> make_head(const ModelConfig& c) {
  return std::make_shared<Head>(c);
}
const std::vector<HeadEntry>& registry() {
  static const std::vector<HeadEntry> r = {{"diffusion", make_head<DiffusionTrajectoryHeadImpl>},
                                           {"mlp", make_head<MlpPlannerHeadImpl>},
                                           {"transformer", make_head<TransformerPlannerHeadImpl>},
                                           {"lstm", make_head<LstmPlannerHeadImpl>}};
  return r;
}
}  // namespace

const std::vector<std::string>& planner_head_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (auto& e : registry()) n.push_back(e.name);
    return n;
  }();
  return names;
}

std::shared_ptr<PlannerHead> make_planner_head(const std::string& name, const ModelConfig& cfg) {
  for (auto& e : registry())
    if (e.name == name) return e.make(cfg);
  std::string known;
  for (auto& n : planner_head_names()) known += (known.empty() ? "" : ", ") + n;
  throw ConfigError("model config " + cfg.name, "planner", "unknown planner head '" + name + "' (known: " + known + ")");
}

void PlannerHead::set_anchors(const torch::Tensor&) {
  throw Error("planner head " + name() + " has no anchors (only planner: diffusion has)");
}

torch::Tensor SingleModePlannerHead::finish_poses(const torch::Tensor& raw) {
  return torch::cat({raw.index({"...", Slice(0, 2)}), torch::tanh(raw.index({"...", Slice(2, 3)})) * M_PI}, -1);
}

HeadOutput SingleModePlannerHead::single_mode(const torch::Tensor& traj) {
  HeadOutput o;
  o.trajectory = traj;
  o.modes = traj.unsqueeze(1);
  o.scores = torch::zeros({traj.size(0), 1}, traj.options());
  o.layer_trajectories = {o.modes};
  o.layer_scores = {o.scores};
  return o;
}

torch::Tensor SingleModePlannerHead::context_vector(const HeadInputs& in) {
  return torch::cat({in.ego_query.squeeze(1), in.grid.mean({2, 3})}, -1);
}

torch::Tensor select_best_mode(const torch::Tensor& reg, const torch::Tensor& cls) {
  auto idx = cls.argmax(-1);  // [B]
  auto g = idx.view({-1, 1, 1, 1}).expand({reg.size(0), 1, reg.size(2), reg.size(3)});
  return torch::gather(reg, 1, g).squeeze(1);
}

}  // namespace prix::model
