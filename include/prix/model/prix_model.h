// PrixModel: the official V2TransfuserModel of PRIX (spec §1-§5), rooted so that its state-dict
// keys are the official ones inside `_transfuser_model` (e.g. `_backbone.encoder.conv1.weight`).
//
// forward(camera [B,3,H,W] RGB in [0,1], status [B,8]) -> PrixOutputs. In train() mode the
// diffusion head runs its training pass (both decoder layers' outputs in layer_*); in eval()
// mode the 2-step truncated-diffusion inference.
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "prix/model/backbone.h"
#include "prix/model/config.h"
#include "prix/model/layers.h"
#include "prix/model/outputs.h"
#include "prix/model/planner_heads.h"
#include "prix/model/trajectory_head.h"

namespace prix::model {

struct ForwardOptions {
  NoiseMode noise = NoiseMode::Zero;  // inference noise (official: Gaussian)
  torch::Tensor noise_tensor;         // explicit eps [B,K,T,2] (inference and training)
  torch::Tensor timesteps;            // training: explicit t [B] (else randint(0,50))
  bool aux_heads = true;              // agent boxes + BEV map (skip at deployment)
  HeadFastPath fast;                  // exact inference shortcuts
};

class AgentHeadImpl : public torch::nn::Module {
 public:
  AgentHeadImpl(int64_t d_model, int64_t hidden, int64_t num_agents);
  // agent queries [B,A,E] -> states [B,A,5] (x,y = 32 tanh, heading = pi tanh), labels [B,A]
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& q);
  torch::nn::Sequential _mlp_states{nullptr}, _mlp_label{nullptr};
};
TORCH_MODULE(AgentHead);

class PrixModelImpl : public torch::nn::Module {
 public:
  explicit PrixModelImpl(const ModelConfig& cfg);
  PrixOutputs forward(const torch::Tensor& camera, const torch::Tensor& status, const ForwardOptions& opt = {});

  // Intermediate stages (used by forward, the runtime and tests).
  struct Encoded {
    torch::Tensor p3, c5, keyval, grid, traj_query, agents_query;
  };
  Encoded encode(const torch::Tensor& camera, const torch::Tensor& status);

  const ModelConfig& config() const { return cfg_; }
  // The anchors [K,T,2] (diffusion head only; undefined otherwise).
  torch::Tensor anchors() const;
  void set_anchors(const torch::Tensor& a);

  Backbone _backbone{nullptr};
  torch::nn::Embedding _keyval_embedding{nullptr}, _query_embedding{nullptr};
  torch::nn::Conv2d _bev_downscale{nullptr};
  torch::nn::Linear _status_encoding{nullptr};
  torch::nn::Sequential _bev_semantic_head{nullptr};
  TransformerDecoder _tf_decoder{nullptr};
  AgentHead _agent_head{nullptr};
  DiffusionTrajectoryHead diffusion_head{nullptr};  // registered as _trajectory_head
  MlpPlannerHead mlp_head{nullptr};
  TransformerPlannerHead transformer_head{nullptr};
  LstmPlannerHead lstm_head{nullptr};
  torch::nn::Sequential bev_proj{nullptr};
  torch::nn::Sequential _mlp{nullptr};  // ego_status_mlp architecture only

  bool is_ego_status_mlp() const { return cfg_.architecture == "ego_status_mlp"; }

  // Multiplies config().status_scale into the weight columns of the first layer that reads the
  // status and clears it: the same function, in the official parameterisation (for export).
  void fold_status_scale();

 private:
  // The status vector times config().status_scale (unchanged when that is empty).
  torch::Tensor scaled_status(const torch::Tensor& status) const;
  ModelConfig cfg_;
};
TORCH_MODULE(PrixModel);

int64_t count_parameters(const torch::nn::Module& m, bool trainable_only = false);

}  // namespace prix::model
