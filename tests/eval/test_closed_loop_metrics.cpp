// Closed-loop scores on hand-built situations whose answers are worked out by hand: a straight
// one-lane road (x from -50 to 400 m, 3.5 m wide, 15 m/s limit), an ego driven along it at known
// speeds, and the objects / lights / expert of each case.
#include <gtest/gtest.h>

#include <cmath>

#include "prix/eval/closed_loop_metrics.h"
#include "prix/geom/vehicle.h"

namespace {
using namespace prix;
using namespace prix::eval;

constexpr double kLimit = 15.0;

scene::Map straight_road(bool with_connector = false) {
  scene::Map m;
  auto lane = [&](const std::string& id, const std::string& rb, double x0, double x1) {
    scene::Lane l;
    l.id = id, l.roadblock_id = rb;
    for (double x = x0; x <= x1 + 1e-9; x += 5) l.centerline.push_back({x, 0});
    l.left_boundary = {{x0, 1.75}, {x1, 1.75}};
    l.right_boundary = {{x0, -1.75}, {x1, -1.75}};
    l.polygon = {{x0, -1.75}, {x1, -1.75}, {x1, 1.75}, {x0, 1.75}};
    l.speed_limit_mps = kLimit;
    m.lanes.push_back(l);
    scene::Roadblock r;
    r.id = rb, r.lane_ids = {id}, r.polygon = l.polygon;
    m.roadblocks.push_back(r);
  };
  if (!with_connector) {
    lane("lane0", "rb0", -50, 400);
    return m;
  }
  // lane0 [-50, 100], connector c0 [100, 120] (the light's), lane1 [120, 400]
  lane("lane0", "rb0", -50, 100);
  lane("lane1", "rb1", 120, 400);
  scene::LaneConnector c;
  c.id = "c0", c.roadblock_connector_id = "rbc0", c.from_lane_id = "lane0", c.to_lane_id = "lane1";
  for (double x = 100; x <= 120; x += 2) c.centerline.push_back({x, 0});
  c.polygon = {{100, -1.75}, {120, -1.75}, {120, 1.75}, {100, 1.75}};
  c.speed_limit_mps = kLimit;
  m.lane_connectors.push_back(c);
  scene::RoadblockConnector rc;
  rc.id = "rbc0", rc.lane_connector_ids = {"c0"}, rc.from_roadblock_id = "rb0", rc.to_roadblock_id = "rb1";
  rc.polygon = c.polygon;
  m.roadblock_connectors.push_back(rc);
  return m;
}

geom::Polyline route_line() {
  geom::Polyline l;
  for (double x = -50; x <= 400; x += 5) l.push_back({x, 0});
  return l;
}

// The ego at x(t) = x0 + v t (+ an acceleration profile), straight along y = 0, 151 steps.
RolloutTrace straight_trace(double x0, double v, int steps = 150, double heading = 0.0) {
  RolloutTrace tr;
  double x = x0, y = 0, vel = v;
  for (int k = 0; k <= steps; ++k) {
    SimState s;
    s.x = x, s.y = y, s.heading = heading, s.vx = vel;
    tr.ego.push_back(s);
    tr.expert.push_back({x0 + v * 0.1 * k, 0, 0});
    tr.agents.emplace_back();
    tr.lights.emplace_back();
    tr.plan_step.push_back(k - k % 5);
    x += vel * 0.1 * std::cos(heading), y += vel * 0.1 * std::sin(heading);
  }
  return tr;
}

std::vector<std::string> route_ids(bool connector) {
  return connector ? std::vector<std::string>{"rb0", "rbc0", "rb1"} : std::vector<std::string>{"rb0"};
}

TEST(ClosedLoopMetrics, EmptyStraightRoadConstantVelocityScoresFull) {
  const RolloutTrace tr = straight_trace(0, 10);
  const auto s = score_rollout(tr, straight_road(), route_line(), route_ids(false));
  EXPECT_TRUE(s.infractions.empty());
  EXPECT_DOUBLE_EQ(s.nuplan.no_at_fault_collisions, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.drivable_area_compliance, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.driving_direction_compliance, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.progress, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.time_to_collision, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.speed_limit, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.comfort, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.score, 1);
  EXPECT_NEAR(s.nuplan.ego_progress_m, 150.0, 1e-6);  // 10 m/s for 15 s
  EXPECT_DOUBLE_EQ(s.b2d.route_completion, 1);
  EXPECT_DOUBLE_EQ(s.b2d.driving_score, 1);
  EXPECT_TRUE(s.b2d.success);
  EXPECT_NEAR(s.b2d.comfort, 1.0, 1e-12);
}

TEST(ClosedLoopMetrics, StoppedVehicleAheadIsAnAtFaultCollision) {
  // A stopped car whose rear is at x = 60; constant velocity drives into it; the expert stops
  // 2 m behind (its front at 58: rear axle at 58 - front length) and so defines the route.
  RolloutTrace tr = straight_trace(0, 10);
  const double front = geom::kPacifica.front_length_m;
  const double expert_stop = 58.0 - front;
  for (size_t k = 0; k < tr.expert.size(); ++k) tr.expert[k].x = std::min(tr.expert[k].x, expert_stop);
  scene::Agent car;
  car.token = "stopped_car", car.type = scene::AgentType::Vehicle, car.box = {{62.3, 0, 0}, 4.6, 1.9};
  for (auto& f : tr.agents) f.push_back(car);
  const auto s = score_rollout(tr, straight_road(), route_line(), route_ids(false));
  ASSERT_FALSE(s.infractions.empty());
  const Infraction& hit = s.infractions.front();
  EXPECT_EQ(hit.kind, "collision_vehicle");
  EXPECT_TRUE(hit.at_fault);
  EXPECT_NE(hit.object.find("stopped_track"), std::string::npos);  // a stopped track: at fault
  // Front bumper at 10 t + front reaches the car's rear (60) at the first step with 10 t >= 60 - front.
  const int want = (int)std::ceil((60.0 - front) / 1.0 - 1e-9);
  EXPECT_EQ(hit.step, want);
  EXPECT_DOUBLE_EQ(s.nuplan.no_at_fault_collisions, 0);
  EXPECT_DOUBLE_EQ(s.nuplan.score, 0);  // the multiplier zeroes CLS
  // Bench2Drive: the route is the expert's 58 - front m; the ego covers it, so RC = 1 and DS = 0.60.
  EXPECT_DOUBLE_EQ(s.b2d.route_completion, 1.0);
  EXPECT_NEAR(s.b2d.driving_score, 0.60, 1e-12);
  EXPECT_FALSE(s.b2d.success);
}

TEST(ClosedLoopMetrics, RunningARedLightCosts070) {
  RolloutTrace tr = straight_trace(0, 10);
  for (auto& l : tr.lights) l.push_back({"c0", true});
  const auto s = score_rollout(tr, straight_road(true), route_line(), route_ids(true));
  int red = 0;
  for (auto& x : s.infractions) red += x.kind == "red_light";
  ASSERT_EQ(red, 1);
  // The centre (rear axle + 1.461 m) enters the connector at x = 100: rear axle at 98.539 -> step 99.
  for (auto& x : s.infractions)
    if (x.kind == "red_light") EXPECT_EQ(x.step, (int)std::ceil(100.0 - geom::kPacifica.rear_axle_to_center_m() - 1e-9));
  EXPECT_NEAR(s.b2d.driving_score, 0.70, 1e-12);
  EXPECT_FALSE(s.b2d.success);
  EXPECT_DOUBLE_EQ(s.nuplan.score, 1.0);  // nuPlan's CLS has no traffic-light metric
  // A green light costs nothing.
  RolloutTrace green = straight_trace(0, 10);
  for (auto& l : green.lights) l.push_back({"c0", false});
  EXPECT_DOUBLE_EQ(score_rollout(green, straight_road(true), route_line(), route_ids(true)).b2d.driving_score, 1.0);
}

TEST(ClosedLoopMetrics, LeavingTheRoadEndsTheRouteAndZeroesDac) {
  // 5 deg to the left at 10 m/s: the left front corner (y = 1.1485 at the start, growing
  // 0.087 m per m driven) leaves the 1.75 m half-width after a few metres.
  const RolloutTrace tr = straight_trace(0, 10, 150, 5.0 * M_PI / 180);
  const auto s = score_rollout(tr, straight_road(), route_line(), route_ids(false));
  EXPECT_DOUBLE_EQ(s.nuplan.drivable_area_compliance, 0);
  EXPECT_DOUBLE_EQ(s.nuplan.score, 0);
  bool deviation = false, off_road = false;
  for (auto& x : s.infractions) deviation |= x.kind == "route_deviation", off_road |= x.kind == "off_road";
  EXPECT_TRUE(deviation);
  EXPECT_TRUE(off_road);
  // The route ends where the centre leaves the road (|y| > 1.75): completion well short of 1.
  ASSERT_GE(s.b2d.route_end_step, 0);
  const double centre_y = [&] {
    const auto& e = tr.ego[s.b2d.route_end_step];
    return e.y + geom::kPacifica.rear_axle_to_center_m() * std::sin(e.heading);
  }();
  EXPECT_GT(centre_y, 1.75);
  EXPECT_LT(s.b2d.route_completion, 0.2);
  EXPECT_GT(s.b2d.route_completion, 0.0);
}

TEST(ClosedLoopMetrics, AJerkyPlanFailsComfortOnly) {
  // Speed swinging between 6 and 12 m/s with +-4 m/s^2 steps every 0.5 s: jerk far beyond 4.13 m/s^3.
  RolloutTrace tr = straight_trace(0, 8);
  double x = 0, v = 8;
  for (size_t k = 0; k < tr.ego.size(); ++k) {
    const double a = ((k / 5) % 2 == 0) ? 4.0 : -4.0;
    tr.ego[k].x = x, tr.ego[k].vx = v, tr.ego[k].ax = a;
    x += v * 0.1, v += a * 0.1;
    tr.expert[k].x = 8 * 0.1 * k;
  }
  const auto s = score_rollout(tr, straight_road(), route_line(), route_ids(false));
  EXPECT_DOUBLE_EQ(s.nuplan.comfort, 0);
  EXPECT_DOUBLE_EQ(s.nuplan.no_at_fault_collisions, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.progress, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.time_to_collision, 1);
  EXPECT_DOUBLE_EQ(s.nuplan.speed_limit, 1);
  EXPECT_NEAR(s.nuplan.score, 14.0 / 16.0, 1e-12);  // (5 + 5 + 4 + 0) / 16
  EXPECT_LT(s.b2d.comfort, 0.5);  // most 2 s windows hold a jerk spike
}

TEST(ClosedLoopMetrics, SpeedingIsIntegratedAgainstTheThreshold) {
  // 20 m/s on a 15 m/s road for 15 s: overspeed 5 m/s at all 151 frames.
  const RolloutTrace tr = straight_trace(0, 20);
  const auto s = score_rollout(tr, straight_road(), route_line(), route_ids(false));
  const double want = std::max(0.0, 1.0 - (151 * 5.0) * 0.1 / (2.23 * 15.0));
  EXPECT_NEAR(s.nuplan.speed_limit, want, 1e-9);
  EXPECT_NEAR(s.nuplan.score, (5 + 5 + 4 * want + 2) / 16.0, 1e-9);
}

TEST(ClosedLoopMetrics, ProgressIsTheRatioToTheExpert) {
  // Half the expert's speed: ratio 0.5 (>= 0.2, so still making progress).
  RolloutTrace tr = straight_trace(0, 5);
  for (size_t k = 0; k < tr.expert.size(); ++k) tr.expert[k].x = 10 * 0.1 * k;
  const auto s = score_rollout(tr, straight_road(), route_line(), route_ids(false));
  EXPECT_NEAR(s.nuplan.progress, 0.5, 1e-9);
  EXPECT_DOUBLE_EQ(s.nuplan.making_progress, 1);
  EXPECT_NEAR(s.b2d.route_completion, 0.5, 1e-9);
  // Standing still while the expert drives 150 m: no progress, the multiplier zeroes CLS; blocked.
  RolloutTrace still = straight_trace(0, 0);
  for (size_t k = 0; k < still.expert.size(); ++k) still.expert[k].x = 10 * 0.1 * k;
  const auto z = score_rollout(still, straight_road(), route_line(), route_ids(false));
  EXPECT_DOUBLE_EQ(z.nuplan.making_progress, 0);
  EXPECT_DOUBLE_EQ(z.nuplan.score, 0);
  bool blocked = false;
  for (auto& x : z.infractions) blocked |= x.kind == "blocked";
  EXPECT_TRUE(blocked);
}

}  // namespace
