// Reactive IDM traffic (navsim-scoring spec §2.1.1) against hand-computed IDM recursions on a
// straight lane, where every gap the agents see is a difference of x coordinates.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "prix/eval/reactive_traffic.h"
#include "prix/scene/scene.h"

using namespace prix;
using namespace prix::eval;

namespace {
// One lane along +x from x = -100 to 100 (vertices every 10 m), 4 m wide, limit 15 m/s.
scene::Map straight_lane() {
  scene::Map m;
  scene::Lane l;
  l.id = "L1";
  for (int x = -100; x <= 100; x += 10) l.centerline.push_back({double(x), 0.0});
  l.polygon = {{-100, -2}, {100, -2}, {100, 2}, {-100, 2}};
  l.speed_limit_mps = 15.0;
  m.lanes.push_back(l);
  return m;
}

TrafficObject vehicle(const std::string& tok, double x, double y, double v) {
  TrafficObject o;
  o.token = tok;
  o.center = {x, y, 0.0};
  o.length = 4.0;
  o.width = 2.0;
  o.vx = v;
  return o;
}

States standing_ego(double x, double y) {
  SimState s;
  s.x = x, s.y = y;
  return States(41, s);
}

const TrafficObject* find(const std::vector<TrafficObject>& f, const std::string& tok) {
  for (auto& o : f)
    if (o.token == tok) return &o;
  return nullptr;
}

// nuPlan IDM step with the spec's constants (a_max 1, b 2, s0 1, T 1.5, exponent 4).
void idm_step(double& p, double& v, double gap_in, double rear, double v_lead, double v_target) {
  const double s_star = 1.0 + 1.5 * v + v * (v - v_lead) / (2.0 * std::sqrt(2.0));
  const double gap = std::max(gap_in - rear, 1.0);
  const double acc = 1.0 * (1.0 - std::pow(v / v_target, 4) - (s_star / gap) * (s_star / gap));
  p += 0.1 * v;
  v = std::max(v + 0.1 * std::clamp(acc, -2.0, 1.0), 0.0);
}
}  // namespace

// A follower 30 m behind a standing ego brakes for it. The ego, as the IDM agents see it, is the
// Pacifica box centred on its rear axle (rear edge at -2.588); the follower's own geometry is its
// previous projected footprint, whose front is p + L/2 + 1.5 v (its snapped box at step 1).
TEST(ReactiveTraffic, FollowerBrakesForTheEgoAsHandComputed) {
  scene::Map map = straight_lane();
  IdmMap im(map);
  TrafficFrames gt(41);
  gt[0] = {vehicle("car", -30, 0, 10)};
  auto frames = idm_traffic(im, gt, standing_ego(0, 0));
  ASSERT_EQ(frames.size(), 41u);
  double p = -30, v = 10, front = -30 + 2.0;
  const double ego_rear = -5.176 / 2;
  for (int t = 1; t <= 40; ++t) {
    idm_step(p, v, ego_rear - front, 0.0, 0.0, 15.0);
    front = p + 2.0 + 1.5 * v;
    const TrafficObject* o = find(frames[t], "car");
    ASSERT_NE(o, nullptr) << "step " << t;
    EXPECT_NEAR(o->center.x, p, 1e-6) << "step " << t;
    EXPECT_NEAR(o->center.y, 0.0, 1e-9);
    EXPECT_NEAR(o->vx, v, 1e-6) << "step " << t;
  }
  EXPECT_LT(v, 3.0) << "the follower slows down for the ego (from 10 m/s)";
  EXPECT_LT(p + 2.0, ego_rear) << "and never reaches it";
}

// Free road: nothing in the corridor ahead, so the gap is the distance to the lane's end minus
// half the length; the agent accelerates towards the limit and stays on the baseline (y = 0).
TEST(ReactiveTraffic, FreeAgentKeepsItsLaneAsHandComputed) {
  scene::Map map = straight_lane();
  IdmMap im(map);
  TrafficFrames gt(41);
  gt[0] = {vehicle("car", -20, 0.4, 5)};  // snapped onto the baseline: progress 80
  auto frames = idm_traffic(im, gt, standing_ego(0, 10));  // ego beside the lane, not ahead
  double p = 80, v = 5;
  for (int t = 1; t <= 40; ++t) {
    idm_step(p, v, 200.0 - p, 2.0, 0.0, 15.0);
    const TrafficObject* o = find(frames[t], "car");
    ASSERT_NE(o, nullptr);
    EXPECT_NEAR(o->center.x, p - 100.0, 1e-6) << "step " << t;
    EXPECT_NEAR(o->center.y, 0.0, 1e-9) << "keeps the lane";
    EXPECT_NEAR(o->center.heading, 0.0, 1e-12);
    EXPECT_NEAR(o->vx, v, 1e-6);
  }
  EXPECT_GT(v, 8.0);
}

// Who is an agent: a parked car off the lanes stays as logged; a car overlapping the ego's real
// footprint at t = 0 and a car more than 3 m off its baseline are not agents (the first vanishes,
// the second stays as logged); pedestrians are replayed from the log; frame 0 is unfiltered.
TEST(ReactiveTraffic, ParkedOverlappingAndNonVehicleObjects) {
  scene::Map map = straight_lane();
  map.lanes[0].polygon = {{-100, -5}, {100, -5}, {100, 5}, {-100, 5}};  // wide lane: a car 4 m off its baseline
  IdmMap im(map);
  TrafficFrames gt(41);
  gt[0] = {vehicle("parked", 0, 20, 0.0), vehicle("on_ego", 2, 0, 3.0), vehicle("far_off", 50, 4.0, 3.0)};
  for (int t = 0; t <= 40; ++t) {
    TrafficObject ped = vehicle("ped", 10, -3, 0);
    ped.type = scene::AgentType::Pedestrian;
    ped.center.x = 10 + 0.1 * t;
    gt[t].push_back(ped);
  }
  auto frames = idm_traffic(im, gt, standing_ego(0, 0));
  EXPECT_EQ(frames[0].size(), 4u) << "frame 0 is the logged list";
  for (int t = 1; t <= 40; ++t) {
    EXPECT_EQ(find(frames[t], "on_ego"), nullptr) << "overlaps the ego at t0: no agent, gone";
    const TrafficObject* pk = find(frames[t], "parked");
    ASSERT_NE(pk, nullptr);
    EXPECT_EQ(pk->center.y, 20.0);
    const TrafficObject* fo = find(frames[t], "far_off");
    ASSERT_NE(fo, nullptr);
    EXPECT_EQ(fo->center.x, 50.0) << "kept as logged, not simulated";
    const TrafficObject* pd = find(frames[t], "ped");
    ASSERT_NE(pd, nullptr);
    EXPECT_NEAR(pd->center.x, 10 + 0.1 * t, 1e-12);
  }
}

// Agents beyond 100 m of the ego leave for good.
TEST(ReactiveTraffic, AgentsBeyondTheRadiusLeave) {
  scene::Map map = straight_lane();
  IdmMap im(map);
  TrafficFrames gt(41);
  gt[0] = {vehicle("car", 60, 0, 10)};
  States ego = standing_ego(-45, 3);  // 105 m away
  auto frames = idm_traffic(im, gt, ego);
  for (int t = 1; t <= 40; ++t) EXPECT_EQ(find(frames[t], "car"), nullptr);
}
