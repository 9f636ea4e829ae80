#include "prix/model/cart.h"

#include <torch/nn/modules/activation.h>

#include <cmath>

namespace prix::model {

CartAttentionImpl::CartAttentionImpl(int64_t d, int64_t h, double p) : heads(h) {
  TORCH_CHECK(d % h == 0, "CaRT width ", d, " not divisible by ", h, " heads");
  q = register_module("q", torch::nn::Linear(d, d));
  k = register_module("k", torch::nn::Linear(d, d));
  v = register_module("v", torch::nn::Linear(d, d));
  proj = register_module("proj", torch::nn::Linear(d, d));
  attn_drop = register_module("attn_drop", Dropout(p));
  resid_drop = register_module("resid_drop", Dropout(p));
}

torch::Tensor CartAttentionImpl::forward(const torch::Tensor& x) {
  const int64_t B = x.size(0), T = x.size(1), D = x.size(2), hs = D / heads;
  auto kk = k(x).view({B, T, heads, hs}).transpose(1, 2);
  auto qq = q(x).view({B, T, heads, hs}).transpose(1, 2);
  auto vv = v(x).view({B, T, heads, hs}).transpose(1, 2);
  auto att = torch::matmul(qq, kk.transpose(-2, -1)) * (1.0 / std::sqrt((double)hs));
  att = attn_drop(torch::softmax(att, -1));
  auto y = torch::matmul(att, vv).transpose(1, 2).contiguous().view({B, T, D});
  return resid_drop(proj(y));
}

CartBlockImpl::CartBlockImpl(int64_t d, int64_t h, int64_t r, double p) {
  ln1 = register_module("ln1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  attn = register_module("attn", CartAttention(d, h, p));
  ln2 = register_module("ln2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  mlp = register_module("mlp", torch::nn::Sequential(torch::nn::Linear(d, r * d), torch::nn::ReLU(),
                                                     torch::nn::Linear(r * d, d), Dropout(p)));
}

torch::Tensor CartBlockImpl::forward(torch::Tensor x) {
  x = x + attn(ln1(x));
  x = x + mlp->forward(ln2(x));
  return x;
}

CartImpl::CartImpl(int64_t d, int64_t tokens, int64_t nblocks, int64_t h, int64_t r, double p) {
  pos_emb = register_parameter("pos_emb", torch::zeros({1, tokens, d}));
  drop = register_module("drop", Dropout(p));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < nblocks; ++i) blocks->push_back(CartBlock(d, h, r, p));
  ln_f = register_module("ln_f", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
}

torch::Tensor CartImpl::forward(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 4 && x.size(2) * x.size(3) == pos_emb.size(1) && x.size(1) == pos_emb.size(2),
              "CaRT expects [B,", pos_emb.size(2), ",h,w] with h*w = ", pos_emb.size(1), ", got ", x.sizes());
  const int64_t B = x.size(0), D = x.size(1), H = x.size(2), W = x.size(3);
  auto t = x.flatten(2).transpose(1, 2);  // [B, H*W, D], token = row*W + col
  t = drop(t + pos_emb);
  for (auto& b : *blocks) t = b->as<CartBlockImpl>()->forward(t);
  t = ln_f(t);
  return t.transpose(1, 2).reshape({B, D, H, W});
}

}  // namespace prix::model
