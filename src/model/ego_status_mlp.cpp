#include "prix/model/ego_status_mlp.h"

#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/linear.h>

#include "prix/core/error.h"

namespace prix::model {

EgoStatusMlpImpl::EgoStatusMlpImpl(const ModelConfig& c) : DrivingModelImpl(c) {
  if (c.architecture != "ego_status_mlp")
    throw ConfigError("model config " + c.name, "architecture",
                      "EgoStatusMlp is architecture ego_status_mlp, not " + c.architecture + " (create_model builds either)");
  const int64_t h = c.ego_mlp_hidden;
  _mlp = register_module("_mlp", torch::nn::Sequential(torch::nn::Linear(c.status_dim, h), torch::nn::ReLU(),
                                                       torch::nn::Linear(h, h), torch::nn::ReLU(), torch::nn::Linear(h, h),
                                                       torch::nn::ReLU(), torch::nn::Linear(h, c.num_poses * 3)));
}

PrixOutputs EgoStatusMlpImpl::forward(const torch::Tensor&, const torch::Tensor& status, const ForwardOptions&) {
  check_status(status);
  PrixOutputs out;
  out.trajectory = _mlp->forward(scaled_status(status)).view({status.size(0), cfg_.num_poses, 3});
  out.trajectory_modes = out.trajectory.unsqueeze(1);
  out.trajectory_scores = torch::zeros({status.size(0), 1}, status.options());
  return out;
}

void EgoStatusMlpImpl::fold_status_scale() { fold_status_scale_into(_mlp[0]->as<torch::nn::Linear>()->weight); }

}  // namespace prix::model
