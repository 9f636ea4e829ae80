// Hand-computed values for the pieces that are easy to get wrong: DDIM schedule, sine embeddings,
// x/y normalisation, one DDIM update.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "prix/model/diffusion.h"
#include "prix/model/layers.h"

using namespace prix::model;

TEST(Ddim, ScheduleMatchesSpecTable) {
  DdimSchedule s;
  struct Row { int t; double abar, sq, sq1; };
  // spec prix-model.md §5.3 table + Appendix C (t = 9)
  for (Row r : {Row{8, 0.9990022, 0.9995009, 0.0315886}, Row{9, 0.9988772, 0.9994385, 0.0335078},
                Row{10, 0.9987493, 0.9993744, 0.0353650}, Row{49, 0.9911162, 0.9955482, 0.0942538}}) {
    // The table has 7 decimals; float32 arithmetic adds ~6e-8.
    EXPECT_NEAR(s.alpha_bar(r.t), r.abar, 1.1e-7) << "t=" << r.t;
    EXPECT_NEAR(std::sqrt(s.alpha_bar(r.t)), r.sq, 1.1e-7) << "t=" << r.t;
    EXPECT_NEAR(std::sqrt(1 - s.alpha_bar(r.t)), r.sq1, 1e-6) << "t=" << r.t;
  }
  EXPECT_DOUBLE_EQ(s.alpha_bar(-1), 1.0);  // set_alpha_to_one
  // beta_0 = 1e-4 exactly -> abar_0 = 0.9999
  EXPECT_NEAR(s.alpha_bar(0), 0.9999, 1e-7);
}

TEST(Ddim, OneUpdateByHand) {
  DdimSchedule s;
  const double a10 = 0.9987493, a9 = 0.9988772;
  // inside the clip range
  {
    auto x = torch::full({1, 1, 1, 2}, 0.5f), x0 = torch::full({1, 1, 1, 2}, 0.3f);
    double eps = (0.5 - std::sqrt(a10) * 0.3) / std::sqrt(1 - a10);
    double want = std::sqrt(a9) * 0.3 + std::sqrt(1 - a9) * eps;
    EXPECT_NEAR(s.step(x0, 10, x)[0][0][0][0].item<float>(), want, 2e-5);
  }
  // outside: eps from the unclipped prediction, then x0 clipped to 1
  {
    auto x = torch::full({1, 1, 1, 2}, 0.9f), x0 = torch::full({1, 1, 1, 2}, 1.5f);
    double eps = (0.9 - std::sqrt(a10) * 1.5) / std::sqrt(1 - a10);
    double want = std::sqrt(a9) * 1.0 + std::sqrt(1 - a9) * eps;
    EXPECT_NEAR(s.step(x0, 10, x)[0][0][0][0].item<float>(), want, 2e-5);
  }
  // last step t=0 -> prev alpha = 1: result is the clipped x0 itself
  {
    auto x = torch::full({1, 1, 1, 2}, 0.2f), x0 = torch::full({1, 1, 1, 2}, -1.7f);
    EXPECT_NEAR(s.step(x0, 0, x)[0][0][0][0].item<float>(), -1.0, 1e-6);
  }
}

TEST(Ddim, AddNoiseByHand) {
  DdimSchedule s;
  auto x0 = torch::tensor({0.25f, -0.5f}).view({1, 1, 1, 2});
  auto eps = torch::tensor({1.0f, 2.0f}).view({1, 1, 1, 2});
  auto y = s.add_noise(x0, eps, torch::tensor({8}, torch::kLong));
  EXPECT_NEAR(y[0][0][0][0].item<float>(), 0.9995009 * 0.25 + 0.0315886 * 1.0, 1e-6);
  EXPECT_NEAR(y[0][0][0][1].item<float>(), 0.9995009 * -0.5 + 0.0315886 * 2.0, 1e-6);
}

TEST(Normalisation, XYRangeEndsAndInverse) {
  auto p = torch::tensor({-1.2f, -20.f, 55.7f, 26.f, 27.25f, 3.f}).view({3, 2});
  auto n = normalize_xy(p);
  EXPECT_NEAR(n[0][0].item<float>(), -1, 1e-6);
  EXPECT_NEAR(n[0][1].item<float>(), -1, 1e-6);
  EXPECT_NEAR(n[1][0].item<float>(), 1, 1e-6);
  EXPECT_NEAR(n[1][1].item<float>(), 1, 1e-6);
  EXPECT_NEAR(n[2][0].item<float>(), 0, 1e-6);
  EXPECT_NEAR(n[2][1].item<float>(), 2 * 23.0 / 46 - 1, 1e-6);
  EXPECT_TRUE(torch::allclose(denormalize_xy(n), p, 1e-5, 1e-5));
}

TEST(SineEmbedding, PositionMatchesClosedForm) {
  // [emb(y) 32 | emb(x) 32], emb(v)[2j] = sin(2 pi v / 10000^(j/16)), [2j+1] = cos(same)
  const double x = 3.7, y = -1.25;
  auto e = sine_embed_position(torch::tensor({(float)x, (float)y}).view({1, 2}), 64)[0];
  ASSERT_EQ(e.size(0), 64);
  for (int j = 0; j < 16; ++j) {
    const double d = std::pow(10000.0, j / 16.0);
    EXPECT_NEAR(e[2 * j].item<float>(), std::sin(2 * M_PI * y / d), 2e-5) << j;
    EXPECT_NEAR(e[2 * j + 1].item<float>(), std::cos(2 * M_PI * y / d), 2e-5) << j;
    EXPECT_NEAR(e[32 + 2 * j].item<float>(), std::sin(2 * M_PI * x / d), 2e-5) << j;
    EXPECT_NEAR(e[32 + 2 * j + 1].item<float>(), std::cos(2 * M_PI * x / d), 2e-5) << j;
  }
  // hand value: y = -1.25 at j = 0 -> sin(-2.5 pi) = -1, cos = 0
  EXPECT_NEAR(e[0].item<float>(), -1.0, 1e-5);
  EXPECT_NEAR(e[1].item<float>(), 0.0, 1e-5);
}

TEST(SineEmbedding, TimestepMatchesClosedForm) {
  SinusoidalPosEmb emb(256);
  auto e = emb->forward(torch::tensor({10}, torch::kLong))[0];
  for (int i : {0, 1, 50, 127}) {
    const double f = std::exp(-i * std::log(10000.0) / 127.0);
    EXPECT_NEAR(e[i].item<float>(), std::sin(10 * f), 1e-5) << i;
    EXPECT_NEAR(e[128 + i].item<float>(), std::cos(10 * f), 1e-5) << i;
  }
}

TEST(Layers, MultiheadAttentionOneKeyIsValueProjection) {
  // With one key, softmax is 1 and the output is out_proj(v_proj(kv)) for every query (spec §5.3.1 step 3).
  torch::manual_seed(3);
  MultiheadAttention mha(16, 4);
  auto q = torch::randn({2, 5, 16}), kv = torch::randn({2, 1, 16});
  auto y = mha(q, kv, kv);
  auto wv = mha->in_proj_weight.slice(0, 32, 48), bv = mha->in_proj_bias.slice(0, 32, 48);
  auto want = mha->out_proj(torch::nn::functional::linear(kv, wv, bv)).expand({2, 5, 16});
  EXPECT_TRUE(torch::allclose(y, want, 1e-5, 1e-5));
}
