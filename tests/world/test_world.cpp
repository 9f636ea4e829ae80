#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <map>

#include "prix/core/error.h"
#include "prix/geom/polygon.h"
#include "prix/geom/polyline.h"
#include "prix/geom/se2.h"
#include "prix/scene/scene_json.h"
#include "prix/world/render.h"
#include "prix/world/world.h"

using namespace prix;
using namespace prix::world;

namespace {
geom::Geometry drivable(const scene::Scene& s) {
  std::vector<geom::Ring> r;
  for (auto& x : s.map.roadblocks) r.push_back(x.polygon);
  for (auto& x : s.map.roadblock_connectors) r.push_back(x.polygon);
  for (auto& x : s.map.intersections) r.push_back(x.polygon);
  for (auto& x : s.map.carparks) r.push_back(x.polygon);
  return geom::union_all(r);
}
}  // namespace

// The expert over 500 generated scenes, checked from the Scene alone (2 Hz logged states) with
// independent geometry: every ego corner on the drivable area, no overlap with any agent box at
// any frame, NAVSIM comfort limits, and kinematic consistency of poses and speeds.
TEST(Expert, StaysOnRoadNeverCollidesComfortable500) {
  WorldConfig cfg;
  GenerateOptions opt;
  opt.render = false;
  std::map<std::string, int> kinds;
  for (int i = 0; i < 500; ++i) {
    const uint64_t seed = 90000 + i;
    scene::Scene s = generate_scene(cfg, seed, opt);
    kinds[s.scenario]++;
    ASSERT_EQ(s.ego.size(), 14u);
    ASSERT_EQ(s.agent_frames.size(), 14u);
    geom::Prepared area(drivable(s));
    for (size_t k = 0; k < s.ego.size(); ++k) {
      const auto& e = s.ego[k];
      geom::OrientedBox eb = geom::ego_box(e.rear_axle);
      for (auto& c : geom::box_corners(eb)) ASSERT_TRUE(area.covers_point(c)) << "seed " << seed << " " << s.scenario << " frame " << k;
      geom::Geometry ep = geom::make_polygon(geom::box_ring(eb));
      for (auto& a : s.agent_frames[k].agents) {
        if (geom::dist({a.box.center.x, a.box.center.y}, {eb.center.x, eb.center.y}) > 15) continue;
        ASSERT_FALSE(geom::intersects(ep, geom::make_polygon(geom::box_ring(a.box))))
            << "seed " << seed << " " << s.scenario << " frame " << k << " agent " << a.token;
      }
      ASSERT_GE(e.ax, -4.05) << seed;
      ASSERT_LE(e.ax, 2.40) << seed;
      ASSERT_LE(std::abs(e.ay), 4.89) << seed;
      ASSERT_GE(e.vx, 0.0);
      if (k > 0) {
        const auto& p = s.ego[k - 1];
        const double yaw_rate = geom::wrap_angle(e.rear_axle.heading - p.rear_axle.heading) / 0.5;
        ASSERT_LE(std::abs(yaw_rate), 0.95) << seed;
        ASSERT_LE(std::abs(e.ax - p.ax) / 0.5, 4.13) << seed;
        // Distance travelled matches the mean speed (trapezoid) within 0.25 m.
        const double d = geom::dist({e.rear_axle.x, e.rear_axle.y}, {p.rear_axle.x, p.rear_axle.y});
        ASSERT_NEAR(d, 0.25 * (e.vx + p.vx), 0.25 + 0.05 * d) << seed << " frame " << k;
        ASSERT_EQ(e.time_us - p.time_us, 500000);
      }
    }
  }
  for (auto& k : scenario_kinds()) EXPECT_GT(kinds[k], 10) << k;
}

// The catalogue makes the road ahead matter: per kind, the logged future shows the behaviour
// that only the cameras can reveal.
TEST(Scenarios, KindsShowTheirBehaviour) {
  WorldConfig cfg;
  GenerateOptions opt;
  opt.render = false;
  auto frac = [&](const std::string& kind, auto pred) {
    opt.scenario = kind;
    int n = 0, ok = 0;
    for (int i = 0; i < 40; ++i, ++n) ok += pred(generate_scene(cfg, 5000 + i, opt)) ? 1 : 0;
    return (double)ok / n;
  };
  EXPECT_GT(frac("turn_left", [](const scene::Scene& s) { return s.future_trajectory(8).back().heading > 0.4; }), 0.7);
  EXPECT_GT(frac("turn_right", [](const scene::Scene& s) { return s.future_trajectory(8).back().heading < -0.4; }), 0.7);
  EXPECT_GT(frac("stopped_lead", [](const scene::Scene& s) { return s.ego.back().vx < 0.5 * s.current().vx + 0.3; }), 0.7);
  EXPECT_GT(frac("red_light", [](const scene::Scene& s) {
              // Either it stops at the line (red) or it sets off from standstill (just green).
              return s.ego.back().vx < 0.5 * s.current().vx + 0.3 || (s.current().vx < 0.5 && s.ego.back().vx > 1.0);
            }),
            0.8);
  // Obstacles: over the scene the ego moves over by a lane (relative to the route centreline) or
  // slows down hard behind the obstacle.
  EXPECT_GT(frac("obstacle", [](const scene::Scene& s) {
              auto lat = [&](const scene::EgoState& e) {
                return geom::project(s.route_centerline, {e.rear_axle.x, e.rear_axle.y}).lateral;
              };
              return std::abs(lat(s.ego.back()) - lat(s.ego.front())) > 1.5 || s.ego.back().vx < 0.6 * s.ego.front().vx;
            }),
            0.85);
  EXPECT_GT(frac("pedestrian_crossing", [](const scene::Scene& s) {
              double vmin = 1e9;
              for (size_t k = 4; k < s.ego.size(); ++k) vmin = std::min(vmin, s.ego[k].vx);
              return vmin < 0.7 * s.current().vx;
            }),
            0.6);
  // Stop-and-go: the creeping ego either stops behind the queue or pulls away.
  EXPECT_GT(frac("stop_and_go", [](const scene::Scene& s) {
              return s.ego.back().vx < 0.3 || s.ego.back().vx > s.current().vx + 2.0;
            }),
            0.9);
  // Curves: the lateral offset at 4 s is large in a good share of lane-follow scenes.
  EXPECT_GT(frac("lane_follow", [](const scene::Scene& s) { return std::abs(s.future_trajectory(8).back().y) > 1.0; }), 0.25);
}

// Issue 3: a status-only planner must not be able to solve the catalogue. In the hazard kinds the
// expert notices the hazard around the current frame, so among the scenes where it later slows
// down, the status at t = 0 mostly does not show braking yet (it did in 92% of stopped_lead scenes
// when the expert braked from 60 m out).
TEST(Scenarios, CurrentStatusDoesNotGiveAwayTheHazard) {
  WorldConfig cfg;
  GenerateOptions opt;
  opt.render = false;
  for (const char* kind : {"stopped_lead", "pedestrian_crossing", "red_light"}) {
    opt.scenario = kind;
    int slows = 0, not_braking_yet = 0;
    for (int i = 0; i < 40; ++i) {
      const scene::Scene s = generate_scene(cfg, 7000 + i, opt);
      double vmin = 1e9;
      for (size_t k = s.current_index + 1; k < s.ego.size(); ++k) vmin = std::min(vmin, s.ego[k].vx);
      if (s.current().vx < 1.0 || vmin > 0.7 * s.current().vx) continue;  // standing, or not slowing
      ++slows;
      if (s.current().ax > -0.3) ++not_braking_yet;
    }
    ASSERT_GE(slows, 15) << kind;
    EXPECT_GT((double)not_braking_yet / slows, 0.7) << kind << ": " << not_braking_yet << "/" << slows;
  }
}

// Issue 15: in stop_and_go the status at t = 0 is drawn the same way whether the traffic ahead has
// stopped or moved off: both variants occur, neither is accelerating or braking yet, and their
// speeds come from one range. Only the cameras can tell the ego to stop or to pull away.
TEST(Scenarios, StopAndGoStatusDoesNotTellStopFromGo) {
  WorldConfig cfg;
  GenerateOptions opt;
  opt.render = false;
  opt.scenario = "stop_and_go";
  int stops = 0, goes = 0;
  double v_stop = 0, v_go = 0;
  for (int i = 0; i < 60; ++i) {
    const scene::Scene s = generate_scene(cfg, 9100 + i, opt);
    const scene::EgoState& e = s.current();
    EXPECT_LT(std::abs(e.ax), 0.05) << "seed " << 9100 + i;
    EXPECT_GE(e.vx, 1.4);
    EXPECT_LE(e.vx, 2.8);
    if (s.ego.back().vx < 0.3) ++stops, v_stop += e.vx;
    else ++goes, v_go += e.vx;
  }
  ASSERT_GE(stops, 15);
  ASSERT_GE(goes, 15);
  EXPECT_NEAR(v_stop / stops, v_go / goes, 0.3);
}

TEST(World, DeterministicAndSeedSensitive) {
  WorldConfig cfg;
  scene::Scene a = generate_scene(cfg, 4242), b = generate_scene(cfg, 4242), c = generate_scene(cfg, 4243);
  EXPECT_EQ(scene::scene_to_json(a), scene::scene_to_json(b));
  ASSERT_EQ(a.cameras.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(a.cameras[i].image_rgb == b.cameras[i].image_rgb);
  EXPECT_NE(scene::scene_to_json(a), scene::scene_to_json(c));
}

TEST(World, DrivingCommandNavsimRule) {
  geom::Polyline straight{{0, 0}, {100, 0}};
  EXPECT_EQ(driving_command(straight, {10, 0.5, 0}), scene::DrivingCommand::Straight);
  // 90 deg left turn of radius 10 starting 5 m ahead: 20 m further is far to the left.
  geom::Polyline left{{0, 0}, {5, 0}};
  for (int i = 1; i <= 20; ++i) left.push_back({5 + 10 * std::sin(i * M_PI / 40), 10 - 10 * std::cos(i * M_PI / 40)});
  left.push_back({15, 40});
  EXPECT_EQ(driving_command(left, {0, 0, 0}), scene::DrivingCommand::Left);
  geom::Polyline right = left;
  for (auto& p : right) p.y = -p.y;
  EXPECT_EQ(driving_command(right, {0, 0, 0}), scene::DrivingCommand::Right);
  EXPECT_EQ(driving_command({}, {0, 0, 0}), scene::DrivingCommand::Unknown);
  // Slight offset of 1.9 m at 20 m stays straight.
  EXPECT_EQ(driving_command({{0, 0}, {20, 1.9}}, {0, 0, 0}), scene::DrivingCommand::Straight);
}

TEST(Render, RigProjectsHandPoints) {
  auto rig = make_camera_rig(480, 270);
  ASSERT_EQ(rig.size(), 3u);
  EXPECT_EQ(rig[0].name, "cam_l0");
  EXPECT_EQ(rig[1].name, "cam_f0");
  EXPECT_NEAR(rig[1].fx, 1545.0 / 4, 1e-12);
  // A point straight ahead of f0 along its optical axis projects to the principal point.
  const auto& f = rig[1];
  const double* R = f.rotation;
  const double d = 20;
  double P[3] = {f.translation[0] + d * R[2], f.translation[1] + d * R[5], f.translation[2] + d * R[8]};
  double q[3];
  for (int i = 0; i < 3; ++i) q[i] = R[0 + i] * (P[0] - f.translation[0]) + R[3 + i] * (P[1] - f.translation[1]) + R[6 + i] * (P[2] - f.translation[2]);
  EXPECT_NEAR(f.fx * q[0] / q[2] + f.cx, 240.0, 1e-9);
  EXPECT_NEAR(f.fy * q[1] / q[2] + f.cy, 135.0, 1e-9);
  // l0's optical axis points 55 deg to the left.
  EXPECT_NEAR(std::atan2(rig[0].rotation[5], rig[0].rotation[2]), 55 * M_PI / 180, 1e-9);
  // x axis of the camera = right: for f0 that is -y of the ego.
  EXPECT_NEAR(f.rotation[3], -1.0, 1e-12);
}

TEST(Render, WeatherChangesTheImage) {
  WorldConfig cfg;
  GenerateOptions o;
  o.scenario = "lane_follow";
  auto median = [](const scene::Camera& c) {  // median brightness (robust to lit windows)
    std::vector<int> l;
    for (size_t i = 0; i + 2 < c.image_rgb.size(); i += 3) l.push_back(c.image_rgb[i] + c.image_rgb[i + 1] + c.image_rgb[i + 2]);
    std::nth_element(l.begin(), l.begin() + l.size() / 2, l.end());
    return l[l.size() / 2] / 3.0;
  };
  o.weather = "clear";
  scene::Scene clear = generate_scene(cfg, 77, o);
  o.weather = "night";
  scene::Scene night = generate_scene(cfg, 77, o);
  ASSERT_EQ(clear.cameras[1].image_rgb.size(), 480u * 270u * 3u);
  for (int k = 0; k < 3; ++k) EXPECT_GT(median(clear.cameras[k]), 2.0 * median(night.cameras[k])) << k;
  // Clear sky: the top row of f0 is blue-ish.
  const auto& im = clear.cameras[1].image_rgb;
  EXPECT_GT(im[2], im[0]);
}

TEST(Config, DefaultFileLoadsAndUnknownKeysFail) {
  WorldConfig c = load_world_config(std::string(PRIX_SOURCE_DIR) + "/configs/world/default.yaml");
  EXPECT_EQ(c.camera_width, 480);
  EXPECT_EQ(c.scenario_weights.size(), scenario_kinds().size());
  auto from = [](const std::string& y) {
    ConfigReader r = ConfigReader::from_string(y, "t.yaml");
    return world_config_from(r);
  };
  EXPECT_THROW(from("scenarios:\n  flying_car: 1\n"), ConfigError);
  EXPECT_THROW(from("bogus: 3\n"), ConfigError);
  EXPECT_THROW(from("camera:\n  width: 500\n  height: 270\n"), ConfigError);
  try {
    from("weather:\n  hail: 1\n");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("hail"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_world_config("/nonexistent/w.yaml"), Error);
  // A given weight map replaces the defaults: kinds it leaves out are disabled.
  WorldConfig only = from("scenarios:\n  turn_left: 1\n");
  for (auto& [k, w] : only.scenario_weights) EXPECT_EQ(w, k == "turn_left" ? 1.0 : 0.0) << k;
  EXPECT_THROW(from("scenarios:\n  turn_left: 0\n"), ConfigError);
  // curation thresholds are read and range-checked
  WorldConfig cur = from("curation:\n  enabled: true\n  constant_velocity_below: 0.5\n");
  EXPECT_TRUE(cur.curation.enabled);
  EXPECT_EQ(cur.curation.constant_velocity_below, 0.5);
  EXPECT_EQ(cur.curation.expert_at_least, 0.8);
  EXPECT_THROW(from("curation:\n  expert_at_least: 1.5\n"), ConfigError);
  EXPECT_THROW(from("curation:\n  enable: true\n"), ConfigError);
  GenerateOptions o;
  o.scenario = "nope";
  EXPECT_THROW(generate_scene(c, 1, o), Error);
}

TEST(World, TenHzAgentTracksMatchTwoHz) {
  WorldConfig c2, c10;
  c10.agents_hz = 10;
  GenerateOptions o;
  o.render = false;
  scene::Scene a = generate_scene(c2, 99, o), b = generate_scene(c10, 99, o);
  ASSERT_EQ(a.agent_frames.size(), 14u);
  ASSERT_EQ(b.agent_frames.size(), 66u);
  EXPECT_DOUBLE_EQ(b.agent_rate_hz, 10.0);
  for (double t : {-1.5, 0.0, 2.5, 5.0}) {
    const auto* fa = a.agents_at(t);
    const auto* fb = b.agents_at(t);
    ASSERT_TRUE(fa && fb);
    ASSERT_EQ(fa->agents.size(), fb->agents.size());
    for (size_t i = 0; i < fa->agents.size(); ++i) EXPECT_EQ(fa->agents[i].box.center.x, fb->agents[i].box.center.x);
  }
  // Everything but the agent frames is the same scene.
  a.agent_frames.clear(), b.agent_frames.clear();
  b.agent_rate_hz = 2.0;
  EXPECT_EQ(scene::scene_to_json(a), scene::scene_to_json(b));
}

// The visibility probe: hide_hazards changes only the pictures, and only where a hazard is. For
// the hazard kinds the front camera differs (the hazard is in view at t = 0); for a kind without
// a hazard the pictures are byte-identical.
TEST(Render, HideHazardsChangesOnlyTheHazardPixels) {
  WorldConfig cfg;
  cfg.camera_width = 240, cfg.camera_height = 135;  // prix-tiny's world preset resolution
  auto without_images = [](scene::Scene s) {
    for (auto& c : s.cameras) c.image_rgb.clear();
    return scene::scene_to_json(s);
  };
  for (const std::string kind : {"stopped_lead", "pedestrian_crossing", "red_light", "stop_and_go", "lane_follow"}) {
    int total_changed = 0, scenes = 0;
    for (uint64_t seed = 1; seed <= 6; ++seed) {
      GenerateOptions a, b;
      a.scenario = b.scenario = kind;
      b.hide_hazards = true;
      const scene::Scene sa = generate_scene(cfg, seed, a), sb = generate_scene(cfg, seed, b);
      ASSERT_EQ(without_images(sa), without_images(sb)) << kind << " seed " << seed;
      int changed = 0;
      for (size_t c = 0; c < sa.cameras.size(); ++c) {
        ASSERT_EQ(sa.cameras[c].image_rgb.size(), sb.cameras[c].image_rgb.size());
        for (size_t p = 0; p + 2 < sa.cameras[c].image_rgb.size(); p += 3) {
          int d = 0;
          for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(sa.cameras[c].image_rgb[p + k] - sb.cameras[c].image_rgb[p + k]));
          changed += d > 24;
        }
      }
      total_changed += changed;
      ++scenes;
      if (kind == "lane_follow") {
        EXPECT_EQ(changed, 0) << "seed " << seed;
      }
    }
    if (kind != "lane_follow") {
      // at 240x135 per camera the hazard must cover pixels in most scenes
      EXPECT_GT(total_changed, 6 * scenes) << kind;
      std::printf("[probe] %s: %.1f changed pixels per scene at 240x135 x 3 cameras\n", kind.c_str(), double(total_changed) / scenes);
    }
  }
}
