// ResNet encoder with timm's module names (`conv1, bn1, act1, maxpool, layer1..layer4`, blocks
// `conv1, bn1, conv2, bn2[, conv3, bn3], downsample.{0,1}`), so `_backbone.encoder.*` of an
// official checkpoint loads directly. No classifier. Stages are run one at a time by the
// backbone, because CaRT recalibrates each stage's output before the next stage sees it.
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include <string>
#include <vector>

namespace prix::model {

// conv <- conv * gamma / sqrt(var + eps), bias <- beta - mean * gamma / sqrt(var + eps).
void fold_conv_bn(torch::nn::Conv2d& conv, const torch::nn::BatchNorm2d& bn);

class ResNetBlockImpl : public torch::nn::Module {
 public:
  ResNetBlockImpl(bool bottleneck, int64_t in_ch, int64_t width, int64_t stride);
  torch::Tensor forward(const torch::Tensor& x);
  // Inference only: folds each BatchNorm (eval statistics) into the conv before it; the BNs are
  // then skipped. Irreversible; the state dict no longer matches the official names.
  void fold_batchnorm();
  bool bottleneck, folded = false;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr}, bn3{nullptr};
  torch::nn::Sequential downsample{nullptr};
};
TORCH_MODULE(ResNetBlock);

class ResNetEncoderImpl : public torch::nn::Module {
 public:
  // arch: resnet18 | resnet34 | resnet50; base_width 64 is the standard network.
  ResNetEncoderImpl(const std::string& arch, int64_t base_width);
  // stage 0 = conv1, bn1, act1, maxpool, layer1; stages 1..3 = layer2..layer4.
  torch::Tensor forward_stage(int stage, const torch::Tensor& x);
  void fold_batchnorm();  // see ResNetBlockImpl::fold_batchnorm
  std::vector<int64_t> stage_channels;
  bool folded = false;
  torch::nn::Conv2d conv1{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
};
TORCH_MODULE(ResNetEncoder);

}  // namespace prix::model
