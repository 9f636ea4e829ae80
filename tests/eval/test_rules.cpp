// Hand-built scenes, one or more per scoring rule, with values worked out by hand (comments give
// the arithmetic). States are written directly (no simulation) unless the test is about the
// simulation itself.
#include <gtest/gtest.h>

#include <cmath>

#include "prix/core/error.h"
#include "prix/eval/metric_cache.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/scorer.h"
#include "prix/eval/simulation.h"

using namespace prix;
using namespace prix::eval;

namespace {
geom::Ring rect(double x0, double y0, double x1, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }
geom::Polyline line(double x0, double y, double x1, double step = 1.0) {
  geom::Polyline p;
  for (double x = x0; x <= x1 + 1e-9; x += step) p.push_back({x, y});
  return p;
}

// Straight road along +x: roadblock 100 (on route) with lanes 1001 (y in [-3.7, 0], centre
// -1.85) and 1002 (y in [0, 3.7]); roadblock 200 (off route, oncoming) with lane 2001 y in [3.7, 7.4].
scene::Scene straight_world() {
  scene::Scene s;
  s.token = "hand";
  scene::Lane a{"1001", "100", line(-100, -1.85, 200), {}, {}, rect(-100, -3.7, 200, 0), 10.0, 0};
  scene::Lane b{"1002", "100", line(-100, 1.85, 200), {}, {}, rect(-100, 0, 200, 3.7), 10.0, 1};
  geom::Polyline back = line(-100, 5.55, 200);
  std::reverse(back.begin(), back.end());
  scene::Lane c{"2001", "200", back, {}, {}, rect(-100, 3.7, 200, 7.4), 10.0, 0};
  s.map.lanes = {a, b, c};
  s.map.roadblocks = {{"100", {"1001", "1002"}, rect(-100, -3.7, 200, 3.7)}, {"200", {"2001"}, rect(-100, 3.7, 200, 7.4)}};
  s.route_roadblock_ids = {"100"};
  scene::EgoState e;
  e.rear_axle = {0, -1.85, 0};
  e.vx = 10;
  e.time_us = 1000000;
  s.ego = {e};
  s.current_index = 0;
  s.agent_rate_hz = 10;
  for (int k = 0; k <= 50; ++k) s.agent_frames.push_back({k * 0.1, {}});
  return s;
}

struct Ctx {
  scene::Scene scene;
  std::shared_ptr<MetricCache> cache;
  ScoringContext ctx;
  explicit Ctx(const scene::Scene& s, ScorerVersion v = ScorerVersion::V1_1) : scene(s) {
    cache = build_metric_cache(scene, v);
    cache->route_lane_ids = {"1001", "1002"};
    std::vector<geom::Pose2> cl;
    for (auto& p : scene.map.lanes[0].centerline) cl.push_back({p.x, p.y, 0.0});
    cache->centerline.build(cl);
    ctx.observation = &cache->observation;
    ctx.centerline = &cache->centerline;
    ctx.route_lane_ids = &cache->route_lane_ids;
    ctx.drivable = &cache->drivable;
    ctx.version = v;
  }
  MetricRow score(const States& st) const { return score_proposal(st, ctx); }
};

// Constant-velocity straight states from (x0, y0), heading h, speed v.
States cv_states(double x0, double y0, double v, double h = 0.0) {
  States s(kNumStates);
  for (int t = 0; t < kNumStates; ++t) {
    s[t].x = x0 + v * 0.1 * t * std::cos(h);
    s[t].y = y0 + v * 0.1 * t * std::sin(h);
    s[t].heading = h;
    s[t].vx = v;
  }
  return s;
}

// An agent moving along x at speed v, centre x(t) = x0 + v t, present at every 10 Hz frame.
void add_agent(scene::Scene& s, const std::string& tok, scene::AgentType type, double x0, double y, double v,
               double length = 4.5, double width = 2.0, double heading = 0.0) {
  for (auto& f : s.agent_frames) {
    scene::Agent a;
    a.token = tok;
    a.type = type;
    a.box.center = {x0 + v * f.t_s * std::cos(heading), y + v * f.t_s * std::sin(heading), heading};
    a.box.length = length;
    a.box.width = width;
    a.vx = v * std::cos(heading);
    a.vy = v * std::sin(heading);
    f.agents.push_back(a);
  }
}
}  // namespace

// ---- NC ----
TEST(RulesNC, FrontCollisionIsAtFault) {
  // Ego at 10 m/s, front bumper at x = 10 t + 4.049. Lead car (4.5 m) at 2 m/s, rear at 17.75 + 2 t.
  // Contact when 8 t >= 13.701 -> t >= 1.7126 s -> first step 18. Agent type -> NC = 0.
  auto s = straight_world();
  add_agent(s, "lead", scene::AgentType::Vehicle, 20.0, -1.85, 2.0);
  Ctx c(s);
  auto r = c.score(cv_states(0, -1.85, 10));
  EXPECT_EQ(r.nc, 0.0);
  EXPECT_EQ(r.collision_step, 18);
  EXPECT_EQ(r.collision_kind, "active_front");
}

TEST(RulesNC, RearEndByAnotherAgentIsNotAtFault) {
  // Ego at 5 m/s; a car behind at 12 m/s: its front (x0 + 2.25 + 12 t) reaches the ego's rear
  // bumper (-1.127 + 5 t). From the rear axle the car's centroid lies straight behind (180 deg >
  // 150 deg) -> ACTIVE_REAR, ignored from then on -> NC = 1.
  auto s = straight_world();
  add_agent(s, "tailgater", scene::AgentType::Vehicle, -8.0, -1.85, 12.0);
  Ctx c(s);
  auto r = c.score(cv_states(0, -1.85, 5));
  EXPECT_EQ(r.nc, 1.0);
  EXPECT_EQ(r.collision_step, -1);
}

TEST(RulesNC, StoppedEgoIsNotAtFault) {
  // Ego standing (speed 0 <= 0.05); a car drives into it from behind-left, crossing its box.
  auto s = straight_world();
  add_agent(s, "crosser", scene::AgentType::Vehicle, 1.5, 6.0, 3.0, 4.5, 2.0, -M_PI / 2);
  Ctx c(s);
  auto r = c.score(cv_states(0, -1.85, 0.0));
  EXPECT_EQ(r.nc, 1.0);
}

TEST(RulesNC, StaticObjectGivesHalf) {
  // A traffic cone in the lane: STOPPED_TRACK with a static type -> NC = 0.5 (and PDMS halves EP).
  auto s = straight_world();
  add_agent(s, "cone", scene::AgentType::TrafficCone, 20.0, -1.85, 0.0, 0.5, 0.5);
  Ctx c(s);
  auto r = c.score(cv_states(0, -1.85, 10));
  EXPECT_EQ(r.nc, 0.5);
  // front bumper 10 t + 4.049 reaches the cone's rear 19.75 at t = 1.5701 s -> step 16
  EXPECT_EQ(r.collision_step, 16);
}

TEST(RulesNC, StoppedVehicleAheadIsAtFault) {
  auto s = straight_world();
  add_agent(s, "parked", scene::AgentType::Vehicle, 20.0, -1.85, 0.0);
  Ctx c(s);
  auto r = c.score(cv_states(0, -1.85, 10));
  EXPECT_EQ(r.nc, 0.0);
  EXPECT_EQ(r.collision_kind, "stopped_track");
}

// ---- DAC ----
TEST(RulesDAC, OneCornerOutsideAtOneStep) {
  // Heading -0.05 at step 20: FR corner y = y - 1.1485 cos h + 4.049 sin h = y - 1.34943,
  // RR corner y = y - 1.09073. With y = -2.4 only FR (-3.7494) leaves the road edge at -3.7.
  auto s = straight_world();
  Ctx c(s);
  auto st = cv_states(0, -1.85, 10);
  st[20].heading = -0.05;
  st[20].y = -2.4;
  auto r = c.score(st);
  EXPECT_EQ(r.dac, 0.0);
  EXPECT_EQ(r.dac_step, 20);
  EXPECT_EQ(r.dac_corner, 3);  // front-right
  st[20].y = -2.3;             // FR at -3.6494: inside
  EXPECT_EQ(c.score(st).dac, 1.0);
}

TEST(RulesDAC, NoDrivablePolygonsMeansOffRoad) {
  auto s = straight_world();
  s.map.roadblocks.clear();
  Ctx c(s);
  EXPECT_EQ(c.score(cv_states(0, -1.85, 10)).dac, 0.0);
}

// ---- TTC ----
TEST(RulesTTC, InsideAndOutsideThirtyDegreeCone) {
  // A parked 2 x 1 m car whose box overlaps the ego's front-left. Centroid (5, -0.25): angle from
  // the rear axle (0, -1.85) = atan(1.6 / 5) = 17.7 deg < 30 -> TTC = 0 at step 0.
  {
    auto s = straight_world();
    add_agent(s, "ahead", scene::AgentType::Vehicle, 5.0, -0.25, 0.0, 2.0, 1.0);
    Ctx c(s);
    auto r = c.score(cv_states(0, -1.85, 10));
    EXPECT_EQ(r.ttc, 0.0);
    EXPECT_EQ(r.ttc_step, 0);
  }
  // Centroid (2, -0.25): atan(1.6 / 2) = 38.7 deg > 30, single lane, on road -> ignored, TTC = 1.
  {
    auto s = straight_world();
    add_agent(s, "beside", scene::AgentType::Vehicle, 2.0, -0.25, 0.0, 2.0, 1.0);
    Ctx c(s);
    auto r = c.score(cv_states(0, -1.85, 10));
    EXPECT_EQ(r.ttc, 1.0);
  }
}

TEST(RulesTTC, StandingEgoIgnoresEverything) {
  auto s = straight_world();
  add_agent(s, "ahead", scene::AgentType::Vehicle, 5.0, -1.85, 0.0);
  Ctx c(s);
  EXPECT_EQ(c.score(cv_states(0, -1.85, 0.004)).ttc, 1.0);  // speed < 0.005 m/s
}

// ---- comfort ----
namespace {
std::array<bool, 6> comfort_of(const std::function<void(SimState&, double)>& f) {
  States s(kNumStates);
  std::vector<double> t(kNumStates);
  for (int i = 0; i < kNumStates; ++i) {
    t[i] = i * 0.1;
    f(s[i], t[i]);
  }
  return comfort_v1(s, t);
}
}  // namespace

TEST(RulesComfort, EachBoundJustInsideAndOutside) {
  // A constant signal passes SG smoothing unchanged; a line / parabola in the heading gives its
  // exact first / second derivative.
  EXPECT_TRUE(comfort_of([](SimState& s, double) { s.ax = 2.39; })[0]);
  EXPECT_FALSE(comfort_of([](SimState& s, double) { s.ax = 2.41; })[0]);
  EXPECT_TRUE(comfort_of([](SimState& s, double) { s.ax = -4.04; })[0]);
  EXPECT_FALSE(comfort_of([](SimState& s, double) { s.ax = -4.06; })[0]);
  EXPECT_TRUE(comfort_of([](SimState& s, double) { s.ay = 4.88; })[1]);
  EXPECT_FALSE(comfort_of([](SimState& s, double) { s.ay = -4.90; })[1]);
  EXPECT_TRUE(comfort_of([](SimState& s, double t) { s.heading = 0.94 * t; })[5]);
  EXPECT_FALSE(comfort_of([](SimState& s, double t) { s.heading = 0.96 * t; })[5]);
  EXPECT_TRUE(comfort_of([](SimState& s, double t) { s.heading = 0.5 * 1.92 * t * t * 0.1; })[4]);  // 0.192 rad/s^2
  EXPECT_TRUE(comfort_of([](SimState& s, double t) { s.heading = 0.5 * 1.92 * t * t / 4.0; })[4]);  // 0.48
  EXPECT_TRUE(comfort_of([](SimState& s, double t) { s.heading = 0.5 * 1.92 * t * t; })[4] == true);
  EXPECT_FALSE(comfort_of([](SimState& s, double t) { s.heading = 0.5 * 1.94 * t * t; })[4]);
  // Jerk: a constant acceleration has zero jerk; a steep ramp fails both jerk checks.
  EXPECT_TRUE(comfort_of([](SimState& s, double) { s.ax = 1.0; })[3]);
  auto ramp = comfort_of([](SimState& s, double t) { s.ax = -2.0 + 5.0 * t; });
  EXPECT_FALSE(ramp[3]);  // |d ax / dt| ~ 5 > 4.13
  EXPECT_TRUE(ramp[2]);   // magnitude jerk ~ 5 < 8.37
}

TEST(RulesComfort, SavitzkyGolayEvenWindowRamp) {
  // Appendix A: a ramp y = i filtered with W = 8, p = 2 gives 0, 1, 2, 3, 4.5, 5.5, ..., 36.5, 37, 38, 39, 40.
  std::vector<double> y(41);
  for (int i = 0; i < 41; ++i) y[i] = i;
  auto f = savgol(y, 8, 2);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(f[i], i, 1e-9);
  for (int i = 4; i <= 36; ++i) EXPECT_NEAR(f[i], i + 0.5, 1e-9);
  for (int i = 37; i < 41; ++i) EXPECT_NEAR(f[i], i, 1e-9);
}

// ---- EP ----
TEST(RulesEP, FiveMetreFloor) {
  auto rows_of = [](double p0, double p1, double nc1) {
    std::vector<MetricRow> r(2);
    r[0].progress_raw = p0;
    r[1].progress_raw = p1;
    r[1].nc = nc1;
    return r;
  };
  auto r = rows_of(4.9, 3.0, 1.0);  // max 4.9 <= 5 -> EP = 1 for both
  aggregate_batch(r, ScorerVersion::V1_1);
  EXPECT_EQ(r[0].ep, 1.0);
  EXPECT_EQ(r[1].ep, 1.0);
  r = rows_of(4.9, 3.0, 0.0);  // v1: a zero multiplier zeroes EP under the floor
  aggregate_batch(r, ScorerVersion::V1_1);
  EXPECT_EQ(r[1].ep, 0.0);
  r = rows_of(10.0, 5.0, 0.5);  // v1: r = p * NC, so the agent gets 2.5 / 10
  aggregate_batch(r, ScorerVersion::V1_1);
  EXPECT_DOUBLE_EQ(r[1].ep, 0.25);
  EXPECT_DOUBLE_EQ(r[1].score, 0.5 * (5 * 0.25 + 5 + 2) / 12.0);
  r = rows_of(10.0, 5.0, 0.5);  // v2: unmasked numerator
  for (auto& x : r) x.lk = x.hc = 1;
  aggregate_batch(r, ScorerVersion::V2_2);
  EXPECT_DOUBLE_EQ(r[1].ep, 0.5);
  r = rows_of(4.0, 1.0, 0.0);  // v2 under the floor: 1 regardless
  aggregate_batch(r, ScorerVersion::V2_2);
  EXPECT_EQ(r[1].ep, 1.0);
}

// ---- DDC ----
TEST(RulesDDC, OncomingTravelThresholds) {
  // Driving in the oncoming lane (centre y = 5.55) the whole time: the 1 s window holds 11
  // displacements, so max window sum = 11 * step. step = m / 11 gives DDC(1.9) = 1, (2.1) = 0.5,
  // (6.1) = 0.
  auto s = straight_world();
  Ctx c(s);
  for (auto [m, want] : {std::pair<double, double>{1.9, 1.0}, {2.1, 0.5}, {6.1, 0.0}}) {
    States st = cv_states(0, 5.55, m / 11.0 / 0.1, 0.0);
    auto r = c.score(st);
    EXPECT_NEAR(r.ddc_max_m, m, 1e-9);
    EXPECT_EQ(r.ddc, want) << m;
  }
}

// ---- v2: TLC, LK, EC, human filter ----
namespace {
// Lane 1001 (x -50..0), red connector 3001 (x 0..20), lane 1101 (x 20..70), route 100 -> 300 -> 110.
scene::Scene red_light_world() {
  scene::Scene s = straight_world();
  s.map = {};
  s.map.lanes = {{"1001", "100", line(-50, -1.85, 0), {}, {}, rect(-50, -3.7, 0, 0), 10.0, 0},
                 {"1101", "110", line(20, -1.85, 70), {}, {}, rect(20, -3.7, 70, 0), 10.0, 0}};
  scene::LaneConnector lc;
  lc.id = "3001";
  lc.roadblock_connector_id = "300";
  lc.from_lane_id = "1001";
  lc.to_lane_id = "1101";
  lc.centerline = line(0, -1.85, 20);
  lc.polygon = rect(0, -3.7, 20, 0);
  s.map.lane_connectors = {lc};
  s.map.roadblocks = {{"100", {"1001"}, rect(-50, -3.7, 0, 0)}, {"110", {"1101"}, rect(20, -3.7, 70, 0)}};
  s.map.roadblock_connectors = {{"300", {"3001"}, "100", "110", std::string("900"), rect(0, -3.7, 20, 0)}};
  s.map.intersections = {{"900", rect(0, -3.7, 20, 0)}};
  s.route_roadblock_ids = {"100", "300", "110"};
  s.traffic_lights = {{{"3001", true}}};
  return s;
}
}  // namespace

TEST(RulesV2, RedLightConnectorTouched) {
  // Front bumper = rear axle + 4.049. Standing with the rear axle at -4.0 puts the bumper 0.049 m
  // into the red connector -> TLC = 0 at step 0; at -4.1 it stays 0.051 m short -> TLC = 1.
  auto s = red_light_world();
  Ctx c(s, ScorerVersion::V2_2);
  EXPECT_EQ(c.score(cv_states(-4.0, -1.85, 0.0)).tlc, 0.0);
  EXPECT_EQ(c.score(cv_states(-4.1, -1.85, 0.0)).tlc, 1.0);
  // Red lights never count as collisions.
  EXPECT_EQ(c.score(cv_states(-4.0, -1.85, 0.0)).nc, 1.0);
}

TEST(RulesV2, LaneKeepingNineteenVersusTwentySteps) {
  // Centre 0.6 m off the lane centreline (> 0.5) for 19 consecutive steps keeps LK = 1; 20 -> 0.
  auto s = straight_world();
  Ctx c(s, ScorerVersion::V2_2);
  auto st = cv_states(0, -1.85, 5);
  for (int t = 5; t < 5 + 19; ++t) st[t].y = -1.85 + 0.6;
  EXPECT_EQ(c.score(st).lk, 1.0);
  st[24].y = -1.85 + 0.6;
  auto r = c.score(st);
  EXPECT_EQ(r.lk, 0.0);
  EXPECT_EQ(r.lk_step, 24);
}

TEST(RulesV2, ExtendedComfortOnTwoConsecutivePlans) {
  // Constant accelerations: RMS of the acceleration difference = |a_cur - a_prev|; jerk and yaw 0.
  auto plan = [](double a) {
    States s(kNumStates);
    for (auto& q : s) q.ax = a;
    return s;
  };
  auto same = extended_comfort(plan(1.0), plan(1.0), 0.5);
  EXPECT_EQ(same.ec, 1.0);
  EXPECT_NEAR(same.rms_acc, 0.0, 1e-12);
  auto small = extended_comfort(plan(1.0), plan(1.5), 0.5);  // 0.5 <= 0.7
  EXPECT_EQ(small.ec, 1.0);
  EXPECT_NEAR(small.rms_acc, 0.5, 1e-9);
  auto big = extended_comfort(plan(1.0), plan(2.0), 0.5);  // 1.0 > 0.7
  EXPECT_EQ(big.ec, 0.0);
  EXPECT_NEAR(big.rms_acc, 1.0, 1e-9);
}

TEST(RulesV2, HumanFilter) {
  MetricRow agent, human;
  agent.dac = 0.0;
  agent.ep = 0.8;
  agent.ttc = 0.0;
  human.dac = 0.0;  // the human leaves the road too: the agent is not punished for it
  human.ttc = 1.0;  // the human keeps TTC: agent's TTC stays 0
  apply_human_filter(agent, human);
  EXPECT_EQ(agent.dac, 1.0);
  EXPECT_EQ(agent.ttc, 0.0);
  EXPECT_DOUBLE_EQ(agent.score, (5 * 0.8 + 0 + 2 + 2) / 14.0);  // EC undefined -> /14
  MetricRow a2, h2;
  a2.nc = 0.5;
  h2.nc = 0.5;  // 0.5 is not 0: no filtering
  apply_human_filter(a2, h2);
  EXPECT_EQ(a2.nc, 0.5);
}

// ---- simulation ----
TEST(Simulation, StraightLineIsTrackedExactly) {
  // Reference at 10 m/s along +x from the true state: x_k = k, v = 10, no steering, every step.
  SimState init;
  init.vx = 10;
  std::vector<geom::Pose2> ref(kNumStates);
  for (int k = 0; k < kNumStates; ++k) ref[k] = {1.0 * k, 0, 0};
  States s = simulate(init, ref);
  for (int k = 0; k < kNumStates; ++k) {
    EXPECT_NEAR(s[k].x, 1.0 * k, 1e-9);
    EXPECT_NEAR(s[k].y, 0.0, 1e-12);
    EXPECT_NEAR(s[k].vx, 10.0, 1e-9);
    EXPECT_NEAR(s[k].steering, 0.0, 1e-12);
  }
}

TEST(Simulation, ConstantCurvatureArc) {
  // Arc of radius 50 m at 10 m/s. Step 1 uses the old state only: (x, y, h) = (1, 0, 0) exactly.
  // Step-1 steering by hand: with v = 10, kappa = 1/R = 0.02 over the 10-step horizon, each step
  // M = I + [[0, 1, 0], [0, 0, 1/3.089], [0, 0, 0]], b = [0, 0, 0.1], g_j = [0, -0.02, 0]; ten
  // products give B = [3.88475, 1.45678, 1.0], g = [-0.9, -0.2, 0], so
  // u = -(B^T Q g) / (B^T Q B + 1) = 0.171784 (Q = diag(1, 10, 0)) and
  // delta_1 = (0.1 / 0.15) * 0.1 * u = 0.0114522 (the fitted kappa differs from 1/R by ~1e-4).
  const double R = 50, v = 10, w = v / R;
  SimState init;
  init.vx = v;
  std::vector<geom::Pose2> ref(kNumStates);
  for (int k = 0; k < kNumStates; ++k) {
    double a = w * 0.1 * k;
    ref[k] = {R * std::sin(a), R * (1 - std::cos(a)), a};
  }
  States s = simulate(init, ref);
  EXPECT_DOUBLE_EQ(s[1].x, 1.0);
  EXPECT_DOUBLE_EQ(s[1].y, 0.0);
  EXPECT_DOUBLE_EQ(s[1].heading, 0.0);
  EXPECT_NEAR(s[1].steering, 0.0114522, 5e-6);
  EXPECT_NEAR(s[1].steering_rate, s[1].steering / 0.1, 1e-12);
  // yaw rate = v tan(delta) / L at every step; heading follows the arc's 0.8 rad.
  for (int k = 1; k < kNumStates; ++k) EXPECT_NEAR(s[k].yaw_rate, s[k].vx * std::tan(s[k].steering) / 3.089, 1e-12);
  EXPECT_NEAR(s[40].heading, 0.8, 0.1);
  for (int k = 0; k < kNumStates; ++k) EXPECT_LT(std::hypot(s[k].x - ref[k].x, s[k].y - ref[k].y), 1.0) << k;
}

TEST(Simulation, ReferenceInterpolationHoldsShortTrajectories) {
  // A 2-pose trajectory (1 s) is held at its last pose from then on (clip to the last knot).
  scene::EgoState e;
  e.time_us = 1630000000000000;
  auto ref = reference_from_local(e, {{5, 0, 0}, {10, 0, 0}}, 0.5);
  EXPECT_NEAR(ref[5].x, 5.0, 1e-4);
  EXPECT_NEAR(ref[10].x, 10.0, 1e-4);
  EXPECT_NEAR(ref[40].x, 10.0, 1e-12);
  EXPECT_THROW(reference_from_local(e, {{5, 0, std::nan("")}}, 0.5), prix::Error);
}

#include "prix/eval/runner.h"

TEST(RulesV2, TwoStageAggregation) {
  // One entry: orig scores 0.8, prev 0.6. Follow-ups A (start exactly at orig's planned end,
  // weight 1) scores 1.0 and B (1 m away, weight exp(-1 / 0.2) = 0.006738) scores 0.0:
  // g1 = 0.8 * (1.0 / 1.006738) = 0.794645; prev group: both far (weights ~0) -> uniform:
  // g2 = 0.6 * 0.5 = 0.3; EPDMS = (g1 + g2) / 2.
  TwoStageEntry e{"orig", "prev", {{"A", "pA"}, {"B", "pB"}}};
  TwoStageInputs in;
  in.score = {{"orig", 0.8}, {"prev", 0.6}, {"A", 1.0}, {"B", 0.0}, {"pA", 1.0}, {"pB", 0.0}};
  in.planned_endpoint = {{"orig", {10, 0}}, {"prev", {0, 0}}};
  in.start_position = {{"A", {10, 0}}, {"B", {11, 0}}, {"pA", {100, 0}}, {"pB", {200, 0}}};
  double g1 = 0.8 * (1.0 / (1.0 + std::exp(-1.0 / 0.2)));
  EXPECT_NEAR(two_stage_epdms({e}, in), (g1 + 0.3) / 2.0, 1e-12);
  // A missing stage-1 score makes the entry NaN; NaN entries are skipped.
  in.score.erase("prev");
  EXPECT_TRUE(std::isnan(two_stage_epdms({e}, in)));
}

TEST(RulesV2, OneStageEcPairsConsecutiveScenesOfALog) {
  auto plan = [](double a) {
    States s(kNumStates);
    for (auto& q : s) q.ax = a;
    return s;
  };
  std::vector<SceneResult> r(3);
  for (int i = 0; i < 3; ++i) {
    r[i].valid = true;
    r[i].log_name = "log";
    r[i].token = "t" + std::to_string(i);
    r[i].row.lk = r[i].row.hc = 1;
    r[i].row.score = epdms_final(r[i].row);
  }
  r[0].start_time_s = 10.0, r[1].start_time_s = 10.5, r[2].start_time_s = 11.0;
  r[0].simulated = plan(1.0), r[1].simulated = plan(1.2), r[2].simulated = plan(2.5);
  apply_one_stage_ec(r);
  EXPECT_TRUE(std::isnan(r[0].row.ec));  // first of the chain: no predecessor
  EXPECT_EQ(r[1].row.ec, 1.0);           // |1.2 - 1.0| = 0.2 <= 0.7
  EXPECT_EQ(r[2].row.ec, 0.0);           // |2.5 - 1.2| = 1.3 > 0.7
  EXPECT_DOUBLE_EQ(r[2].row.score, (5.0 + 5.0 + 2.0 + 2.0 + 0.0) / 16.0);
  EXPECT_DOUBLE_EQ(r[1].row.score, 1.0);
}

TEST(PdmClosed, StopsForRedLightOnRoute) {
  // Ego 40 m before a red connector at 10 m/s (limit 10): the red-light polygon is PDM-Closed's
  // lead obstacle (distance from the ego footprint, min gap 1 m), so its 5 s plan ends with the
  // front bumper short of x = 0, i.e. rear axle < -4.049, and v2 TLC of that plan is 1.
  auto s = red_light_world();
  s.ego[0].rear_axle = {-40, -1.85, 0};
  SceneScorer sc(s, ScorerVersion::V2_2);
  const auto& traj = sc.cache().pdm_closed;
  ASSERT_EQ(traj.size(), 51u);
  EXPECT_LT(traj.back().x, -4.049);
  EXPECT_GT(traj.back().x, -20.0);
  auto r = sc.score({{5, 0, 0}, {10, 0, 0}, {15, 0, 0}, {20, 0, 0}, {25, 0, 0}, {30, 0, 0}, {35, 0, 0}, {40, 0, 0}}, 0.5);
  EXPECT_EQ(r.pdm_row.tlc, 1.0);
  EXPECT_EQ(r.row.tlc, 0.0);  // the agent drives through the red connector
  EXPECT_GT(r.row.tlc_step, 0);
  EXPECT_EQ(sc.pdm_closed().corrected_route_roadblock_ids, (std::vector<std::string>{"100", "300", "110"}));
}

TEST(PdmClosed, RouteCorrectionPrependsOffRouteStart) {
  // The ego stands in roadblock 100 but the route starts at 110: the backward search from 110
  // reaches 100 through connector 300, which are prepended.
  auto s = red_light_world();
  s.route_roadblock_ids = {"110"};
  s.traffic_lights.clear();
  s.ego[0].rear_axle = {-30, -1.85, 0};
  auto route = correct_route(s);
  EXPECT_EQ(route, (std::vector<std::string>{"100", "300", "110"}));
}
