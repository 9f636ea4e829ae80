#include "prix/model/resnet.h"

#include <torch/nn/functional/pooling.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/pooling.h>

#include "prix/core/error.h"
#include "prix/torchutil/sync_batchnorm.h"

namespace prix::model {

namespace {
torch::nn::Conv2d conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad) {
  auto c = torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(false));
  // timm ResNet init: kaiming normal, fan_out, relu.
  torch::NoGradGuard g;
  torch::nn::init::kaiming_normal_(c->weight, 0.0, torch::kFanOut, torch::kReLU);
  return c;
}
torch::nn::BatchNorm2d bn(int64_t c) { return torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(c)); }
}  // namespace

ResNetBlockImpl::ResNetBlockImpl(bool bneck, int64_t in_ch, int64_t width, int64_t stride) : bottleneck(bneck) {
  const int64_t out_ch = bneck ? width * 4 : width;
  if (bneck) {
    conv1 = register_module("conv1", conv(in_ch, width, 1, 1, 0));
    bn1 = register_module("bn1", bn(width));
    conv2 = register_module("conv2", conv(width, width, 3, stride, 1));
    bn2 = register_module("bn2", bn(width));
    conv3 = register_module("conv3", conv(width, out_ch, 1, 1, 0));
    bn3 = register_module("bn3", bn(out_ch));
  } else {
    conv1 = register_module("conv1", conv(in_ch, width, 3, stride, 1));
    bn1 = register_module("bn1", bn(width));
    conv2 = register_module("conv2", conv(width, width, 3, 1, 1));
    bn2 = register_module("bn2", bn(width));
  }
  // timm's zero_init_last: the last BN of each residual branch starts at gamma = 0.
  {
    torch::NoGradGuard g;
    (bneck ? bn3 : bn2)->weight.zero_();
  }
  if (stride != 1 || in_ch != out_ch) {
    downsample = register_module("downsample", torch::nn::Sequential(conv(in_ch, out_ch, 1, stride, 0), bn(out_ch)));
  }
}

torch::Tensor ResNetBlockImpl::forward(const torch::Tensor& x) {
  if (folded) {
    auto y = torch::relu(conv1(x));
    y = bottleneck ? conv3(torch::relu(conv2(y))) : conv2(y);
    auto sc = downsample ? downsample[0]->as<torch::nn::Conv2dImpl>()->forward(x) : x;
    return torch::relu(y.add_(sc));
  }
  // torchutil::batch_norm: the module's own forward unless the trainer synchronises statistics
  // across processes (SyncBN).
  using torchutil::batch_norm;
  auto y = torch::relu(batch_norm(bn1, conv1(x)));
  if (bottleneck) {
    y = torch::relu(batch_norm(bn2, conv2(y)));
    y = batch_norm(bn3, conv3(y));
  } else {
    y = batch_norm(bn2, conv2(y));
  }
  torch::Tensor sc = x;
  if (downsample) {
    torch::nn::BatchNorm2d dbn(std::dynamic_pointer_cast<torch::nn::BatchNorm2dImpl>(downsample->ptr(1)));
    sc = batch_norm(dbn, downsample[0]->as<torch::nn::Conv2dImpl>()->forward(x));
  }
  return torch::relu(y + sc);
}

void fold_conv_bn(torch::nn::Conv2d& conv, const torch::nn::BatchNorm2d& bn) {
  torch::NoGradGuard g;
  auto scale = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());
  auto bias = bn->bias - bn->running_mean * scale;
  if (conv->bias.defined()) bias = bias + conv->bias * scale;
  conv->weight.mul_(scale.view({-1, 1, 1, 1}));
  conv->bias = bias.contiguous();
}

void ResNetBlockImpl::fold_batchnorm() {
  if (folded) return;
  fold_conv_bn(conv1, bn1);
  fold_conv_bn(conv2, bn2);
  if (bottleneck) fold_conv_bn(conv3, bn3);
  if (downsample) {
    torch::nn::Conv2d dc(std::dynamic_pointer_cast<torch::nn::Conv2dImpl>(downsample->ptr(0)));
    fold_conv_bn(dc, torch::nn::BatchNorm2d(std::dynamic_pointer_cast<torch::nn::BatchNorm2dImpl>(downsample->ptr(1))));
  }
  folded = true;
}

void ResNetEncoderImpl::fold_batchnorm() {
  if (folded) return;
  fold_conv_bn(conv1, bn1);
  for (auto* seq : {&layer1, &layer2, &layer3, &layer4})
    for (size_t i = 0; i < (*seq)->size(); ++i) std::dynamic_pointer_cast<ResNetBlockImpl>((*seq)->ptr(i))->fold_batchnorm();
  folded = true;
}

ResNetEncoderImpl::ResNetEncoderImpl(const std::string& arch, int64_t w) {
  std::vector<int> counts;
  bool bneck = false;
  if (arch == "resnet18") counts = {2, 2, 2, 2};
  else if (arch == "resnet34") counts = {3, 4, 6, 3};
  else if (arch == "resnet50") counts = {3, 4, 6, 3}, bneck = true;
  else throw Error("unknown backbone '" + arch + "' (valid: resnet18, resnet34, resnet50)");
  conv1 = register_module("conv1", conv(3, w, 7, 2, 3));
  bn1 = register_module("bn1", bn(w));
  register_module("act1", torch::nn::ReLU());
  register_module("maxpool", torch::nn::MaxPool2d(torch::nn::MaxPool2dOptions(3).stride(2).padding(1)));
  int64_t in_ch = w;
  torch::nn::Sequential* layers[4] = {&layer1, &layer2, &layer3, &layer4};
  for (int s = 0; s < 4; ++s) {
    const int64_t width = w << s;
    torch::nn::Sequential seq;
    for (int b = 0; b < counts[s]; ++b) {
      seq->push_back(ResNetBlock(bneck, in_ch, width, (b == 0 && s > 0) ? 2 : 1));
      in_ch = bneck ? width * 4 : width;
    }
    *layers[s] = register_module("layer" + std::to_string(s + 1), seq);
    stage_channels.push_back(in_ch);
  }
}

torch::Tensor ResNetEncoderImpl::forward_stage(int stage, const torch::Tensor& x) {
  switch (stage) {
    case 0: {
      auto y = torch::relu(folded ? conv1(x) : torchutil::batch_norm(bn1, conv1(x)));
      y = torch::max_pool2d(y, {3, 3}, {2, 2}, {1, 1});
      return layer1->forward(y);
    }
    case 1: return layer2->forward(x);
    case 2: return layer3->forward(x);
    case 3: return layer4->forward(x);
  }
  TORCH_CHECK(false, "ResNet stage index out of range: ", stage);
}

}  // namespace prix::model
