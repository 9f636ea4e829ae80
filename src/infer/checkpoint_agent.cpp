#include "prix/infer/checkpoint_agent.h"

#include <torch/torch.h>

#include <filesystem>

#include "prix/core/error.h"
#include "prix/data/builders.h"
#include "prix/data/loader.h"
#include "prix/infer/batch_predict.h"
#include "prix/infer/planner.h"
#include "prix/model/weights.h"
#include "prix/torchutil/runtime.h"

namespace prix::infer {

CheckpointAgent::CheckpointAgent(const std::string& weights, const eval::AgentOptions& opt)
    : weights_(weights), name_("checkpoint " + std::filesystem::path(weights).filename().string()), opt_(opt) {
  set_threads(opt.threads);
  model::ModelConfig cfg;
  try {
    cfg = config_from_weights(weights);
  } catch (const FileError&) {  // the generic advice names --model, which --agent has not
    throw FileError(weights, "no model_config in its metadata: --agent checkpoint: needs a prix weights file that names its "
                             "model (prix train writes them; bring official weights in with prix weights import --model ...)");
  }
  model_ = model::create_model(cfg);
  model::load_weights(weights, *model_);
  model_->eval();
  spec_ = feature_spec_for(cfg);
}

bool CheckpointAgent::reads_camera() const { return model_->reads_camera(); }

std::vector<eval::Plan> CheckpointAgent::plan_batch(const std::vector<eval::AgentFrame>& frames) {
  if (frames.empty()) return {};
  // The inputs SceneDataset builds (data/loader.cpp): the camera feature when the model reads one
  // (a [3, 1, 1] zero placeholder when not), the 8-value status.
  const bool camera = model_->reads_camera();
  std::vector<torch::Tensor> cams, stats;
  for (auto& f : frames) {
    if (!f.scene) throw Error(name_ + ": called without a scene");
    if (camera && (f.scene->cameras.empty() || f.scene->cameras[0].image_rgb.empty()))
      throw Error(name_ + ": scene " + f.scene->token + " has no camera images loaded");
    cams.push_back(camera ? data::build_features(*f.scene, spec_).camera : torch::zeros({3, 1, 1}));
    auto st = data::status_feature(*f.scene);
    stats.push_back(torch::from_blob(st.data(), {8}, torch::kFloat32).clone());
  }
  model::ForwardOptions fo;
  fo.denoising_steps = opt_.denoising_steps;
  fo.aux_heads = false;
  fo.fast.cache_value_proj = true;
  fo.fast.skip_last_ddim = true;
  torch::Tensor traj;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    torch::InferenceMode g;
    const auto status = torch::stack(stats);
    auto out = model_->forward(torch::stack(cams), status, fo);
    check_outputs_finite({{"trajectory", out.trajectory}}, status);
    traj = out.trajectory.to(torch::kCPU, torch::kFloat64).contiguous();
  }
  auto a = traj.accessor<double, 3>();
  std::vector<eval::Plan> plans(frames.size());
  for (size_t k = 0; k < frames.size(); ++k)
    for (int t = 0; t < traj.size(1); ++t) plans[k].push_back({a[k][t][0], a[k][t][1], a[k][t][2]});
  return plans;
}

eval::Plan CheckpointAgent::plan(const eval::AgentFrame& frame) { return plan_batch({frame}).at(0); }

std::map<std::string, eval::Plan> CheckpointAgent::plan_split(scene::SceneSourcePtr source, const std::string& split) {
  set_threads(opt_.threads);
  data::SceneDataset ds(std::move(source), split, spec_, model_->reads_camera());
  PredictOptions po;
  po.progress = opt_.progress;
  po.oracle_mode = opt_.oracle_mode;
  po.denoising_steps = opt_.denoising_steps;
  po.batch = opt_.batch;
  std::lock_guard<std::mutex> lock(mutex_);
  return predict_dataset(model_, ds, po);
}

eval::AgentPtr make_checkpoint_agent(const std::string& weights, const eval::AgentOptions& opt) {
  return std::make_shared<CheckpointAgent>(weights, opt);
}

}  // namespace prix::infer
