// planner_grid_sampling: camera (camera_sampling.h): where the head samples the planner grid.
// Oracles: a point straight ahead worked out by hand, and every point projected through the
// world's own rig (src/world/render.cpp's rotation matrices and intrinsics) and stitched as
// data/features crops and concatenates the three images.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <optional>

#include "prix/model/camera_sampling.h"
#include "prix/model/config.h"
#include "prix/model/driving_model.h"
#include "prix/model/trajectory_head.h"
#include "prix/model/weights.h"
#include "prix/world/render.h"

using namespace prix;
using namespace prix::model;

namespace {
torch::Tensor coords(std::vector<std::pair<double, double>> pts, int64_t rows = 1000000) {
  auto t = torch::zeros({(int64_t)pts.size(), 2}, torch::kDouble);
  for (size_t i = 0; i < pts.size(); ++i) t[i][0] = pts[i].first, t[i][1] = pts[i].second;
  return stitched_image_coords(t, rows);
}

// The stitched-image coordinates of ground point (x, y) through the world's rig, if a camera's
// crop holds it: (l0 | f0 | r0), each 1080 rows less 28 at top and bottom, the side cameras
// less 416 columns on each side.
std::optional<std::pair<double, double>> through_world_rig(double x, double y) {
  const auto rig = world::make_camera_rig(1920, 1080);
  const double offsets[3] = {-416.0, 1088.0, 3008.0 - 416.0};
  for (int pick : {1, 0, 2}) {  // f0 first, as the sampler prefers it
    const auto& c = rig[pick];
    const double q[3] = {x - c.translation[0], y - c.translation[1], 0.0 - c.translation[2]};
    double p[3];  // camera = R^T (ego - t); R is row-major sensor -> ego
    for (int j = 0; j < 3; ++j) p[j] = c.rotation[0 * 3 + j] * q[0] + c.rotation[1 * 3 + j] * q[1] + c.rotation[2 * 3 + j] * q[2];
    if (p[2] <= 0.1) continue;
    const double u = c.fx * p[0] / p[2] + c.cx + 0.5, v = c.fy * p[1] / p[2] + c.cy + 0.5;
    const double lo = pick == 1 ? 0 : 416, hi = pick == 1 ? 1920 : 1504;
    if (u < lo || u >= hi || v < 28 || v >= 1052) continue;
    return std::make_pair(2 * (u + offsets[pick]) / 4096 - 1, 2 * (v - 28) / 1024 - 1);
  }
  return std::nullopt;
}
}  // namespace

TEST(CameraSampling, StraightAheadByHand) {
  // 40 m ahead of cam_f0 (x = 41.7): y_c = -40 sin 1deg + 1.62 cos 1deg = 0.921657,
  // z_c = 40 cos 1deg + 1.62 sin 1deg = 40.022183 -> v = 1545 y_c / z_c + 540.5 = 576.0787 px;
  // row 548.0787 of 1024 -> 0.070466; column 1088 + 960.5 of 4096 -> 0.000244.
  auto g = coords({{41.7, 0.0}});
  EXPECT_NEAR(g[0][0].item<double>(), 2 * 2048.5 / 4096 - 1, 1e-9);
  EXPECT_NEAR(g[0][1].item<double>(), 0.070466, 2e-6);
}

TEST(CameraSampling, AgreesWithTheWorldRigWhereACameraSeesThePoint) {
  int seen = 0;
  for (double x = -5; x <= 70; x += 2.5)
    for (double y = -40; y <= 40; y += 2.5) {
      auto want = through_world_rig(x, y);
      if (!want) continue;
      ++seen;
      auto g = coords({{x, y}});
      EXPECT_NEAR(g[0][0].item<double>(), want->first, 1e-9) << x << "," << y;
      EXPECT_NEAR(g[0][1].item<double>(), want->second, 1e-9) << x << "," << y;
    }
  EXPECT_GT(seen, 500);  // most of the plan's range is in view
}

TEST(CameraSampling, UnseenPointsReadZerosAndNearOnesTheBottomRow) {
  // Behind the ego, and 80 deg to the left beyond l0's outer edge (74.4 deg): outside [-1, 1].
  auto g = coords({{-10.0, 0.0}, {2.0, 20.0}, {2.0, -20.0}}, 32);
  for (int i = 0; i < 3; ++i) EXPECT_GT(std::abs(g[i][0].item<double>()), 1.0) << i;
  // 1 m ahead of the rear axle: below the image; clamped to the bottom row's centre of a
  // 32-row grid, on the centre column.
  auto n = coords({{3.0, 0.0}}, 32);
  EXPECT_NEAR(n[0][1].item<double>(), 1.0 - 1.0 / 32, 1e-12);
  EXPECT_NEAR(n[0][0].item<double>(), 0.0, 0.01);
  // The 4 deg wedge between f0's and l0's crops (34 deg left) lands on the l0 | f0 seam.
  const double a = 34.0 * M_PI / 180;
  auto w = coords({{1.65 + 30 * std::cos(a), 30 * std::sin(a)}});
  EXPECT_NEAR(w[0][0].item<double>(), 2 * 1088.0 / 4096 - 1, 1e-9);
  EXPECT_FALSE(through_world_rig(1.65 + 30 * std::cos(a), 30 * std::sin(a)).has_value());
}

TEST(CameraSampling, ConfigSelectsTheSamplerAndRoundTrips) {
  ModelConfig c;
  EXPECT_EQ(c.planner_grid_sampling, "metric");  // the official head
  EXPECT_EQ(c.to_yaml().find("planner_grid_sampling"), std::string::npos);
  c.planner_grid_sampling = "camera";
  EXPECT_EQ(model_config_from_yaml(c.to_yaml(), "t").planner_grid_sampling, "camera");
  EXPECT_THROW(model_config_from_yaml("planner_grid_sampling: bev\n", "t"), std::exception);

  GridSampleCrossBEVAttention metric(16, 8, 0.0), camera(16, 8, 0.0, 32.0, true);
  auto pts = torch::tensor({20.0f, -3.0f}).view({1, 1, 1, 2});
  auto m = metric->sampling_grid(pts, 32);
  EXPECT_FLOAT_EQ(m[0][0][0][0].item<float>(), -3.0f / 32);  // u = y / 32
  EXPECT_FLOAT_EQ(m[0][0][0][1].item<float>(), 20.0f / 32);  // v = x / 32
  auto k = camera->sampling_grid(pts, 32);
  auto want = stitched_image_coords(pts, 32);
  EXPECT_TRUE(torch::allclose(k, want));
  // A point off to the right is to the right of the image centre, the far one above the near one.
  auto two = stitched_image_coords(torch::tensor({10.0f, -2.0f, 40.0f, -2.0f}).view({2, 2}), 32);
  EXPECT_GT(two[0][0].item<float>(), 0.0f);
  EXPECT_LT(two[1][1].item<float>(), two[0][1].item<float>());
}

TEST(CameraSampling, SameParametersOtherPlans) {
  // prix-tiny as shipped (camera) and with the official sampler: the same state dict name for
  // name and shape for shape (so checkpoints move between them), but not the same plans.
  auto cam = load_model_config(std::string(PRIX_SOURCE_DIR) + "/configs/model/prix-tiny.yaml");
  ASSERT_EQ(cam.planner_grid_sampling, "camera");
  auto met = cam;
  met.planner_grid_sampling = "metric";
  torch::manual_seed(3);
  DrivingModel a = create_model(cam);
  DrivingModel b = create_model(met);
  const auto sa = state_dict(*a);
  load_state_dict(*b, sa, "camera-sampled prix-tiny");
  const auto sb = state_dict(*b);
  ASSERT_EQ(sa.size(), sb.size());
  for (size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa[i].first, sb[i].first);
    EXPECT_EQ(sa[i].second.sizes(), sb[i].second.sizes()) << sa[i].first;
  }
  EXPECT_EQ(count_parameters(*a), count_parameters(*b));
  // Non-zero sampling weights, so that what the grid holds where each sampler looks matters.
  {
    torch::NoGradGuard g;
    for (auto& kv : a->named_parameters())
      if (kv.key().find("cross_bev_attention") != std::string::npos) kv.value().normal_(0, 0.2);
  }
  load_state_dict(*b, state_dict(*a), "camera-sampled prix-tiny");
  a->eval(), b->eval();
  torch::NoGradGuard g;
  auto img = torch::rand({2, 3, cam.image_h, cam.image_w});
  auto st = torch::tensor({0.f, 1.f, 0.f, 0.f, 8.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 12.f, 0.f, -1.f, 0.5f}).view({2, 8});
  auto pa = a->forward(img, st).trajectory_modes, pb = b->forward(img, st).trajectory_modes;
  EXPECT_GT((pa - pb).abs().max().item<float>(), 1e-3);
  EXPECT_TRUE(torch::allclose(a->forward(img, st).trajectory_modes, pa));  // deterministic
}
