#include "prix/infer/batch_predict.h"

#include <torch/torch.h>

#include "prix/core/progress.h"
#include "prix/model/feature_spec.h"
#include "prix/model/planner_head.h"

namespace prix::infer {

data::FeatureSpec feature_spec_for(const model::ModelConfig& c) { return model::feature_spec_for(c); }

std::map<std::string, std::vector<geom::Pose2>> predict_dataset(model::DrivingModel m, const data::SceneDataset& ds,
                                                                const PredictOptions& opt) {
  const bool was_training = m->is_training();
  m->eval();
  std::map<std::string, std::vector<geom::Pose2>> out;
  data::PrefetchLoader loader(ds, opt.workers);
  Progress bar("plan", (int64_t)ds.size(), opt.progress);
  auto batch_of = [&](size_t start) {
    std::vector<size_t> idx;
    for (size_t i = start; i < std::min(ds.size(), start + opt.batch); ++i) idx.push_back(i);
    return idx;
  };
  for (size_t start = 0; start < ds.size(); start += opt.batch) {
    auto idx = batch_of(start);
    auto b = loader.get(idx);
    if (start + opt.batch < ds.size()) loader.prefetch(batch_of(start + opt.batch));
    model::ForwardOptions fo;
    fo.noise = opt.noise;
    fo.denoising_steps = opt.denoising_steps;
    fo.aux_heads = false;
    fo.fast.cache_value_proj = true;
    fo.fast.skip_last_ddim = true;
    torch::Tensor traj;
    {
      torch::InferenceMode g;
      auto out = m->forward(b.camera, b.status, fo);
      traj = out.trajectory;
      if (opt.oracle_mode && out.trajectory_modes.defined()) {
        auto expert = b.targets.trajectory.to(out.trajectory_modes.device()).slice(-1, 0, 2).unsqueeze(1);
        auto dist = (out.trajectory_modes.slice(-1, 0, 2) - expert).norm(2, -1).mean(-1);  // [B,K]
        traj = model::select_best_mode(out.trajectory_modes, -dist);  // the nearest mode
      }
      traj = traj.to(torch::kCPU, torch::kFloat64).contiguous();
    }
    auto a = traj.accessor<double, 3>();
    for (size_t k = 0; k < idx.size(); ++k) {
      std::vector<geom::Pose2> poses;
      for (int t = 0; t < traj.size(1); ++t) poses.push_back({a[k][t][0], a[k][t][1], a[k][t][2]});
      out[b.tokens[k]] = poses;
    }
    bar.tick((int64_t)idx.size());
  }
  bar.done();
  if (was_training) m->train();
  return out;
}

}  // namespace prix::infer
