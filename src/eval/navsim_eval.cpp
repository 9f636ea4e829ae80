#include "prix/eval/navsim_eval.h"

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "prix/core/error.h"
#include "prix/scene/map_check.h"

namespace prix::eval {
namespace {

// v2 one-stage observation: GT frames (41 steps) minus tracks overlapping the ego at t = 0,
// plus red-light lane-connector polygons of the uncorrected route per 2 Hz frame.
Observation v2_observation(const scene::Scene& sc, const SimState& ego) {
  Observation obs = build_gt_observation(sc, kNumStates);
  EgoCoords ec = ego_coords(ego.x, ego.y, ego.heading);
  geos::Geom ep = geos::polygon({ec.c[0], ec.c[1], ec.c[2], ec.c[3]});
  std::unordered_set<std::string> drop;
  for (auto& o : obs.maps[0])
    if (geos::intersects(o.geom.get(), ep.get())) drop.insert(o.token);
  if (!drop.empty()) {
    for (auto& m : obs.maps)
      m.erase(std::remove_if(m.begin(), m.end(), [&](const ObsObject& o) { return drop.count(o.token) > 0; }), m.end());
    for (auto& t : drop) obs.unique.erase(t);
  }
  // Route lane dict of the uncorrected route.
  std::unordered_set<std::string> route_lanes;
  for (auto& id : sc.route_roadblock_ids) {
    if (auto* r = sc.map.find_roadblock(id))
      for (auto& l : r->lane_ids) route_lanes.insert(l);
    if (auto* r = sc.map.find_roadblock_connector(id))
      for (auto& l : r->lane_connector_ids) route_lanes.insert(l);
  }
  for (int t = 0; t < kNumStates; ++t) {
    if (sc.traffic_lights.empty()) break;
    size_t fi = std::min<size_t>(sc.current_index + t / 5, sc.traffic_lights.size() - 1);
    for (auto& tl : sc.traffic_lights[fi]) {
      if (!tl.red || !route_lanes.count(tl.lane_connector_id)) continue;
      const auto* lc = sc.map.find_connector(tl.lane_connector_id);
      if (!lc || lc->polygon.size() < 3) continue;
      ObsObject o;
      o.token = "red_light_" + tl.lane_connector_id;
      o.type = scene::AgentType::GenericObject;
      o.red_light = true;
      o.ring = lc->polygon;
      o.geom = geos::polygon(o.ring);
      o.bbox = geos::bbox_of(o.ring);
      o.centroid = geos::centroid(o.geom.get());
      obs.maps[t].push_back(std::move(o));
    }
  }
  return obs;
}

// Past ego states for HC: logged states of the history frames interpolated at 0.1 s, last dropped.
std::vector<SimState> past_states(const scene::Scene& sc) {
  std::vector<SimState> out;
  int n_hist = std::min(sc.current_index, 3);
  if (n_hist < 1) return out;
  std::vector<TimedPose> knots;
  std::vector<double> hs;
  for (int i = sc.current_index - n_hist; i <= sc.current_index; ++i) {
    const TimedPose k = knot_from_ego(sc.ego[i]);
    knots.push_back(k);
    hs.push_back(k.heading);
  }
  np_unwrap(hs);
  int64_t t0 = knots.front().time_us, t1 = knots.back().time_us;
  int64_t n = (t1 - t0 + 99999) / 100000;
  for (int64_t k = 0; k + 1 < n; ++k) {
    double t = static_cast<double>(t0 + k * 100000);
    size_t i = 1;
    while (i < knots.size() - 1 && static_cast<double>(knots[i].time_us) < t) ++i;
    const auto &a = knots[i - 1], &b = knots[i];
    double xa = static_cast<double>(a.time_us), xb = static_cast<double>(b.time_us);
    auto L = [&](double ya, double yb) { return ((yb - ya) / (xb - xa)) * (t - xa) + ya; };
    SimState s;
    s.x = L(a.x, b.x);
    s.y = L(a.y, b.y);
    s.heading = principal_value(L(hs[i - 1], hs[i]));
    s.vx = L(a.vx, b.vx);
    s.vy = L(a.vy, b.vy);
    s.ax = L(a.ax, b.ax);
    s.ay = L(a.ay, b.ay);
    out.push_back(s);
  }
  return out;
}
}  // namespace

std::shared_ptr<MetricCache> build_metric_cache(const scene::Scene& sc, ScorerVersion version) {
  auto c = std::make_shared<MetricCache>();
  c->token = sc.token;
  c->ego = sc.current();
  c->initial = initial_sim_state(c->ego);
  EgoCoords ec = ego_coords(c->initial.x, c->initial.y, c->initial.heading);
  build_drivable_map(sc, ec.c[4], c->drivable);
  if (version == ScorerVersion::V1_1)
    c->observation = build_gt_observation(sc, 51);
  else
    c->observation = v2_observation(sc, c->initial);
  c->start_time_s = static_cast<double>(c->ego.time_us) / 1e6;
  c->synthetic = sc.token.size() == 17;
  return c;
}

SceneScorer::SceneScorer(const scene::Scene& sc, ScorerVersion version, Traffic traffic)
    : version_(version), traffic_(version == ScorerVersion::V2_2 ? traffic : Traffic::NonReactive) {
  try {
    // NAVSIM refuses such a scene before scoring (nuPlan map API / shapely); so do we, by name.
    auto bad = scene::map_polygon_problems(sc.map, false);
    if (!bad.empty())
      throw Error("map polygon " + scene::describe(bad[0]) + (bad.size() > 1 ? " (and " + std::to_string(bad.size() - 1) + " more)" : "") +
                  ": NAVSIM would refuse this scene");
    cache_ = build_metric_cache(sc, version);
    pdm_ = run_pdm_closed(sc, cache_->drivable, version);
    cache_->pdm_closed = pdm_.trajectory;
    cache_->centerline.build(pdm_.centerline);
    cache_->route_lane_ids = pdm_.route_lane_ids;
    cache_->corrected_route_roadblock_ids = pdm_.corrected_route_roadblock_ids;
    cache_->pdm_closed_speed_limit = pdm_.speed_limit_mps;
    if (version == ScorerVersion::V2_2) cache_->past_states = past_states(sc);
    if (traffic_ == Traffic::Reactive) {
      idm_map_ = std::make_shared<IdmMap>(sc.map);
      gt_frames_ = std::make_shared<TrafficFrames>(gt_traffic_frames(sc, kNumStates));
    }
    auto ref = reference_from_global(cache_->ego, pdm_.trajectory);
    pdm_states_ = simulate(cache_->initial, ref);
    pdm_row_ = score_proposal(pdm_states_, context(true));
    if (version == ScorerVersion::V2_2 && !cache_->synthetic &&
        sc.ego.size() >= static_cast<size_t>(sc.current_index) + 9) {
      auto human = sc.future_trajectory(8);
      auto href = reference_from_local(cache_->ego, human, 0.5);
      States hs = simulate(cache_->initial, href);
      // The human gets its own traffic, reacting to the human's simulated states.
      Observation hobs;
      if (traffic_ == Traffic::Reactive) hobs = reacting_to(hs);
      std::vector<MetricRow> rows{score_proposal(hs, context(false, traffic_ == Traffic::Reactive ? &hobs : nullptr))};
      aggregate_batch(rows, version);
      human_row_ = rows[0];
      has_human_ = true;
    }
  } catch (const Error& e) {
    throw Error("scene " + sc.token + ": " + e.what());
  }
}

Observation SceneScorer::reacting_to(const States& states) const {
  return reactive_observation(idm_traffic(*idm_map_, *gt_frames_, states), cache_->observation);
}

ScoringContext SceneScorer::context(bool with_past, const Observation* obs) const {
  ScoringContext ctx;
  ctx.observation = obs ? obs : &cache_->observation;
  ctx.centerline = &cache_->centerline;
  ctx.route_lane_ids = &cache_->route_lane_ids;
  ctx.drivable = &cache_->drivable;
  ctx.version = version_;
  ctx.past = with_past && !cache_->past_states.empty() ? &cache_->past_states : nullptr;
  return ctx;
}

ScoredTrajectory SceneScorer::score(const std::vector<geom::Pose2>& poses, double interval_s) const {
  ScoredTrajectory out;
  try {
    out.reference = reference_from_local(cache_->ego, poses, interval_s);
  } catch (const Error& e) {
    throw Error("scene " + cache_->token + ": " + e.what());
  }
  out.simulated = simulate(cache_->initial, out.reference);
  std::vector<MetricRow> rows;
  if (traffic_ == Traffic::Reactive) {
    // One observation, driven by the agent's states, scores both rows (NAVSIM v2.2).
    Observation obs = reacting_to(out.simulated);
    rows = {score_proposal(pdm_states_, context(true, &obs)), score_proposal(out.simulated, context(true, &obs))};
  } else {
    rows = {pdm_row_, score_proposal(out.simulated, context(true))};
  }
  aggregate_batch(rows, version_);
  out.pdm_row = rows[0];
  out.row = rows[1];
  if (version_ == ScorerVersion::V2_2 && has_human_) apply_human_filter(out.row, human_row_);
  return out;
}

}  // namespace prix::eval
