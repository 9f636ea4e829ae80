// Left-right mirror augmentation (data/mirror.h). Oracle: the same world scene reflected in the
// global x axis (every y and heading negated, v_y / a_y negated, the command's left and right
// swapped, the side cameras exchanged and each view flipped) and run through the official
// builders must give what mirror_samples makes of the original scene's features and targets.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>

#include "prix/data/builders.h"
#include "prix/data/mirror.h"
#include "prix/world/world.h"

using namespace prix;

namespace {
void reflect(geom::Vec2& p) { p.y = -p.y; }
void reflect(geom::Pose2& p) { p.y = -p.y, p.heading = -p.heading; }
void reflect(std::vector<geom::Vec2>& v) {
  for (auto& p : v) reflect(p);
}
void flip_image(scene::Camera& c) {
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width / 2; ++x)
      for (int k = 0; k < 3; ++k)
        std::swap(c.image_rgb[((size_t)y * c.width + x) * 3 + k], c.image_rgb[((size_t)y * c.width + (c.width - 1 - x)) * 3 + k]);
}

scene::Scene mirrored(scene::Scene s) {
  for (auto& e : s.ego) reflect(e.rear_axle), e.vy = -e.vy, e.ay = -e.ay;
  for (auto& f : s.agent_frames)
    for (auto& a : f.agents) reflect(a.box.center), a.vy = -a.vy;
  auto& m = s.map;
  for (auto& l : m.lanes) reflect(l.centerline), reflect(l.left_boundary), reflect(l.right_boundary), reflect(l.polygon);
  for (auto& l : m.lane_connectors) reflect(l.centerline), reflect(l.left_boundary), reflect(l.right_boundary), reflect(l.polygon);
  for (auto* areas : {&m.intersections, &m.walkways, &m.crosswalks, &m.carparks, &m.stop_polygons})
    for (auto& a : *areas) reflect(a.polygon);
  if (s.command == scene::DrivingCommand::Left) s.command = scene::DrivingCommand::Right;
  else if (s.command == scene::DrivingCommand::Right) s.command = scene::DrivingCommand::Left;
  for (auto& c : s.cameras) {
    flip_image(c);
    if (c.name == "cam_l0") c.name = "cam_r0";
    else if (c.name == "cam_r0") c.name = "cam_l0";
  }
  return s;
}

data::Batch batch_of(const std::vector<const scene::Scene*>& scenes, const data::FeatureSpec& spec) {
  std::vector<torch::Tensor> cam, st, tr, as, al, bev;
  data::Batch b;
  for (auto* s : scenes) {
    auto f = data::build_features(*s, spec);
    auto t = data::build_targets(*s, spec);
    b.tokens.push_back(s->token);
    cam.push_back(f.camera), st.push_back(f.status), tr.push_back(t.trajectory), as.push_back(t.agent_states);
    al.push_back(t.agent_labels), bev.push_back(t.bev_semantic_map);
  }
  b.camera = torch::stack(cam), b.status = torch::stack(st);
  b.targets = {torch::stack(tr), torch::stack(as), torch::stack(al), torch::stack(bev)};
  return b;
}

data::FeatureSpec small_spec() {
  data::FeatureSpec spec;
  spec.image_width = 512, spec.image_height = 128;
  return spec;
}
}  // namespace

TEST(Mirror, MirroredSampleEqualsTheSampleOfTheMirroredScene) {
  world::WorldConfig cfg;
  cfg.camera_width = 480, cfg.camera_height = 270;
  const auto spec = small_spec();
  int with_agents = 0;
  for (uint64_t seed : {321u, 5u, 77u, 1234u}) {
    const scene::Scene s = world::generate_scene(cfg, seed);
    const scene::Scene r = mirrored(s);
    data::Batch b = batch_of({&s}, spec);
    const data::Batch want = batch_of({&r}, spec);
    data::mirror_samples(b, torch::tensor({true}));
    with_agents += b.targets.agent_labels.any().item<bool>();
    EXPECT_TRUE(torch::equal(b.status, want.status)) << seed << "\n" << b.status << "\n" << want.status;
    EXPECT_TRUE(torch::allclose(b.targets.trajectory, want.targets.trajectory, 0, 1e-5)) << seed;
    EXPECT_TRUE(torch::equal(b.targets.agent_labels, want.targets.agent_labels)) << seed;
    EXPECT_TRUE(torch::allclose(b.targets.agent_states, want.targets.agent_states, 0, 1e-4)) << seed;
    // The raster of the reflected polygons is the reversed raster up to fillPoly's edge rule.
    const double differing = b.targets.bev_semantic_map.ne(want.targets.bev_semantic_map).to(torch::kDouble).mean().item<double>();
    EXPECT_LT(differing, 0.01) << seed;
    EXPECT_GT(want.targets.bev_semantic_map.ne(0).to(torch::kDouble).mean().item<double>(), 0.05) << seed << ": empty map";
    // Resizing commutes with the horizontal flip up to rounding of the interpolated bytes.
    EXPECT_LE((b.camera - want.camera).abs().max().item<float>(), 1.5f / 255) << seed;
    EXPECT_GT((b.camera - batch_of({&s}, spec).camera).abs().mean().item<float>(), 0.01f) << seed << ": the image did not change";
  }
  EXPECT_GT(with_agents, 0);
}

TEST(Mirror, OnlyTheChosenSamplesChangeAndTwiceIsTheIdentity) {
  world::WorldConfig cfg;
  cfg.camera_width = 480, cfg.camera_height = 270;
  const auto spec = small_spec();
  const scene::Scene a = world::generate_scene(cfg, 11), c = world::generate_scene(cfg, 12);
  const data::Batch orig = batch_of({&a, &c}, spec);
  data::Batch b = batch_of({&a, &c}, spec);
  const auto flip = torch::tensor({false, true});
  data::mirror_samples(b, flip);
  EXPECT_TRUE(torch::equal(b.camera[0], orig.camera[0]));
  EXPECT_TRUE(torch::equal(b.status[0], orig.status[0]));
  EXPECT_TRUE(torch::equal(b.targets.trajectory[0], orig.targets.trajectory[0]));
  EXPECT_TRUE(torch::equal(b.targets.bev_semantic_map[0], orig.targets.bev_semantic_map[0]));
  EXPECT_FALSE(torch::equal(b.camera[1], orig.camera[1]));
  EXPECT_TRUE(torch::equal(b.camera[1], orig.camera[1].flip({-1})));
  // Hand-checked status: left <-> right, v_y and a_y negated, the rest kept.
  auto s0 = orig.status[1], s1 = b.status[1];
  EXPECT_EQ(s1[0].item<float>(), s0[2].item<float>());
  EXPECT_EQ(s1[2].item<float>(), s0[0].item<float>());
  EXPECT_EQ(s1[1].item<float>(), s0[1].item<float>());
  EXPECT_EQ(s1[4].item<float>(), s0[4].item<float>());
  EXPECT_EQ(s1[5].item<float>(), -s0[5].item<float>());
  EXPECT_EQ(s1[6].item<float>(), s0[6].item<float>());
  EXPECT_EQ(s1[7].item<float>(), -s0[7].item<float>());
  data::mirror_samples(b, flip);
  EXPECT_TRUE(torch::equal(b.camera, orig.camera));
  EXPECT_TRUE(torch::equal(b.status, orig.status));
  EXPECT_TRUE(torch::equal(b.targets.trajectory, orig.targets.trajectory));
  EXPECT_TRUE(torch::equal(b.targets.agent_states, orig.targets.agent_states));
  EXPECT_TRUE(torch::equal(b.targets.bev_semantic_map, orig.targets.bev_semantic_map));
  EXPECT_THROW(data::mirror_samples(b, torch::tensor({true})), std::exception);
}
