// The world run on in closed loop: its first moment is the dataset's scene byte for byte, the
// traffic reacts to a driven ego, and the same drive gives the same world.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../../src/world/sim.h"
#include "../common/scratch.h"
#include "prix/scene/dataset_folder.h"
#include "prix/scene/scene_json.h"
#include "prix/world/closed_loop.h"
#include "prix/world/dataset.h"
#include "prix/world/world.h"

namespace {
using namespace prix;
using namespace prix::world;

TEST(ClosedLoopWorld, FirstMomentIsTheDatasetSceneByteForByte) {
  const std::string dir = test_support::scratch_path("cl_world");
  std::filesystem::remove_all(dir);
  WorldConfig cfg;
  DatasetOptions d;
  d.out = dir, d.scenes = 4, d.seed = 11, d.progress = false;
  generate_dataset(cfg, d);
  const auto plan = plan_dataset(cfg, 4, 11);
  for (auto& p : plan) {
    const scene::Scene disk = scene::load_scene(dir, p.token, true);
    WorldRollout w(cfg, world_seed_of_token(p.token));
    scene::Scene seen = w.observe(true);
    ASSERT_EQ(seen.cameras.size(), disk.cameras.size());
    for (size_t c = 0; c < seen.cameras.size(); ++c) {
      EXPECT_EQ(seen.cameras[c].image_rgb, disk.cameras[c].image_rgb) << p.token << " " << seen.cameras[c].name;
      EXPECT_EQ(seen.cameras[c].width, disk.cameras[c].width);
    }
    // Everything else the scene holds (status, map, agents, route, command, future) too.
    scene::Scene a = seen, b = disk;
    for (auto* s : {&a, &b})
      for (auto& c : s->cameras) c.image_rgb.clear(), c.image_path.clear();
    EXPECT_EQ(scene::scene_to_json(a), scene::scene_to_json(b)) << p.token;
    EXPECT_EQ(w.step(), 0);
  }
  std::filesystem::remove_all(dir);
}

TEST(ClosedLoopWorld, TokensAreSeeds) {
  EXPECT_EQ(world_seed_of_token("00000000000000ff"), 255u);
  EXPECT_THROW(world_seed_of_token("../../etc/passwd"), Error);
  EXPECT_THROW(world_seed_of_token("00000000000000FF"), Error);
  EXPECT_THROW(parse_traffic_mode("replay"), Error);
  EXPECT_EQ(parse_traffic_mode("log-replay"), TrafficMode::LogReplay);
}

// A follower on the ego's lane at 10 m/s, 30 m behind an ego that stands still (driven from
// outside): the IDM follower brakes and stops behind it without touching it.
TEST(ClosedLoopWorld, ReactiveFollowerBrakesForAStoppedEgo) {
  Net net;
  geom::Polyline line;
  for (double x = 0; x <= 300; x += 1) line.push_back({x, 0});
  std::vector<Actor> actors(2);
  Actor& ego = actors[0];
  ego.kind = Actor::Ego, ego.path = path_from_line(line), ego.has_path = true, ego.token = "ego";
  Actor& car = actors[1];
  car.kind = Actor::Car, car.path = path_from_line(line), car.has_path = true, car.token = "follower";
  car.s = 20, car.v = 10, car.v0 = 12;
  const Lights lights;
  simulate(actors, net, lights, 0, 0);  // poses from path positions
  place_ego(actors[0], {50, 0, 0}, 0.0, 0.0);
  double min_gap = 1e9;
  for (int k = 0; k < 150; ++k) {
    advance_actors(actors, net, lights, -1.5 + 0.1 * k, /*ego_external=*/true);
    EXPECT_DOUBLE_EQ(actors[0].center.x, 50 + geom::kPacifica.rear_axle_to_center_m());  // the ego is not moved
    const double gap = (50 - geom::kPacifica.rear_length_m) - (actors[1].s + actors[1].length / 2);
    min_gap = std::min(min_gap, gap);
  }
  EXPECT_LT(actors[1].v, 0.05);  // it stopped
  EXPECT_GT(min_gap, 0.5);       // short of the ego's rear bumper
  EXPECT_LT(min_gap, 6.0);       // and close behind it (IDM's minimum gap s0 = 2.5 m)
  // The same follower without an ego in its way drives on.
  std::vector<Actor> alone = actors;
  place_ego(alone[0], {-100, 20, 0}, 0.0, 0.0);
  for (int k = 0; k < 50; ++k) advance_actors(alone, net, lights, 15 + 0.1 * k, true);
  EXPECT_GT(alone[1].v, 5.0);
}

TEST(ClosedLoopWorld, SameDriveSameWorld) {
  WorldConfig cfg;
  cfg.render = false;
  auto drive = [&] {
    WorldRollout w(cfg, 1234);
    for (int k = 0; k < 30; ++k) {
      scene::EgoState e = w.ego();
      e.rear_axle.x += 0.1 * std::cos(e.rear_axle.heading) * 5;  // 5 m/s straight on
      e.rear_axle.y += 0.1 * std::sin(e.rear_axle.heading) * 5;
      e.vx = 5, e.vy = 0, e.ax = 0, e.ay = 0;
      w.advance(e);
    }
    return scene::scene_to_json(w.observe(false));
  };
  const std::string a = drive(), b = drive();
  EXPECT_EQ(a, b);
  EXPECT_GT(a.size(), 1000u);
}

}  // namespace

namespace {
// Later training moments: the same episode's frame `offset` later, so its current ego state is
// the t = 0 scene's logged future frame at that offset (same run, same snapping).
TEST(LaterFrames, AreTheEpisodesOwnLaterMoments) {
  using namespace prix;
  world::WorldConfig cfg;
  cfg.render = false;
  cfg.later_frames.enabled = true;
  cfg.later_frames.offsets_s = {2.5, 5.0};
  const uint64_t seed = 77;
  const scene::Scene s0 = world::generate_scene(cfg, seed);
  const auto later = world::later_frames(cfg, seed);
  const auto tokens = world::later_frame_tokens(cfg, seed);
  ASSERT_EQ(later.size(), tokens.size());
  ASSERT_FALSE(later.empty());
  for (size_t i = 0; i < later.size(); ++i) {
    EXPECT_EQ(later[i].token, tokens[i]);
    EXPECT_EQ(later[i].token.substr(0, 16), s0.token);
    const int k = later[i].token.back() - '0';  // offset index
    const int frame = s0.current_index + (k == 0 ? 5 : 10);
    const auto& want = s0.ego.at(frame), &got = later[i].current();
    EXPECT_EQ(got.rear_axle.x, want.rear_axle.x);
    EXPECT_EQ(got.rear_axle.y, want.rear_axle.y);
    EXPECT_EQ(got.vx, want.vx);
    EXPECT_EQ(got.time_us, want.time_us);
    EXPECT_EQ(later[i].map.lanes.size(), s0.map.lanes.size());
  }
  // Off (the default): nothing, and the scene itself does not change with the option.
  world::WorldConfig off = cfg;
  off.later_frames.enabled = false;
  EXPECT_TRUE(world::later_frames(off, seed).empty());
  EXPECT_EQ(scene::scene_to_json(world::generate_scene(off, seed)), scene::scene_to_json(s0));
  EXPECT_EQ(world::world_config_yaml(off).find("later_frames"), std::string::npos);  // manifests unchanged
  // probability 0 keeps none.
  cfg.later_frames.probability = 0;
  EXPECT_TRUE(world::later_frame_tokens(cfg, seed).empty());
}
}  // namespace
