#include <gtest/gtest.h>

#include <cmath>

#include "prix/core/error.h"
#include "prix/data/builders.h"
#include "prix/data/features.h"
#include "prix/geom/se2.h"
#include "prix/world/world.h"

using namespace prix;
using namespace prix::data;

namespace {
// Ego at (100, 50) heading north; an ego-frame point (x, y) is global (100 - y, 50 + x).
geom::Vec2 G(double x, double y) { return {100 - y, 50 + x}; }
scene::Scene hand_scene() {
  scene::Scene s;
  s.token = "hand";
  for (int i = 0; i < 12; ++i) {
    scene::EgoState e;
    e.rear_axle = {100, 50 + 4.0 * (i - 3), M_PI / 2};
    e.vx = 8, e.vy = 0.1, e.ax = -0.5, e.ay = 0.2;
    s.ego.push_back(e);
  }
  s.command = scene::DrivingCommand::Right;
  s.agent_frames.push_back({0.0, {}});
  return s;
}
scene::Agent agent(const std::string& tok, scene::AgentType t, double x, double y, double h, double l, double w) {
  scene::Agent a;
  a.token = tok;
  a.type = t;
  geom::Vec2 g = G(x, y);
  a.box = {{g.x, g.y, geom::wrap_angle(M_PI / 2 + h)}, l, w};
  return a;
}
int px_of(const std::vector<uint8_t>& bev, int r, int c) { return bev[(size_t)r * 256 + c]; }
}  // namespace

TEST(Bev, BoxLandsInTheRightPixels) {
  scene::Scene s = hand_scene();
  // Vehicle centred 10 m ahead, 4 m long, 2 m wide: x in [8, 12] -> rows 32..48, y in [-1, 1] ->
  // cols 124..132.
  s.agent_frames[0].agents.push_back(agent("car", scene::AgentType::Vehicle, 10, 0, 0, 4, 2));
  // Pedestrian 20 m ahead, 4 m left: rows 78..82, cols 142..146.
  s.agent_frames[0].agents.push_back(agent("ped", scene::AgentType::Pedestrian, 20, 4, 0, 1, 1));
  // Cone straddling x = 0 (rows 0..1 after truncation toward zero), 8 m right.
  s.agent_frames[0].agents.push_back(agent("cone", scene::AgentType::TrafficCone, 0.2, -8, 0, 0.6, 0.6));
  // A vehicle behind the ego is outside the map (rows < 0).
  s.agent_frames[0].agents.push_back(agent("back", scene::AgentType::Vehicle, -10, 0, 0, 4, 2));
  FeatureSpec sp;
  auto bev = bev_semantic_map(s, sp);
  ASSERT_EQ(bev.size(), 128u * 256u);
  EXPECT_EQ(px_of(bev, 40, 128), 5);
  EXPECT_EQ(px_of(bev, 33, 125), 5);
  EXPECT_EQ(px_of(bev, 47, 131), 5);
  EXPECT_EQ(px_of(bev, 30, 128), 0);
  EXPECT_EQ(px_of(bev, 50, 128), 0);
  EXPECT_EQ(px_of(bev, 40, 121), 0);
  EXPECT_EQ(px_of(bev, 40, 135), 0);
  EXPECT_EQ(px_of(bev, 80, 144), 6);   // +y (left) = larger column
  EXPECT_EQ(px_of(bev, 80, 112), 0);
  EXPECT_EQ(px_of(bev, 0, 96), 4);     // x = -0.1 -> -0.4 px -> 0 (truncation, not floor)
  EXPECT_EQ(px_of(bev, 1, 96), 4);
  int n5 = 0;
  for (auto v : bev) n5 += v == 5;
  EXPECT_GT(n5, 16 * 8 - 20);
  EXPECT_LT(n5, 17 * 9 + 20);
  // Later classes overwrite earlier ones: a pedestrian on a vehicle shows as pedestrian.
  s.agent_frames[0].agents.push_back(agent("ped2", scene::AgentType::Pedestrian, 10, 0, 0, 0.8, 0.8));
  bev = bev_semantic_map(s, sp);
  EXPECT_EQ(px_of(bev, 40, 128), 6);
  EXPECT_EQ(px_of(bev, 34, 128), 5);
}

TEST(Bev, MapLayersOrderAndQuery) {
  scene::Scene s = hand_scene();
  scene::Lane l;
  l.id = "l";
  // Lane along the ego heading, 4 m wide, from 0 to 40 m ahead.
  l.centerline = {G(0, 0), G(40, 0)};
  l.polygon = {G(0, 2), G(40, 2), G(40, -2), G(0, -2)};
  s.map.lanes.push_back(l);
  s.map.walkways.push_back({"w", {G(0, 6), G(40, 6), G(40, 3), G(0, 3)}});
  // A walkway far away (outside the 32 m query square) is not drawn.
  s.map.walkways.push_back({"far", {G(0, -200), G(40, -200), G(40, -210), G(0, -210)}});
  auto bev = bev_semantic_map(s, FeatureSpec{});
  EXPECT_EQ(px_of(bev, 60, 128 + 6), 1);   // road, 1.5 m left of the centreline
  EXPECT_EQ(px_of(bev, 60, 128), 3);       // centreline
  EXPECT_EQ(px_of(bev, 60, 128 + 18), 2);  // walkway at y = 4.5
  EXPECT_EQ(px_of(bev, 60, 128 - 12), 0);  // y = -3: nothing
}

TEST(Agents, NearestVehiclesInRange) {
  scene::Scene s = hand_scene();
  auto& ag = s.agent_frames[0].agents;
  ag.push_back(agent("a", scene::AgentType::Vehicle, 20, 3, 0.3, 4.5, 1.9));
  ag.push_back(agent("b", scene::AgentType::Vehicle, 5, -1, -0.2, 5.0, 2.0));
  ag.push_back(agent("c", scene::AgentType::Vehicle, 33, 0, 0, 4, 2));   // |x| > 32: out
  ag.push_back(agent("d", scene::AgentType::Pedestrian, 2, 0, 0, 1, 1)); // not a vehicle
  ag.push_back(agent("e", scene::AgentType::Vehicle, -32, 32, 3.0, 4, 2));  // boundary: inside
  auto t = agent_targets(s, 30, 32.0);
  ASSERT_EQ(t.states.size(), 150u);
  EXPECT_EQ(t.labels[0], 1);
  EXPECT_NEAR(t.states[0], 5, 1e-4);
  EXPECT_NEAR(t.states[1], -1, 1e-4);
  EXPECT_NEAR(t.states[2], -0.2, 1e-5);
  EXPECT_NEAR(t.states[3], 5.0, 1e-6);
  EXPECT_NEAR(t.states[5], 20, 1e-4);
  EXPECT_NEAR(t.states[10], -32, 1e-4);
  EXPECT_NEAR(t.states[12], 3.0, 1e-5);
  EXPECT_EQ(t.labels[2], 1);
  EXPECT_EQ(t.labels[3], 0);
  EXPECT_EQ(t.states[15], 0.0f);
  // 40 vehicles -> the 30 nearest.
  ag.clear();
  for (int i = 0; i < 40; ++i) ag.push_back(agent("v" + std::to_string(i), scene::AgentType::Vehicle, 31 - 0.7 * i, 0, 0, 4, 2));
  t = agent_targets(s, 30, 32.0);
  EXPECT_EQ(t.labels[29], 1);
  // x = 31 - 0.7 i: nearest is i = 39 (3.7 m), the 30th is i = 10 (24 m); i = 9 (24.7 m) is dropped.
  EXPECT_NEAR(t.states[0], 3.7, 1e-4);
  EXPECT_NEAR(t.states[29 * 5], 24.0, 1e-4);
}

TEST(Status, CommandVelocityAcceleration) {
  scene::Scene s = hand_scene();
  auto f = status_feature(s);
  const float want[8] = {0, 0, 1, 0, 8, 0.1f, -0.5f, 0.2f};
  for (int i = 0; i < 8; ++i) EXPECT_FLOAT_EQ(f[i], want[i]);
  auto tr = trajectory_target(s, 8);
  ASSERT_EQ(tr.size(), 24u);
  EXPECT_NEAR(tr[0], 4.0, 1e-5);
  EXPECT_NEAR(tr[21], 32.0, 1e-4);
  EXPECT_NEAR(tr[22], 0.0, 1e-6);
}

TEST(Camera, CropStitchScaledRule) {
  scene::Scene s = hand_scene();
  const int W = 480, H = 270;
  const char* names[3] = {"cam_l0", "cam_f0", "cam_r0"};
  for (int k = 0; k < 3; ++k) {
    scene::Camera c;
    c.name = names[k];
    c.width = W, c.height = H;
    c.image_rgb.assign((size_t)W * H * 3, 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        uint8_t* p = &c.image_rgb[((size_t)y * W + x) * 3];
        p[0] = (uint8_t)(50 * (k + 1));       // view id in R
        p[1] = (uint8_t)(y < 7 || y >= H - 7 ? 255 : 0);  // rows cropped away in G
        p[2] = (uint8_t)(x % 256);            // column in B
      }
    s.cameras.push_back(c);
  }
  // At 480x270 the crop is 7 rows and 104 columns: 272 | 480 | 272 = 1024 x 256, no resampling.
  auto img = stitched_camera(s, 1024, 256);
  auto px = [&](int y, int x, int ch) { return (int)img[((size_t)y * 1024 + x) * 3 + ch]; };
  EXPECT_EQ(px(0, 0, 0), 50);
  EXPECT_EQ(px(0, 0, 2), 104);     // first kept column of l0
  EXPECT_EQ(px(10, 271, 0), 50);
  EXPECT_EQ(px(10, 272, 0), 100);  // f0 starts
  EXPECT_EQ(px(10, 272, 2), 0);
  EXPECT_EQ(px(10, 751, 0), 100);
  EXPECT_EQ(px(10, 752, 0), 150);  // r0 starts at its column 104
  EXPECT_EQ(px(10, 752, 2), 104);
  for (int y : {0, 255}) EXPECT_EQ(px(y, 500, 1), 0);  // cropped rows are gone
  // Tensor builders: [3, 256, 1024] in [0, 1]; a tiny preset resizes bilinearly to 512 x 128.
  SceneFeatures f = build_features(s);
  EXPECT_EQ(f.camera.sizes(), (std::vector<int64_t>{3, 256, 1024}));
  EXPECT_NEAR(f.camera[0][10][300].item<float>(), 100 / 255.0f, 1e-6);
  EXPECT_EQ(f.status.sizes(), (std::vector<int64_t>{8}));
  FeatureSpec tiny;
  tiny.image_width = 512, tiny.image_height = 128;
  EXPECT_EQ(build_features(s, tiny).camera.sizes(), (std::vector<int64_t>{3, 128, 512}));
  s.cameras[2].image_rgb.clear();
  EXPECT_THROW(build_features(s), Error);
}

TEST(Builders, WorldSceneTargetsShapes) {
  world::WorldConfig cfg;
  scene::Scene s = world::generate_scene(cfg, 321);
  SceneTargets t = build_targets(s);
  EXPECT_EQ(t.trajectory.sizes(), (std::vector<int64_t>{8, 3}));
  EXPECT_EQ(t.agent_states.sizes(), (std::vector<int64_t>{30, 5}));
  EXPECT_EQ(t.agent_labels.dtype(), torch::kBool);
  EXPECT_EQ(t.bev_semantic_map.sizes(), (std::vector<int64_t>{128, 256}));
  EXPECT_EQ(t.bev_semantic_map.dtype(), torch::kInt64);
  // The ego stands on road: the pixels just ahead of the rear axle are road or centreline.
  const int64_t v = t.bev_semantic_map[8][128].item<int64_t>();
  EXPECT_TRUE(v == 1 || v == 3 || v == 5) << v;
  EXPECT_LE(t.bev_semantic_map.max().item<int64_t>(), 6);
  FeatureSpec small;
  small.bev_rows = 64, small.bev_cols = 128, small.bev_pixel_m = 0.5;
  EXPECT_EQ(build_targets(s, small).bev_semantic_map.sizes(), (std::vector<int64_t>{64, 128}));
}
