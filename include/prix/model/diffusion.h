// The DDIM noise schedule of the truncated-diffusion head (spec §5.3): diffusers DDIMScheduler,
// 1000 steps, scaled_linear betas (linspace(sqrt(1e-4), sqrt(0.02))^2), prediction "sample",
// clip_sample, set_alpha_to_one, eta = 0 — computed in float32 as diffusers does.
// Also the fixed x/y normalisation of anchor space.
#pragma once
#include <torch/types.h>

namespace prix::model {

class DdimSchedule {
 public:
  DdimSchedule();
  static constexpr int kTrainSteps = 1000;
  torch::Tensor alphas_cumprod;  // [1000] float32
  double alpha_bar(int64_t t) const;  // 1.0 for t < 0 (set_alpha_to_one)
  // x_t = sqrt(abar_t) x0 + sqrt(1-abar_t) eps, per-sample t [B] (x0, eps [B,...]).
  torch::Tensor add_noise(const torch::Tensor& x0, const torch::Tensor& eps, const torch::Tensor& t) const;
  // One DDIM step t -> t-1 with an x0 prediction (eps derived from the unclipped x0, then x0 clipped).
  torch::Tensor step(const torch::Tensor& x0_pred, int64_t t, const torch::Tensor& sample) const;
};

// x_n = 2(x + 1.2)/56.9 - 1, y_n = 2(y + 20)/46 - 1 (input [...,>=2], output [...,2]).
torch::Tensor normalize_xy(const torch::Tensor& xy);
torch::Tensor denormalize_xy(const torch::Tensor& xy_n);

}  // namespace prix::model
