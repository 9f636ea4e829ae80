// `_backbone`: ResNet encoder whose four stages are each recalibrated by CaRT (the residual feeds
// the next stage), then the FPN top-down path from C5 to P3 (spec §3). CaRT modes:
//  * shared   — one CaRT of width D for all stages, 1x1 `projs_in.i` (C_i->D), `projs_out.i` (D->C_i)
//  * separate — `gpts.i`, one CaRT per stage at its own width, no projections
//  * none     — the residual of the pooled-then-upsampled features, no transformer (no params)
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include "prix/model/cart.h"
#include "prix/model/config.h"
#include "prix/model/resnet.h"

namespace prix::model {

struct BackboneOutput {
  torch::Tensor p3;  // [B, fpn_dim, grid_h, grid_w] "local features"
  torch::Tensor c5;  // [B, C5, H/32, W/32] "global features"
};

class BackboneImpl : public torch::nn::Module {
 public:
  explicit BackboneImpl(const ModelConfig& cfg);
  BackboneOutput forward(const torch::Tensor& image);  // image [B,3,H,W] RGB in [0,1]

  ModelConfig cfg;
  ResNetEncoder encoder{nullptr};
  Cart shared_cart{nullptr};
  torch::nn::ModuleList gpts{nullptr}, projs_in{nullptr}, projs_out{nullptr};
  torch::nn::Conv2d c5_to_64{nullptr}, up_conv1{nullptr}, up_conv2{nullptr};

 private:
  torch::Tensor recalibrate(int stage, const torch::Tensor& x);
};
TORCH_MODULE(Backbone);

}  // namespace prix::model
