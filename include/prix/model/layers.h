// Building blocks shared by the PRIX modules, registered under PyTorch's own parameter names so
// official state dicts load key for key:
//  * MultiheadAttention: packed `in_proj_weight` [3E,E], `in_proj_bias` [3E], `out_proj` Linear
//    (nn.MultiheadAttention, batch_first, no masks, dropout 0).
//  * TransformerDecoderLayer: post-norm (norm_first=False), ReLU, `self_attn`,
//    `multihead_attn`, `linear1`, `linear2`, `norm1..3` (nn.TransformerDecoderLayer).
//  * sine embeddings of DiffusionDrive (`gen_sineembed_for_position`, `SinusoidalPosEmb`).
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/dropout.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

namespace prix::model {

class MultiheadAttentionImpl : public torch::nn::Module {
 public:
  MultiheadAttentionImpl(int64_t embed_dim, int64_t num_heads);
  // q [B,Lq,E], k/v [B,Lk,E] -> [B,Lq,E]
  torch::Tensor forward(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v);
  void reset_parameters();  // PyTorch's: xavier_uniform in_proj, zero biases

  torch::Tensor in_proj_weight, in_proj_bias;
  torch::nn::Linear out_proj{nullptr};
  int64_t embed_dim, num_heads;
};
TORCH_MODULE(MultiheadAttention);

class TransformerDecoderLayerImpl : public torch::nn::Module {
 public:
  TransformerDecoderLayerImpl(int64_t d_model, int64_t nhead, int64_t dim_ff);
  // tgt [B,Lq,E], memory [B,Lk,E]
  torch::Tensor forward(torch::Tensor tgt, const torch::Tensor& memory);

  MultiheadAttention self_attn{nullptr}, multihead_attn{nullptr};
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};
};
TORCH_MODULE(TransformerDecoderLayer);

// nn.TransformerDecoder without final norm: holds `layers`.
class TransformerDecoderImpl : public torch::nn::Module {
 public:
  TransformerDecoderImpl(int64_t num_layers, int64_t d_model, int64_t nhead, int64_t dim_ff);
  torch::Tensor forward(torch::Tensor tgt, const torch::Tensor& memory);
  torch::nn::ModuleList layers{nullptr};
};
TORCH_MODULE(TransformerDecoder);

// Parameter-free modules that occupy Sequential slots in the official code.
class MishImpl : public torch::nn::Module {
 public:
  torch::Tensor forward(const torch::Tensor& x);
};
TORCH_MODULE(Mish);

// SinusoidalPosEmb(dim): t [N] -> [N, dim] = [sin(t f_i) | cos(t f_i)], f_i = exp(-i ln(1e4)/(dim/2-1)).
class SinusoidalPosEmbImpl : public torch::nn::Module {
 public:
  explicit SinusoidalPosEmbImpl(int64_t dim) : dim(dim) {}
  torch::Tensor forward(const torch::Tensor& t);
  int64_t dim;
};
TORCH_MODULE(SinusoidalPosEmb);

// gen_sineembed_for_position(pos [...,2], hidden_dim): [..., hidden_dim] = [emb(y) | emb(x)],
// emb(v) interleaves sin/cos(2*pi*v / 10000^(j/(hidden/4))) (raw metres).
torch::Tensor sine_embed_position(const torch::Tensor& pos, int64_t hidden_dim);

}  // namespace prix::model
