#include "prix/model/layers.h"

#include <torch/nn/functional/activation.h>
#include <torch/nn/init.h>

#include <cmath>

namespace prix::model {

namespace F = torch::nn::functional;

MultiheadAttentionImpl::MultiheadAttentionImpl(int64_t e, int64_t h) : embed_dim(e), num_heads(h) {
  TORCH_CHECK(e % h == 0, "MultiheadAttention: embed_dim ", e, " not divisible by heads ", h);
  in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * e, e}));
  in_proj_bias = register_parameter("in_proj_bias", torch::empty({3 * e}));
  out_proj = register_module("out_proj", torch::nn::Linear(e, e));
  reset_parameters();
}

void MultiheadAttentionImpl::reset_parameters() {
  torch::NoGradGuard g;
  torch::nn::init::xavier_uniform_(in_proj_weight);
  in_proj_bias.zero_();
  out_proj->bias.zero_();
}

torch::Tensor MultiheadAttentionImpl::forward(const torch::Tensor& q, const torch::Tensor& k,
                                              const torch::Tensor& v) {
  TORCH_CHECK(q.dim() == 3 && k.dim() == 3 && v.dim() == 3 && q.size(2) == embed_dim,
              "MultiheadAttention expects [B,L,", embed_dim, "] inputs, got ", q.sizes());
  const int64_t B = q.size(0), Lq = q.size(1), Lk = k.size(1), E = embed_dim, H = num_heads, D = E / H;
  auto w = in_proj_weight.chunk(3, 0);
  auto b = in_proj_bias.chunk(3, 0);
  auto qp = torch::nn::functional::linear(q, w[0], b[0]);
  auto kp = torch::nn::functional::linear(k, w[1], b[1]);
  auto vp = torch::nn::functional::linear(v, w[2], b[2]);
  qp = qp.view({B, Lq, H, D}).transpose(1, 2);
  kp = kp.view({B, Lk, H, D}).transpose(1, 2);
  vp = vp.view({B, Lk, H, D}).transpose(1, 2);
  // PyTorch scales q before the product; same rounding order here.
  qp = qp * (1.0 / std::sqrt((double)D));
  auto attn = torch::softmax(torch::matmul(qp, kp.transpose(-2, -1)), -1);
  auto out = torch::matmul(attn, vp).transpose(1, 2).reshape({B, Lq, E});
  return out_proj(out);
}

TransformerDecoderLayerImpl::TransformerDecoderLayerImpl(int64_t d, int64_t h, int64_t ff) {
  self_attn = register_module("self_attn", MultiheadAttention(d, h));
  multihead_attn = register_module("multihead_attn", MultiheadAttention(d, h));
  linear1 = register_module("linear1", torch::nn::Linear(d, ff));
  linear2 = register_module("linear2", torch::nn::Linear(ff, d));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d}).eps(1e-5)));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d}).eps(1e-5)));
  norm3 = register_module("norm3", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d}).eps(1e-5)));
}

torch::Tensor TransformerDecoderLayerImpl::forward(torch::Tensor x, const torch::Tensor& memory) {
  // Post-norm, dropout 0 (the official decoder is built with dropout=0.0).
  x = norm1(x + self_attn(x, x, x));
  x = norm2(x + multihead_attn(x, memory, memory));
  x = norm3(x + linear2(torch::relu(linear1(x))));
  return x;
}

TransformerDecoderImpl::TransformerDecoderImpl(int64_t n, int64_t d, int64_t h, int64_t ff) {
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < n; ++i) layers->push_back(TransformerDecoderLayer(d, h, ff));
}

torch::Tensor TransformerDecoderImpl::forward(torch::Tensor x, const torch::Tensor& memory) {
  for (auto& m : *layers) x = m->as<TransformerDecoderLayerImpl>()->forward(x, memory);
  return x;
}

torch::Tensor MishImpl::forward(const torch::Tensor& x) { return x * torch::tanh(F::softplus(x)); }

torch::Tensor SinusoidalPosEmbImpl::forward(const torch::Tensor& t) {
  const int64_t half = dim / 2;
  const double scale = std::log(10000.0) / (double)(half - 1);
  auto f = torch::exp(torch::arange(half, t.options().dtype(torch::kFloat32)) * -scale);
  auto e = t.to(torch::kFloat32).unsqueeze(1) * f.unsqueeze(0);
  return torch::cat({e.sin(), e.cos()}, -1);
}

torch::Tensor sine_embed_position(const torch::Tensor& pos, int64_t hidden_dim) {
  const int64_t half = hidden_dim / 2;
  const double scale = 2.0 * M_PI;
  auto dim_t = torch::arange(half, pos.options().dtype(torch::kFloat32));
  // 10000 ** (2 * (dim_t // 2) / half), evaluated like PyTorch (floor-divide, then power).
  dim_t = torch::pow(10000.0, 2 * torch::floor_divide(dim_t, 2) / (double)half);
  auto x_embed = pos.select(-1, 0) * scale;
  auto y_embed = pos.select(-1, 1) * scale;
  auto px = x_embed.unsqueeze(-1) / dim_t;
  auto py = y_embed.unsqueeze(-1) / dim_t;
  using torch::indexing::Slice;
  auto interleave = [](const torch::Tensor& p) {
    return torch::stack({p.index({"...", Slice(0, torch::indexing::None, 2)}).sin(),
                         p.index({"...", Slice(1, torch::indexing::None, 2)}).cos()},
                        -1)
        .flatten(-2);
  };
  return torch::cat({interleave(py), interleave(px)}, -1);
}

}  // namespace prix::model
