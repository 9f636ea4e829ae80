#include "prix/model/backbone.h"

#include <torch/nn/functional/upsampling.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/pooling.h>
#include <torch/nn/modules/upsampling.h>

namespace prix::model {

namespace F = torch::nn::functional;

namespace {
torch::Tensor resize_bilinear(const torch::Tensor& x, std::vector<int64_t> size) {
  return F::interpolate(x, F::InterpolateFuncOptions().size(size).mode(torch::kBilinear).align_corners(false));
}
}  // namespace

BackboneImpl::BackboneImpl(const ModelConfig& c) : cfg(c) {
  encoder = register_module("encoder", ResNetEncoder(c.backbone, c.backbone_base_width));
  register_module("avgpool", torch::nn::AdaptiveAvgPool2d(torch::nn::AdaptiveAvgPool2dOptions({c.cart_pool_h, c.cart_pool_w})));
  const int64_t tokens = (int64_t)c.cart_pool_h * c.cart_pool_w;
  const auto& ch = encoder->stage_channels;
  if (c.cart_mode == "shared") {
    shared_cart = register_module("shared_cart", Cart(c.cart_dim, tokens, c.cart_blocks, c.cart_heads,
                                                      c.cart_mlp_ratio, c.cart_dropout));
    projs_in = register_module("projs_in", torch::nn::ModuleList());
    projs_out = register_module("projs_out", torch::nn::ModuleList());
    for (auto ci : ch) projs_in->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(ci, c.cart_dim, 1)));
    for (auto ci : ch) projs_out->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(c.cart_dim, ci, 1)));
  } else if (c.cart_mode == "separate") {
    gpts = register_module("gpts", torch::nn::ModuleList());
    for (auto ci : ch) gpts->push_back(Cart(ci, tokens, c.cart_blocks, c.cart_heads, c.cart_mlp_ratio, c.cart_dropout));
  }
  c5_to_64 = register_module("c5_to_64", torch::nn::Conv2d(torch::nn::Conv2dOptions(ch.back(), c.fpn_dim, 1)));
  register_module("relu", torch::nn::ReLU());
  register_module("up2x", torch::nn::Upsample(torch::nn::UpsampleOptions().scale_factor(std::vector<double>{2.0, 2.0})
                                                  .mode(torch::kBilinear).align_corners(false)));
  register_module("up2fix", torch::nn::Upsample(torch::nn::UpsampleOptions().size(std::vector<int64_t>{c.grid_h, c.grid_w})
                                                    .mode(torch::kBilinear).align_corners(false)));
  up_conv1 = register_module("up_conv1", torch::nn::Conv2d(torch::nn::Conv2dOptions(c.fpn_dim, c.fpn_dim, 3).padding(1)));
  up_conv2 = register_module("up_conv2", torch::nn::Conv2d(torch::nn::Conv2dOptions(c.fpn_dim, c.fpn_dim, 3).padding(1)));
}

torch::Tensor BackboneImpl::recalibrate(int i, const torch::Tensor& x) {
  auto pooled = torch::adaptive_avg_pool2d(x, {cfg.cart_pool_h, cfg.cart_pool_w});
  torch::Tensor r;
  if (cfg.cart_mode == "shared") {
    r = projs_in[i]->as<torch::nn::Conv2dImpl>()->forward(pooled);
    r = shared_cart(r);
    r = projs_out[i]->as<torch::nn::Conv2dImpl>()->forward(r);
  } else if (cfg.cart_mode == "separate") {
    r = gpts[i]->as<CartImpl>()->forward(pooled);
  } else {
    r = pooled;
  }
  return x + resize_bilinear(r, {x.size(2), x.size(3)});
}

BackboneOutput BackboneImpl::forward(const torch::Tensor& image) {
  TORCH_CHECK(image.dim() == 4 && image.size(1) == 3 && image.size(2) == cfg.image_h && image.size(3) == cfg.image_w,
              "backbone expects camera_feature [B,3,", cfg.image_h, ",", cfg.image_w, "], got ", image.sizes());
  torch::Tensor x = image;
  for (int s = 0; s < 4; ++s) x = recalibrate(s, encoder->forward_stage(s, x));
  BackboneOutput out;
  out.c5 = x;
  auto y = torch::relu(c5_to_64(x));
  y = F::interpolate(y, F::InterpolateFuncOptions().scale_factor(std::vector<double>{2.0, 2.0})
                             .mode(torch::kBilinear).align_corners(false));
  y = torch::relu(up_conv1(y));
  y = resize_bilinear(y, {cfg.grid_h, cfg.grid_w});
  out.p3 = torch::relu(up_conv2(y));
  return out;
}

}  // namespace prix::model
