// AutocastScope: bf16 autocast on CPU really lowers conv/matmul, runs layer_norm (which
// LibTorch 1.13's CPU autocast leaves out) in float32 instead of failing, and restores the
// previous autocast state on exit, also when the body throws.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <ATen/autocast_mode.h>

#include "prix/core/error.h"
#include "prix/torchutil/autocast.h"

using namespace prix;

TEST(Autocast, CpuBf16LowersMatmulAndKeepsLayerNormInFloat32) {
  torch::manual_seed(0);
  auto x = torch::randn({4, 16});
  auto w = torch::randn({8, 16});
  torch::nn::LayerNorm ln(torch::nn::LayerNormOptions({8}));
  {
    torch::NoGradGuard g;
    ln->weight.uniform_(0.5, 1.5);
    ln->bias.uniform_(-0.5, 0.5);
  }
  torch::Tensor y, z;
  {
    AutocastScope amp(torch::kCPU, "bf16");
    y = torch::nn::functional::linear(x, w);  // autocast: bf16
    z = ln->forward(y);                       // bf16 activation, float32 weight
  }
  EXPECT_EQ(y.scalar_type(), torch::kBFloat16);
  EXPECT_EQ(z.scalar_type(), torch::kFloat);
  // Oracle: the float32 layer norm of the same bf16 activation, computed by hand.
  auto yf = y.to(torch::kFloat);
  auto mean = yf.mean(-1, true), var = yf.var(-1, false, true);
  auto want = (yf - mean) / torch::sqrt(var + 1e-5) * ln->weight + ln->bias;
  EXPECT_TRUE(torch::allclose(z, want, 1e-5, 1e-5)) << (z - want).abs().max().item<float>();
  // And bf16 is a real approximation of the float32 product (about 3 significant digits).
  auto exact = torch::mm(x, w.t());
  EXPECT_FALSE(torch::equal(yf, exact));
  EXPECT_LT(((yf - exact).abs() / (exact.abs() + 1)).max().item<float>(), 0.03);
}

TEST(Autocast, ScopeRestoresStateAlsoOnThrow) {
  ASSERT_FALSE(at::autocast::is_cpu_enabled());
  { AutocastScope off(torch::kCPU, "fp32"); EXPECT_FALSE(at::autocast::is_cpu_enabled()); }
  try {
    AutocastScope amp(torch::kCPU, "bf16");
    EXPECT_TRUE(at::autocast::is_cpu_enabled());
    EXPECT_EQ(at::autocast::get_autocast_cpu_dtype(), at::kBFloat16);
    throw std::runtime_error("body failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  // Outside any scope a float32 layer norm is untouched by the registered kernel.
  auto x = torch::randn({2, 8});
  EXPECT_EQ(torch::layer_norm(x, {8}).scalar_type(), torch::kFloat);
}

TEST(Autocast, UpcastHalfTouchesOnlyBf16AndFp16) {
  EXPECT_EQ(upcast_half(torch::zeros({2}, torch::kBFloat16)).scalar_type(), torch::kFloat);
  EXPECT_EQ(upcast_half(torch::zeros({2}, torch::kHalf)).scalar_type(), torch::kFloat);
  EXPECT_EQ(upcast_half(torch::zeros({2}, torch::kDouble)).scalar_type(), torch::kDouble);
  EXPECT_EQ(upcast_half(torch::zeros({2}, torch::kLong)).scalar_type(), torch::kLong);
  EXPECT_FALSE(upcast_half(torch::Tensor()).defined());
}

TEST(Autocast, BadPrecisionsAreErrors) {
  EXPECT_THROW(AutocastScope(torch::kCPU, "fp16"), Error);  // fp16 autocast is CUDA-only
  EXPECT_THROW(AutocastScope(torch::kCPU, "int8"), Error);
}
