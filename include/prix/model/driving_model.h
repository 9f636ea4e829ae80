// DrivingModel: what every trainable planner (NAVSIM's "agent") offers the commands. Two
// implementations, chosen by the config's `architecture` through create_model:
//   prix            PrixModel (prix_model.h): the PRIX network, its planner head chosen by `planner`
//   ego_status_mlp  EgoStatusMlp (ego_status_mlp.h): NAVSIM's blind baseline, status vector only
// Training, inference, evaluation, the demo and weight import/export hold a DrivingModel and ask
// it (reads_camera(), anchors(), ...) rather than looking at the config.
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "prix/model/config.h"
#include "prix/model/outputs.h"
#include "prix/model/planner_head.h"

namespace prix::model {

struct ForwardOptions : HeadOptions {
  bool aux_heads = true;  // agent boxes + BEV map (skip at deployment)
};

class DrivingModelImpl : public torch::nn::Module {
 public:
  // camera [B,3,H,W] RGB in [0,1], status [B,status_dim] -> PrixOutputs. train() mode: the
  // training pass (layer_* filled); eval() mode: inference.
  virtual PrixOutputs forward(const torch::Tensor& camera, const torch::Tensor& status, const ForwardOptions& opt = {}) = 0;
  // Whether forward reads `camera`; if not, the data loaders skip the images (any [B,...]
  // tensor may be passed).
  virtual bool reads_camera() const = 0;
  // The planner's anchors [K,T,2], undefined when it has none (see PlannerHead::anchors).
  virtual torch::Tensor anchors() const { return {}; }
  // Replaces the anchors (same shape); throws for a model without anchors.
  virtual void set_anchors(const torch::Tensor& a);
  // Whether a training forward noises at diffusion timesteps (ForwardOptions::timesteps applies).
  virtual bool uses_diffusion_timesteps() const { return false; }
  // Multiplies config().status_scale into the weight columns of the first layer that reads the
  // status and clears it: the same function, in the official parameterisation (for export).
  virtual void fold_status_scale() = 0;
  // Folds BatchNorm into the preceding convolutions (inference only); nothing without BatchNorm.
  virtual void fold_batchnorm() {}

  const ModelConfig& config() const { return cfg_; }

 protected:
  explicit DrivingModelImpl(const ModelConfig& cfg);  // validates cfg
  // TORCH_CHECKs status [B, status_dim].
  void check_status(const torch::Tensor& status) const;
  // The status vector times config().status_scale (unchanged when that is empty).
  torch::Tensor scaled_status(const torch::Tensor& status) const;
  // fold_status_scale for the layer whose weight [out, status_dim] is `w`.
  void fold_status_scale_into(torch::Tensor w);
  ModelConfig cfg_;
};

// A module holder for any DrivingModelImpl; a PrixModel or EgoStatusMlp converts to it.
class DrivingModel : public torch::nn::ModuleHolder<DrivingModelImpl> {
 public:
  using Base = torch::nn::ModuleHolder<DrivingModelImpl>;
  /* implicit */ DrivingModel(std::nullptr_t) : Base(nullptr) {}
  /* implicit */ DrivingModel(std::shared_ptr<DrivingModelImpl> m) : Base(std::move(m)) {}
  template <typename M, typename = std::enable_if_t<std::is_base_of_v<DrivingModelImpl, M>>>
  /* implicit */ DrivingModel(const torch::nn::ModuleHolder<M>& m)
      : Base(m.is_empty() ? nullptr : std::shared_ptr<DrivingModelImpl>(m.ptr())) {}
};

// The architectures create_model knows, by config name.
const std::vector<std::string>& architecture_names();
// The model cfg.architecture names, freshly initialised (torch's global generator). An unknown
// architecture is a ConfigError listing the known ones.
DrivingModel create_model(const ModelConfig& cfg);

int64_t count_parameters(const torch::nn::Module& m, bool trainable_only = false);

}  // namespace prix::model
