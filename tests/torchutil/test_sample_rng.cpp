// Per-sample random streams (torchutil/sample_rng.h): what a sample draws depends on its key and
// the draw's position in the scope only — so a batch split over two processes draws exactly the
// rows one process draws for the whole batch — and outside a scope the functions are torch's.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "prix/torchutil/sample_rng.h"

namespace {
namespace tu = prix::torchutil;
using tu::SampleRngScope;
using tu::sample_key;
using tu::sample_rng_active;

const std::vector<uint64_t> kKeys = {sample_key(7, 0, 0), sample_key(7, 0, 1), sample_key(7, 0, 2), sample_key(7, 0, 3)};

// The three draws a training forward makes, in order, for a batch with these keys.
std::vector<torch::Tensor> draws(const std::vector<uint64_t>& keys) {
  SampleRngScope scope(keys);
  const int64_t B = static_cast<int64_t>(keys.size());
  auto t = tu::randint(50, {B}, torch::kLong);
  auto n = tu::randn({B, 20, 8, 2}, torch::kFloat);
  auto d = tu::dropout(torch::ones({B * 4, 16, 16}), 0.25, true);  // batch-major [B·heads, L, L]
  return std::vector<torch::Tensor>{t, n, d};
}

TEST(SampleRng, HalfBatchesDrawTheRowsOfTheWholeBatch) {
  const auto whole = draws(kKeys);
  const auto a = draws({kKeys[0], kKeys[1]}), b = draws({kKeys[2], kKeys[3]});
  for (size_t i = 0; i < whole.size(); ++i) EXPECT_TRUE(torch::equal(whole[i], torch::cat({a[i], b[i]}))) << "draw " << i;
  // Another batch position: a sample keeps its rows.
  const auto swapped = draws({kKeys[3], kKeys[0]});
  EXPECT_TRUE(torch::equal(swapped[1][0], whole[1][3]));
  EXPECT_TRUE(torch::equal(swapped[1][1], whole[1][0]));
  EXPECT_TRUE(torch::equal(swapped[2].slice(0, 4, 8), whole[2].slice(0, 0, 4)));
}

TEST(SampleRng, SamplesAndSuccessiveDrawsDiffer) {
  const auto w = draws(kKeys);
  EXPECT_FALSE(torch::equal(w[1][0], w[1][1]));
  SampleRngScope scope({kKeys[0]});
  auto x = tu::randn({1, 64}, torch::kFloat), y = tu::randn({1, 64}, torch::kFloat);
  EXPECT_FALSE(torch::equal(x, y));
  EXPECT_NE(sample_key(7, 0, 1), sample_key(7, 1, 1));  // another epoch, another stream
  EXPECT_NE(sample_key(7, 0, 1), sample_key(8, 0, 1));
}

TEST(SampleRng, DrawsHaveTheRightDistribution) {
  std::vector<uint64_t> keys;
  for (uint64_t i = 0; i < 64; ++i) keys.push_back(sample_key(1, 0, i));
  SampleRngScope scope(keys);
  auto n = tu::randn({64, 1000}, torch::kDouble);
  EXPECT_NEAR(n.mean().item<double>(), 0.0, 0.01);
  EXPECT_NEAR(n.std().item<double>(), 1.0, 0.01);
  auto t = tu::randint(11, {64, 100}, torch::kLong);
  EXPECT_EQ(t.min().item<int64_t>(), 0);
  EXPECT_EQ(t.max().item<int64_t>(), 10);
  auto d = tu::dropout(torch::ones({64, 1000}), 0.1, true);
  const double kept = (d > 0).to(torch::kDouble).mean().item<double>();
  EXPECT_NEAR(kept, 0.9, 0.005);
  EXPECT_NEAR(d.max().item<double>(), 1.0 / 0.9, 1e-6);  // inverted dropout scale
  EXPECT_TRUE(torch::equal(tu::dropout(torch::ones({64, 3}), 0.1, false), torch::ones({64, 3})));
  EXPECT_THROW(tu::randn({3, 2}, torch::kFloat), std::exception);  // 3 rows for a batch of 64
}

TEST(SampleRng, OutsideAScopeTheyAreTorchsGlobalGenerator) {
  EXPECT_FALSE(sample_rng_active());
  torch::manual_seed(3);
  auto a = tu::randn({4, 5}, torch::kFloat);
  auto ai = tu::randint(50, {4}, torch::kLong);
  auto ad = tu::dropout(torch::ones({4, 50}), 0.5, true);
  torch::manual_seed(3);
  EXPECT_TRUE(torch::equal(a, torch::randn({4, 5})));
  EXPECT_TRUE(torch::equal(ai, torch::randint(0, 50, {4}, torch::kLong)));
  EXPECT_TRUE(torch::equal(ad, torch::dropout(torch::ones({4, 50}), 0.5, true)));
  {
    SampleRngScope s({1, 2});
    EXPECT_TRUE(sample_rng_active());
  }
  EXPECT_FALSE(sample_rng_active());
}

}  // namespace
