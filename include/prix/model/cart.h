// CaRT: the transformer that recalibrates every ResNet stage (spec §3.2). Official names
// (TinyGPT in the separate-SA backbone): `pos_emb` [1,T,D], `blocks.{i}.{ln1, attn.{q,k,v,proj},
// ln2, mlp.{0,2}}`, `ln_f`. Pre-norm blocks, multi-head self-attention with separate q/k/v,
// ReLU MLP, dropout p on embeddings, attention, residuals.
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include "prix/model/dropout.h"
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

namespace prix::model {

class CartAttentionImpl : public torch::nn::Module {
 public:
  CartAttentionImpl(int64_t dim, int64_t heads, double pdrop);
  torch::Tensor forward(const torch::Tensor& x);  // [B,T,D]
  torch::nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, proj{nullptr};
  Dropout attn_drop{nullptr}, resid_drop{nullptr};
  int64_t heads;
};
TORCH_MODULE(CartAttention);

class CartBlockImpl : public torch::nn::Module {
 public:
  CartBlockImpl(int64_t dim, int64_t heads, int64_t mlp_ratio, double pdrop);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr};
  CartAttention attn{nullptr};
  torch::nn::Sequential mlp{nullptr};
};
TORCH_MODULE(CartBlock);

class CartImpl : public torch::nn::Module {
 public:
  CartImpl(int64_t dim, int64_t tokens, int64_t blocks, int64_t heads, int64_t mlp_ratio, double pdrop);
  // x [B,D,h,w] with h*w == tokens -> same shape, recalibrated.
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor pos_emb;
  Dropout drop{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::LayerNorm ln_f{nullptr};
};
TORCH_MODULE(Cart);

}  // namespace prix::model
