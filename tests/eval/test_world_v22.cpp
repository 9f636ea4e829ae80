// EPDMS on world scenes: red lights that turn green within the horizon (TLC can fail there and
// the world's expert passes it), and a map with an invalid polygon is refused by name.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <nlohmann/json.hpp>

#include "prix/core/error.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/runner.h"
#include "prix/geom/polyline.h"
#include "prix/geom/se2.h"
#include "prix/world/world.h"

using namespace prix;
using namespace prix::eval;

namespace {
// First 2 Hz frame j >= 0 (relative to the current one) in which no connector of the ego's
// route is red; -1 if it stays red over the 8 future frames.
int first_green_frame(const scene::Scene& s) {
  std::set<std::string> route;
  for (auto& id : s.route_roadblock_ids)
    if (auto* r = s.map.find_roadblock_connector(id)) route.insert(r->lane_connector_ids.begin(), r->lane_connector_ids.end());
  for (int j = 0; j <= 8; ++j) {
    bool red = false;
    for (auto& tl : s.traffic_lights.at(s.current_index + j)) red |= tl.red && route.count(tl.lane_connector_id);
    if (!red) return j;
  }
  return -1;
}

// "Go now": 2.5 m/s^2 from standstill along the route centreline, ego frame.
std::vector<geom::Pose2> go_now(const scene::Scene& s) {
  const auto& ego = s.current().rear_axle;
  const double s0 = geom::project(s.route_centerline, {ego.x, ego.y}).s;
  std::vector<geom::Pose2> out;
  for (int k = 1; k <= 8; ++k) {
    const double t = 0.5 * k;
    out.push_back(geom::to_local(ego, geom::interpolate_pose(s.route_centerline, s0 + 1.25 * t * t)));
  }
  return out;
}
}  // namespace

TEST(WorldV22, RedLightsTurnGreenInsideTheHorizonExpertWaitsGoNowRunsIt) {
  world::WorldConfig cfg;
  world::GenerateOptions opt;
  opt.render = false;
  opt.scenario = "red_light";
  int turning = 0, scored = 0;
  for (int i = 0; i < 80 && turning < 4; ++i) {
    scene::Scene s = world::generate_scene(cfg, 5000 + i, opt);
    const int g = first_green_frame(s);
    SceneScorer sc(s, ScorerVersion::V2_2);
    auto expert = sc.score(expert_trajectory(s), 0.5);
    ++scored;
    ASSERT_EQ(expert.row.tlc, 1.0) << "seed " << 5000 + i << ": the expert ran a red light at step " << expert.row.tlc_step;
    // A light still red at t = 0 that turns green at 2 s or later: leaving at once runs it.
    if (g >= 4 && s.current().vx < 0.1) {
      ++turning;
      auto now = sc.score(go_now(s), 0.5);
      EXPECT_EQ(now.row.tlc, 0.0) << "seed " << 5000 + i;
      EXPECT_EQ(now.row.score, 0.0) << "TLC is a multiplier";
      EXPECT_LT(now.row.tlc_step, 5 * g) << "ran it while red";
    }
  }
  EXPECT_GE(turning, 4) << "red lights turning green within the horizon are too rare (" << scored << " scenes)";
}

TEST(WorldV22, InvalidMapPolygonIsRefusedByName) {
  auto cases = read_navsim_cases(std::string(PRIX_FIXTURES_DIR) + "/golden/navsim-v2.2/19_tlc_enter_before_green.json");
  scene::Scene s = cases.at(0).scene;
  auto& ring = s.map.lane_connectors.at(0).polygon;
  ASSERT_GE(ring.size(), 4u);
  std::swap(ring[1], ring[2]);  // a bow tie
  try {
    SceneScorer sc(s, ScorerVersion::V2_2);
    FAIL() << "scored a map NAVSIM refuses";
  } catch (const Error& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("lane_connector " + s.map.lane_connectors[0].id), std::string::npos) << w;
    EXPECT_NE(w.find("not a valid simple polygon"), std::string::npos) << w;
  }
}
