// PrixModel: the official V2TransfuserModel of PRIX (spec §1-§5), rooted so that its state-dict
// keys are the official ones inside `_transfuser_model` (e.g. `_backbone.encoder.conv1.weight`).
//
// forward(camera [B,3,H,W] RGB in [0,1], status [B,8]) -> PrixOutputs: the encoder (backbone,
// token memory, planner grid, decoder), the agent and BEV heads, and one planner head
// (planner_head.h) chosen by the config's `planner` and registered as `_trajectory_head`. In
// train() mode the head runs its training pass (the diffusion head: both decoder layers' outputs
// in layer_*); in eval() mode its inference (diffusion: the 2-step truncated denoising).
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <memory>
#include <typeinfo>

#include "prix/model/backbone.h"
#include "prix/model/config.h"
#include "prix/model/driving_model.h"
#include "prix/model/layers.h"
#include "prix/model/outputs.h"
#include "prix/model/planner_head.h"

namespace prix::model {

class AgentHeadImpl : public torch::nn::Module {
 public:
  AgentHeadImpl(int64_t d_model, int64_t hidden, int64_t num_agents);
  // agent queries [B,A,E] -> states [B,A,5] (x,y = 32 tanh, heading = pi tanh), labels [B,A]
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& q);
  torch::nn::Sequential _mlp_states{nullptr}, _mlp_label{nullptr};
};
TORCH_MODULE(AgentHead);

class PrixModelImpl : public DrivingModelImpl {
 public:
  explicit PrixModelImpl(const ModelConfig& cfg);  // cfg.architecture must be prix
  PrixOutputs forward(const torch::Tensor& camera, const torch::Tensor& status, const ForwardOptions& opt = {}) override;

  // Intermediate stages (used by forward, the runtime and tests).
  struct Encoded {
    torch::Tensor p3, c5, keyval, grid, traj_query, agents_query;
  };
  Encoded encode(const torch::Tensor& camera, const torch::Tensor& status);

  bool reads_camera() const override { return true; }
  // The planner head's (PlannerHead::anchors; diffusion only).
  torch::Tensor anchors() const override { return _trajectory_head->anchors(); }
  void set_anchors(const torch::Tensor& a) override { _trajectory_head->set_anchors(a); }
  bool uses_diffusion_timesteps() const override { return _trajectory_head->uses_diffusion_timesteps(); }
  void fold_status_scale() override;  // into _status_encoding.weight
  void fold_batchnorm() override;     // the encoder's

  // The planner head as its own class, e.g. head_as<DiffusionTrajectoryHeadImpl>(); throws if the
  // config chose another head.
  template <class Head>
  Head& head_as() const {
    auto* h = _trajectory_head->as<Head>();
    TORCH_CHECK(h, "model ", cfg_.name, ": planner head '", cfg_.planner, "' is not a ", typeid(Head).name());
    return *h;
  }

  Backbone _backbone{nullptr};
  torch::nn::Embedding _keyval_embedding{nullptr}, _query_embedding{nullptr};
  torch::nn::Conv2d _bev_downscale{nullptr};
  torch::nn::Linear _status_encoding{nullptr};
  torch::nn::Sequential _bev_semantic_head{nullptr};
  TransformerDecoder _tf_decoder{nullptr};
  AgentHead _agent_head{nullptr};
  std::shared_ptr<PlannerHead> _trajectory_head;  // make_planner_head(cfg.planner)
  torch::nn::Sequential bev_proj{nullptr};
};
TORCH_MODULE(PrixModel);

}  // namespace prix::model
