#include "prix/model/diffusion.h"

#include <torch/torch.h>

#include <cmath>

namespace prix::model {

using torch::indexing::Slice;

DdimSchedule::DdimSchedule() {
  auto betas = torch::linspace(std::sqrt(0.0001), std::sqrt(0.02), kTrainSteps, torch::kFloat32).pow(2);
  alphas_cumprod = torch::cumprod(1.0 - betas, 0);
}

double DdimSchedule::alpha_bar(int64_t t) const {
  if (t < 0) return 1.0;
  return alphas_cumprod[t].item<float>();
}

torch::Tensor DdimSchedule::add_noise(const torch::Tensor& x0, const torch::Tensor& eps, const torch::Tensor& t) const {
  auto ac = alphas_cumprod.to(x0.device()).to(x0.dtype());
  auto a = ac.index({t});
  auto sa = a.pow(0.5), s1a = (1 - a).pow(0.5);
  std::vector<int64_t> shape(x0.dim(), 1);
  shape[0] = x0.size(0);
  return sa.view(shape) * x0 + s1a.view(shape) * eps;
}

torch::Tensor DdimSchedule::step(const torch::Tensor& x0_pred, int64_t t, const torch::Tensor& sample) const {
  // Scalars as float32 tensors, as diffusers computes them.
  auto a_t = alphas_cumprod[t];
  auto a_prev = t - 1 >= 0 ? alphas_cumprod[t - 1] : torch::ones({}, torch::kFloat32);
  auto b_t = 1 - a_t;
  auto eps = (sample - a_t.pow(0.5).to(sample.device()) * x0_pred) / b_t.pow(0.5).to(sample.device());
  auto x0 = x0_pred.clamp(-1.0, 1.0);
  auto dir = (1 - a_prev).pow(0.5).to(sample.device()) * eps;
  return a_prev.pow(0.5).to(sample.device()) * x0 + dir;
}

torch::Tensor normalize_xy(const torch::Tensor& p) {
  auto x = p.index({"...", Slice(0, 1)});
  auto y = p.index({"...", Slice(1, 2)});
  x = 2 * (x + 1.2) / 56.9 - 1;
  y = 2 * (y + 20) / 46 - 1;
  return torch::cat({x, y}, -1);
}

torch::Tensor denormalize_xy(const torch::Tensor& p) {
  auto x = p.index({"...", Slice(0, 1)});
  auto y = p.index({"...", Slice(1, 2)});
  x = (x + 1) / 2 * 56.9 - 1.2;
  y = (y + 1) / 2 * 46 - 20;
  return torch::cat({x, y}, -1);
}

}  // namespace prix::model
