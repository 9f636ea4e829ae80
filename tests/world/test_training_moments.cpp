// Perturbed starts (WorldConfig::perturbed_starts): a train scene's copy with the ego displaced
// off its path and a future that steers back. Checked against the construction worked out from
// the unperturbed scene's own frames (a cubic Hermite in arc length), and against the map and the
// agents (never off the drivable area, never touching another agent).
#include <gtest/gtest.h>

#include <cmath>

#include "prix/core/config.h"
#include "prix/core/error.h"
#include "prix/geom/polygon.h"
#include "prix/geom/se2.h"
#include "prix/geom/vehicle.h"
#include "prix/scene/scene_json.h"
#include "prix/world/world.h"

namespace {
using namespace prix;

world::WorldConfig perturbing(double probability = 1.0) {
  world::WorldConfig cfg;
  cfg.render = false;
  cfg.perturbed_starts.enabled = true;
  cfg.perturbed_starts.probability = probability;
  return cfg;
}

// The pose b seen from pose a: (longitudinal, lateral, heading difference).
geom::Pose2 relative(const geom::Pose2& a, const geom::Pose2& b) {
  const double dx = b.x - a.x, dy = b.y - a.y, c = std::cos(a.heading), s = std::sin(a.heading);
  return {c * dx + s * dy, -s * dx + c * dy, geom::wrap_angle(b.heading - a.heading)};
}

// The perturbed copy of seed's t = 0 scene (token + "d0"), or nothing.
std::optional<scene::Scene> copy_of(const world::WorldConfig& cfg, uint64_t seed) {
  for (auto& s : world::training_moments(cfg, seed))
    if (s.token.size() == 18 && s.token.substr(16) == "d0") return s;
  return std::nullopt;
}

TEST(PerturbedStarts, FollowTheHermiteRecoveryWorkedOutFromTheScenesOwnFrames) {
  const world::WorldConfig cfg = perturbing();
  int checked = 0;
  for (uint64_t seed = 1; seed <= 12 && checked < 5; ++seed) {
    const scene::Scene base = world::generate_scene(cfg, seed);
    const auto copy = copy_of(cfg, seed);
    if (!copy) continue;
    ++checked;
    ASSERT_EQ(copy->ego.size(), base.ego.size());
    const int c = base.current_index;
    // The displacement at t = 0: sideways (no longitudinal part), within the drawn bounds.
    const geom::Pose2 at0 = relative(base.ego[c].rear_axle, copy->ego[c].rear_axle);
    EXPECT_NEAR(at0.x, 0.0, 2e-3);
    EXPECT_LE(std::abs(at0.y), cfg.perturbed_starts.lateral_m + 2e-3);
    EXPECT_LE(std::abs(at0.heading), cfg.perturbed_starts.heading_rad + 2e-3);
    const double d = at0.y, slope = std::tan(at0.heading);
    const double reach = std::max(5.0, base.ego[c].vx * cfg.perturbed_starts.recovery_s);
    double s = 0;  // arc length along the unperturbed frames (0.5 s chords)
    for (int i = c + 1; i < (int)base.ego.size(); ++i) {
      s += geom::dist({base.ego[i - 1].rear_axle.x, base.ego[i - 1].rear_axle.y}, {base.ego[i].rear_axle.x, base.ego[i].rear_axle.y});
      const double u = s / reach;
      const double want = u >= 1 ? 0.0 : d * (2 * u * u * u - 3 * u * u + 1) + reach * slope * (u * u * u - 2 * u * u + u);
      const geom::Pose2 r = relative(base.ego[i].rear_axle, copy->ego[i].rear_axle);
      EXPECT_NEAR(r.x, 0.0, 2e-3) << "seed " << seed << " frame " << i;
      EXPECT_NEAR(r.y, want, 0.03) << "seed " << seed << " frame " << i;
      if (u >= 1.05) {  // recovered: back on the path exactly
        EXPECT_NEAR(r.y, 0.0, 1e-3);
        EXPECT_NEAR(r.heading, 0.0, 1e-5);
      }
    }
    s = 0;  // the past: a straight approach along the turned heading
    for (int i = c - 1; i >= 0; --i) {
      s -= geom::dist({base.ego[i + 1].rear_axle.x, base.ego[i + 1].rear_axle.y}, {base.ego[i].rear_axle.x, base.ego[i].rear_axle.y});
      const geom::Pose2 r = relative(base.ego[i].rear_axle, copy->ego[i].rear_axle);
      EXPECT_NEAR(r.y, d + slope * s, 0.03) << "seed " << seed << " frame " << i;
      EXPECT_NEAR(r.heading, at0.heading, 2e-3);
    }
    // Only the ego moved: its status, the agents, the lights and the map are the scene's.
    EXPECT_EQ(copy->ego[c].vx, base.ego[c].vx);
    EXPECT_EQ(copy->ego[c].ax, base.ego[c].ax);
    EXPECT_EQ(copy->ego[c].time_us, base.ego[c].time_us);
    ASSERT_EQ(copy->agent_frames.size(), base.agent_frames.size());
    for (size_t f = 0; f < base.agent_frames.size(); ++f)
      ASSERT_EQ(copy->agent_frames[f].agents.size(), base.agent_frames[f].agents.size());
    EXPECT_EQ(copy->map.lanes.size(), base.map.lanes.size());
    ASSERT_EQ(copy->route_centerline.size(), base.route_centerline.size());
    for (size_t i = 0; i < base.route_centerline.size(); ++i) {
      EXPECT_EQ(copy->route_centerline[i].x, base.route_centerline[i].x);
      EXPECT_EQ(copy->route_centerline[i].y, base.route_centerline[i].y);
    }
  }
  EXPECT_GE(checked, 3);
}

TEST(PerturbedStarts, NeverLeaveTheDrivableAreaOrTouchAnAgent) {
  world::WorldConfig cfg = perturbing();
  cfg.perturbed_starts.lateral_m = 2.5;  // large: many draws must be refused
  int kept = 0, drawn = 0;
  for (uint64_t seed = 20; seed < 44; ++seed) {
    ++drawn;
    const auto copy = copy_of(cfg, seed);
    if (!copy) continue;
    ++kept;
    std::vector<geom::Ring> polys;
    for (auto& rb : copy->map.roadblocks) polys.push_back(rb.polygon);
    for (auto& rb : copy->map.roadblock_connectors) polys.push_back(rb.polygon);
    for (auto& a : copy->map.intersections) polys.push_back(a.polygon);
    for (auto& a : copy->map.carparks) polys.push_back(a.polygon);
    const geom::Prepared drivable(geom::union_all(polys));
    for (size_t i = 0; i < copy->ego.size(); ++i) {
      geom::OrientedBox eb = geom::ego_box(copy->ego[i].rear_axle);
      eb.length -= 0.01, eb.width -= 0.01;  // 5 mm in: the scene's coordinates are snapped to mm
      for (auto& p : geom::box_corners(eb)) EXPECT_TRUE(drivable.covers_point(p)) << "seed " << seed << " frame " << i;
      for (auto& ag : copy->agent_frames.at(i).agents)
        EXPECT_FALSE(geom::rings_intersect(geom::box_ring(eb), geom::box_ring(ag.box))) << "seed " << seed << " " << ag.token;
    }
  }
  EXPECT_GT(kept, 0);
  EXPECT_LT(kept, drawn);  // some 2.5 m displacements leave the road and are left out
}

TEST(PerturbedStarts, OffByDefaultDeterministicAndListedInTokenOrder) {
  const uint64_t seed = 5;
  world::WorldConfig off;
  off.render = false;
  EXPECT_TRUE(world::training_moments(off, seed).empty());
  EXPECT_TRUE(world::training_moment_tokens(off, seed).empty());
  EXPECT_EQ(world::world_config_yaml(off).find("perturbed_starts"), std::string::npos);  // manifests unchanged
  world::WorldConfig cfg = perturbing();
  cfg.later_frames.enabled = true;
  cfg.later_frames.offsets_s = {2.5, 5.0};
  const auto a = world::training_moments(cfg, seed), b = world::training_moments(cfg, seed);
  const auto tokens = world::training_moment_tokens(cfg, seed);
  ASSERT_EQ(a.size(), tokens.size());
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].token, tokens[i]);
    EXPECT_EQ(scene::scene_to_json(a[i]), scene::scene_to_json(b[i]));
  }
  // The later frames are what they are without perturbed starts (their copies come beside them).
  const auto later = world::later_frames(cfg, seed);
  size_t li = 0;
  for (auto& s : a)
    if (s.token.find('l') != std::string::npos && li < later.size() && s.token == later[li].token)
      EXPECT_EQ(scene::scene_to_json(s), scene::scene_to_json(later[li++]));
  EXPECT_EQ(li, later.size());
  // The scene itself does not change with the option; probability 0 keeps no copy.
  EXPECT_EQ(scene::scene_to_json(world::generate_scene(cfg, seed)), scene::scene_to_json(world::generate_scene(off, seed)));
  world::WorldConfig none = perturbing(0.0);
  EXPECT_TRUE(world::training_moment_tokens(none, seed).empty());
}

TEST(PerturbedStarts, ConfigKeysAreCheckedAndWrittenToTheManifest) {
  auto parse = [](const std::string& yaml) {
    ConfigReader r = ConfigReader::from_string(yaml, "test.yaml");
    return world::world_config_from(r);
  };
  const world::WorldConfig c =
      parse("perturbed_starts:\n  enabled: true\n  probability: 0.25\n  lateral_m: 0.8\n  heading_rad: 0.05\n  recovery_s: 3\n");
  EXPECT_TRUE(c.perturbed_starts.enabled);
  EXPECT_EQ(c.perturbed_starts.probability, 0.25);
  EXPECT_EQ(c.perturbed_starts.lateral_m, 0.8);
  const std::string yaml = world::world_config_yaml(c);
  EXPECT_NE(yaml.find("perturbed_starts:\n  enabled: true\n  probability: 0.25\n  lateral_m: 0.8\n  heading_rad: 0.05\n  recovery_s: 3\n"),
            std::string::npos);
  // The manifest's text reads back to the same config.
  const world::WorldConfig back = parse(yaml);
  EXPECT_EQ(world::world_config_yaml(back), yaml);
  EXPECT_THROW(parse("perturbed_starts:\n  enabled: true\n  lateral: 1\n"), ConfigError);      // unknown key
  EXPECT_THROW(parse("perturbed_starts:\n  probability: 1.5\n"), ConfigError);                  // out of range
  EXPECT_THROW(parse("perturbed_starts:\n  heading_rad: -0.1\n"), ConfigError);
}
}  // namespace
