#include "prix/model/mlp_planner_head.h"

#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/linear.h>

namespace prix::model {

MlpPlannerHeadImpl::MlpPlannerHeadImpl(const ModelConfig& c) : T(c.num_poses) {
  mlp = register_module("mlp", torch::nn::Sequential(torch::nn::Linear(2 * c.d_model, 1024), torch::nn::ReLU(),
                                                     torch::nn::Linear(1024, 3 * c.num_poses)));
}

HeadOutput MlpPlannerHeadImpl::plan(const HeadInputs& in, const HeadOptions&) {
  auto raw = mlp->forward(context_vector(in)).view({-1, T, 3});
  return single_mode(finish_poses(raw));
}

}  // namespace prix::model
