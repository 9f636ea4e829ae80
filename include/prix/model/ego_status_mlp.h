// `architecture: ego_status_mlp`: NAVSIM's EgoStatusMLPAgent, the blind baseline. The status
// vector [B,8] through `_mlp` (status_dim -> ego_mlp_hidden x 3 ReLU layers -> num_poses x 3, no
// output squashing) is the trajectory; the camera is not read, and there are no modes, anchors,
// agent boxes or BEV map (trajectory_modes [B,1,T,3], trajectory_scores zeros [B,1]).
#pragma once
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include "prix/model/driving_model.h"

namespace prix::model {

class EgoStatusMlpImpl : public DrivingModelImpl {
 public:
  explicit EgoStatusMlpImpl(const ModelConfig& cfg);  // cfg.architecture must be ego_status_mlp
  PrixOutputs forward(const torch::Tensor& camera, const torch::Tensor& status, const ForwardOptions& opt = {}) override;
  bool reads_camera() const override { return false; }
  void fold_status_scale() override;

  torch::nn::Sequential _mlp{nullptr};
};
TORCH_MODULE(EgoStatusMlp);

}  // namespace prix::model
