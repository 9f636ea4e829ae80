#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "prix/train/losses.h"

using namespace prix::train;

namespace {
double softplus(double x) { return std::log1p(std::exp(x)); }
double sig(double x) { return 1.0 / (1.0 + std::exp(-x)); }
// Scalar focal term, written from the definition.
double focal(double x, double t, double g = 2.0, double a = 0.25) {
  const double p = sig(x);
  const double ce = t > 0.5 ? softplus(-x) : softplus(x);
  const double pt = t > 0.5 ? p : 1 - p;
  const double at = t > 0.5 ? a : 1 - a;
  return at * std::pow(1 - pt, g) * ce;
}
double item(const torch::Tensor& t) { return t.item<double>(); }
auto f64() { return torch::TensorOptions().dtype(torch::kDouble); }
}  // namespace

TEST(Losses, FocalHandValues) {
  // x = 0, t = 1: 0.25·0.5²·ln2; x = 2, t = 0: 0.75·σ(2)²·ln(1+e²).
  const auto l = sigmoid_focal_loss(torch::tensor({0.0, 2.0}, f64()), torch::tensor({1.0, 0.0}, f64()), 2.0, 0.25);
  const double h0 = 0.25 * 0.25 * std::log(2.0);
  const double p2 = 1.0 / (1.0 + std::exp(-2.0));
  const double h1 = 0.75 * p2 * p2 * std::log(1.0 + std::exp(2.0));
  EXPECT_NEAR(item(l), (h0 + h1) / 2, 1e-12);
  EXPECT_NEAR((h0 + h1) / 2, 0.640440, 1e-6);  // the number worked out on paper
}

TEST(Losses, TrajectoryTwoLayersHandValues) {
  // B = 2, K = 3 anchors, T = 2 waypoints.
  const auto anchors = torch::tensor({0.0, 0.0, 1.0, 0.0,     // anchor 0: straight slow
                                      0.0, 0.0, 4.0, 0.0,     // anchor 1: straight fast
                                      0.0, 0.0, 1.0, 2.0},    // anchor 2: left
                                     f64()).view({3, 2, 2});
  // Sample 0 is nearest anchor 1, sample 1 nearest anchor 2.
  const auto gt = torch::tensor({0.5, 0.0, 0.0, 3.5, 0.1, 0.05,  //
                                 0.3, 0.4, 0.2, 1.0, 2.2, 0.9},
                                f64()).view({2, 2, 3});
  EXPECT_TRUE(torch::equal(nearest_anchor_mode(gt, anchors), torch::tensor({1, 2}, torch::kLong)));
  auto modes0 = torch::arange(2 * 3 * 2 * 3, f64()).view({2, 3, 2, 3}) * 0.1;
  auto modes1 = modes0 * -0.5 + 1.0;
  auto s0 = torch::tensor({-1.0, 0.5, 2.0, 0.0, 1.0, -3.0}, f64()).view({2, 3});
  auto s1 = torch::tensor({0.3, -0.2, 0.1, 1.5, -1.5, 0.7}, f64()).view({2, 3});
  modes0.requires_grad_(true);
  s0.requires_grad_(true);
  LossConfig cfg;
  const auto r = trajectory_loss({modes0, modes1}, {s0, s1}, gt, anchors, cfg);

  const int target[2] = {1, 2};
  auto hand_layer = [&](const torch::Tensor& m, const torch::Tensor& s, double& fl, double& l1) {
    fl = 0;
    l1 = 0;
    for (int b = 0; b < 2; ++b) {
      for (int k = 0; k < 3; ++k) fl += focal(s[b][k].item<double>(), k == target[b] ? 1.0 : 0.0);
      for (int t = 0; t < 2; ++t)
        for (int c = 0; c < 3; ++c) l1 += std::abs(m[b][target[b]][t][c].item<double>() - gt[b][t][c].item<double>());
    }
    fl /= 6;
    l1 /= 12;
  };
  double f0, r0, f1, r1;
  hand_layer(modes0.detach(), s0.detach(), f0, r0);
  hand_layer(modes1, s1, f1, r1);
  EXPECT_NEAR(item(r.cls[0]), f0, 1e-12);
  EXPECT_NEAR(item(r.reg[0]), r0, 1e-12);
  EXPECT_NEAR(item(r.cls[1]), f1, 1e-12);
  EXPECT_NEAR(item(r.reg[1]), r1, 1e-12);
  EXPECT_NEAR(item(r.total), 10 * f0 + 8 * r0 + 10 * f1 + 8 * r1, 1e-12);
  // Gradient reaches only the target modes' regressions.
  r.total.backward();
  const auto g = modes0.grad();
  EXPECT_EQ(g[0][0].abs().sum().item<double>(), 0.0);
  EXPECT_GT(g[0][1].abs().sum().item<double>(), 0.0);
  EXPECT_GT(g[1][2].abs().sum().item<double>(), 0.0);
  EXPECT_TRUE(s0.grad().defined());
}

// trajectory_cls_soft_m: the soft target by hand, and inside the focal loss (written from its
// definition for a target in [0, 1]); the regression is unchanged, and a tiny s is the one-hot.
TEST(Losses, SoftModeTargetsHandValues) {
  const auto d = torch::tensor({1.0, 2.0, 4.0, 0.5, 0.5, 3.0}, f64()).view({2, 3});
  const auto t = soft_mode_targets(d, 2.0);
  const double want[6] = {1.0, std::exp(-0.5), std::exp(-1.5), 1.0, 1.0, std::exp(-1.25)};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(t.view({-1})[i].item<double>(), want[i], 1e-12) << i;
  EXPECT_THROW(soft_mode_targets(d, 0.0), c10::Error);

  const auto anchors = torch::tensor({0.0, 0.0, 1.0, 0.0,  //
                                      0.0, 0.0, 4.0, 0.0,  //
                                      0.0, 0.0, 1.0, 2.0},
                                     f64()).view({3, 2, 2});
  const auto gt = torch::tensor({0.5, 0.0, 0.0, 3.5, 0.1, 0.05}, f64()).view({1, 2, 3});
  // Distances by hand (waypoint 0 is 0.5 m from every anchor's first point; waypoint 1 is (3.5, 0.1)).
  const double dk[3] = {(0.5 + std::hypot(2.5, 0.1)) / 2, (0.5 + std::hypot(0.5, 0.1)) / 2, (0.5 + std::hypot(2.5, 1.9)) / 2};
  const auto dist = anchor_distances(gt, anchors);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(dist[0][k].item<double>(), dk[k], 1e-12);
  const auto modes = torch::arange(3 * 2 * 3, f64()).view({1, 3, 2, 3}) * 0.1;
  const auto scores = torch::tensor({-1.0, 0.5, 2.0}, f64()).view({1, 3});
  LossConfig cfg;
  cfg.trajectory_cls_soft_m = 1.0;
  const auto r = trajectory_loss({modes}, {scores}, gt, anchors, cfg);
  double fl = 0;
  for (int k = 0; k < 3; ++k) {
    const double tk = std::exp(-(dk[k] - dk[1]) / 1.0), x = scores[0][k].item<double>(), p = sig(x);
    const double ce = -tk * std::log(p) - (1 - tk) * std::log(1 - p);
    fl += (0.25 * tk + 0.75 * (1 - tk)) * std::pow((1 - p) * tk + p * (1 - tk), 2.0) * ce;
  }
  EXPECT_NEAR(item(r.cls[0]), fl / 3, 1e-12);
  LossConfig hard;
  const auto h = trajectory_loss({modes}, {scores}, gt, anchors, hard);
  EXPECT_NEAR(item(r.reg[0]), item(h.reg[0]), 0.0);  // the nearest anchor's mode, either way
  EXPECT_TRUE(torch::equal(r.target_mode, h.target_mode));
  cfg.trajectory_cls_soft_m = 1e-9;
  EXPECT_NEAR(item(trajectory_loss({modes}, {scores}, gt, anchors, cfg).cls[0]), item(h.cls[0]), 1e-12);
}

TEST(Losses, AgentHungarianHandValues) {
  // One sample, 2 predictions, 2 GT slots of which slot 1 is valid.
  auto ps = torch::tensor({1.1, 2.2, 0.0, 4.0, 2.0, -5.0, 0.0, 0.0, 1.0, 1.0}, f64()).view({1, 2, 5});
  auto pl = torch::tensor({3.0, -2.0}, f64()).view({1, 2});
  const auto gs = torch::tensor({0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 0.1, 4.0, 2.0}, f64()).view({1, 2, 5});
  const auto gv = torch::tensor({false, true}).view({1, 2});
  // Costs: [0,0] 10·sp(3) = 30.49, [0,1] 10·sp(−3) + 0.3 = 0.786, [1,0] 10·sp(−2) = 1.269,
  // [1,1] 10·sp(2) + 8 = 29.27 -> pred 0 ↔ GT 1, pred 1 ↔ GT 0.
  const auto r = agent_loss(ps, pl, gs, gv, LossConfig{});
  EXPECT_EQ(r.matched_gt[0], (std::vector<int>{1, 0}));
  EXPECT_NEAR(item(r.box), 0.1 + 0.2 + 0.1, 1e-12);
  EXPECT_NEAR(item(r.cls), (softplus(-3.0) + softplus(-2.0)) / 2, 1e-12);
}

TEST(Losses, AgentMatchesBruteForceOnRandomBatch) {
  // B = 3, A = 4: compare with an exhaustive search over all 24 permutations per sample and the
  // loss formulas evaluated by hand loops. Sample 2 has no valid GT.
  torch::manual_seed(5);
  const int B = 3, A = 4;
  const auto ps = torch::randn({B, A, 5}, f64()) * 3;
  const auto pl = torch::randn({B, A}, f64()) * 2;
  const auto gs = torch::randn({B, A, 5}, f64()) * 3;
  auto gv = torch::tensor({1, 0, 1, 1, 0, 1, 0, 0, 0, 0, 0, 0}, torch::kLong).view({B, A}).to(torch::kBool);
  const auto r = agent_loss(ps, pl, gs, gv, LossConfig{});
  double box = 0, cls = 0;
  int nvalid = 0;
  for (int b = 0; b < B; ++b) {
    std::vector<int> perm(A), best;
    std::iota(perm.begin(), perm.end(), 0);
    double bc = 1e300;
    auto cost = [&](int j, int i) {
      const double x = pl[b][j].item<double>(), y = gv[b][i].item<bool>() ? 1.0 : 0.0;
      const double ce = y > 0.5 ? softplus(-x) : softplus(x);
      const double l1 = y * (std::abs(ps[b][j][0].item<double>() - gs[b][i][0].item<double>()) +
                             std::abs(ps[b][j][1].item<double>() - gs[b][i][1].item<double>()));
      return 10 * ce + l1;
    };
    do {
      double c = 0;
      for (int j = 0; j < A; ++j) c += cost(j, perm[j]);
      if (c < bc - 1e-12) {
        bc = c;
        best = perm;
      }
    } while (std::next_permutation(perm.begin(), perm.end()));
    EXPECT_EQ(r.matched_gt[b], best) << "sample " << b;
    for (int j = 0; j < A; ++j) {
      const int i = best[j];
      const bool v = gv[b][i].item<bool>();
      nvalid += v;
      const double x = pl[b][j].item<double>();
      cls += v ? softplus(-x) : softplus(x);
      if (v)
        for (int d = 0; d < 5; ++d) box += std::abs(ps[b][j][d].item<double>() - gs[b][i][d].item<double>());
    }
  }
  EXPECT_NEAR(item(r.box), box / nvalid, 1e-12);
  EXPECT_NEAR(item(r.cls), cls / (B * A), 1e-12);
  // No valid GT at all: the divisor is clamped to 1, the box loss is 0.
  const auto r0 = agent_loss(ps, pl, gs, torch::zeros({B, A}, torch::kBool), LossConfig{});
  EXPECT_EQ(item(r0.box), 0.0);
}

TEST(Losses, BevCrossEntropyHandValues) {
  // 1 × 3 classes × 1 × 2 pixels, labels {1, 2}.
  const auto lg = torch::tensor({0.0, 1.0, 2.0, -1.0, 0.5, 0.0}, f64()).view({1, 3, 1, 2});
  const auto lab = torch::tensor({1, 2}, torch::kLong).view({1, 1, 2});
  const double p0 = std::log(std::exp(0.0) + std::exp(2.0) + std::exp(0.5)) - 2.0;
  const double p1 = std::log(std::exp(1.0) + std::exp(-1.0) + std::exp(0.0)) - 0.0;
  EXPECT_NEAR(item(bev_semantic_loss(lg, lab)), (p0 + p1) / 2, 1e-12);
}

TEST(Losses, TotalIsTheWeightedSumAndNamesEveryTerm) {
  torch::manual_seed(1);
  const int B = 2, K = 3, T = 8, A = 4;
  prix::model::PrixOutputs out;
  prix::model::PrixTargets tgt;
  out.layer_trajectories = {torch::randn({B, K, T, 3}, f64()), torch::randn({B, K, T, 3}, f64())};
  out.layer_scores = {torch::randn({B, K}, f64()), torch::randn({B, K}, f64())};
  out.agent_states = torch::randn({B, A, 5}, f64());
  out.agent_labels = torch::randn({B, A}, f64());
  out.bev_semantic_map = torch::randn({B, 7, 4, 6}, f64());
  tgt.trajectory = torch::randn({B, T, 3}, f64());
  tgt.agent_states = torch::randn({B, A, 5}, f64());
  tgt.agent_labels = torch::rand({B, A}, f64()) > 0.5;
  tgt.bev_semantic_map = torch::randint(0, 7, {B, 4, 6}, torch::kLong);
  const auto anchors = torch::randn({K, T, 2}, f64());
  const auto t = compute_losses(out, tgt, anchors, LossConfig{});
  EXPECT_NEAR(item(t.total),
              12 * item(t.trajectory) + 10 * item(t.agent_class) + 1 * item(t.agent_box) + 14 * item(t.bev_semantic),
              1e-10);
  std::vector<std::string> names;
  for (auto& [n, v] : t.named()) names.push_back(n);
  EXPECT_EQ(names, (std::vector<std::string>{"loss", "trajectory", "trajectory_cls_0", "trajectory_cls_1",
                                             "trajectory_reg_0", "trajectory_reg_1", "agent_class", "agent_box",
                                             "bev_semantic"}));
  // A model without agent/BEV heads and without modes (ego-status MLP): L1 on the trajectory only.
  prix::model::PrixOutputs mlp;
  mlp.trajectory = torch::zeros({B, T, 3}, f64());
  const auto tm = compute_losses(mlp, tgt, {}, LossConfig{});
  EXPECT_NEAR(item(tm.total), 12 * 8 * tgt.trajectory.abs().mean().item<double>(), 1e-12);
  EXPECT_EQ(tm.named().size(), 3u);
}
