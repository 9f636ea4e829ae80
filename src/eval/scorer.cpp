#include "prix/eval/scorer.h"

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "prix/core/error.h"
#include "prix/eval/scorer_params.h"

namespace prix::eval {
namespace {

// nuPlan get_agent_relative_angle: arccos of the normalised dot product (NaN when undefined).
double relative_angle(const SimState& e, const geom::Vec2& o) {
  double ex = std::cos(e.heading), ey = std::sin(e.heading);
  double en = std::sqrt(ex * ex + ey * ey);
  ex /= en;
  ey /= en;
  double ax = o.x - e.x, ay = o.y - e.y;
  double an = std::sqrt(ax * ax + ay * ay);
  ax /= an;
  ay /= an;
  return std::acos(ex * ax + ey * ay);
}
bool is_ahead(const SimState& e, const geom::Vec2& o, const ScorerParams& P) {
  return std::fabs(relative_angle(e, o)) < P.ahead_angle_deg * (M_PI / 180.0);
}
bool is_behind(const SimState& e, const geom::Vec2& o, const ScorerParams& P) {
  return std::fabs(relative_angle(e, o)) > P.behind_angle_deg * (M_PI / 180.0);
}

struct EgoArea {
  bool multiple_lanes = false, non_drivable = false, oncoming = false, center_in_intersection = false;
  int off_corner = -1;
};

EgoArea ego_area(const EgoCoords& ec, const DrivableMap& map, const std::unordered_set<std::string>& route) {
  EgoArea a;
  bool corner_drivable[4] = {false, false, false, false};
  int lanes_with_corner = 0;
  bool some_lane_all = false;
  bool center_on_route = false;
  for (const auto& p : map.polygons) {
    bool is_lane = p.layer == MapLayer::Lane || p.layer == MapLayer::LaneConnector;
    int cnt = 0;
    for (int i = 0; i < 4; ++i) {
      if (!is_lane && corner_drivable[i]) continue;
      if (p.contains(ec.c[i].x, ec.c[i].y)) {
        ++cnt;
        if (!is_lane) corner_drivable[i] = true;
      }
    }
    if (is_lane) {
      if (cnt > 0) ++lanes_with_corner;
      if (cnt == 4) some_lane_all = true;
      if (!center_on_route && route.count(p.id) && p.contains(ec.c[4].x, ec.c[4].y)) center_on_route = true;
    }
    if (p.layer == MapLayer::Intersection && !a.center_in_intersection && p.contains(ec.c[4].x, ec.c[4].y))
      a.center_in_intersection = true;
  }
  a.multiple_lanes = lanes_with_corner > 1 && !some_lane_all;
  for (int i = 0; i < 4; ++i)
    if (!corner_drivable[i]) {
      a.non_drivable = true;
      a.off_corner = i;
      break;
    }
  a.oncoming = !center_on_route;
  return a;
}

geos::Geom ring_polygon(const geom::Vec2* c) {
  return geos::polygon({c[0], c[1], c[2], c[3]});
}
}  // namespace

namespace {
// The ego footprint of every simulated state, computed once per proposal and read by every metric.
struct ProposalGeometry {
  int T = 0;
  std::vector<EgoCoords> coords;
  std::vector<EgoArea> areas;
  std::vector<geos::Geom> polys;
  std::vector<geos::BBox> bbs;
};

ProposalGeometry proposal_geometry(const States& st, const ScoringContext& ctx) {
  std::unordered_set<std::string> route(ctx.route_lane_ids->begin(), ctx.route_lane_ids->end());
  ProposalGeometry g;
  g.T = static_cast<int>(st.size());
  g.coords.resize(g.T);
  g.areas.resize(g.T);
  g.polys.resize(g.T);
  g.bbs.resize(g.T);
  for (int t = 0; t < g.T; ++t) {
    g.coords[t] = ego_coords(st[t].x, st[t].y, st[t].heading);
    g.areas[t] = ego_area(g.coords[t], *ctx.drivable, route);
    g.polys[t] = ring_polygon(g.coords[t].c);
    g.bbs[t] = geos::bbox_of({g.coords[t].c[0], g.coords[t].c[1], g.coords[t].c[2], g.coords[t].c[3]});
  }
  return g;
}

bool is_red_light(const ObsObject& o) { return o.red_light || o.token.find("red_light") != std::string::npos; }

// NC (§1.6): at-fault collisions; a track hit not at fault is ignored from then on.
void no_at_fault_collisions(const States& st, const ProposalGeometry& g, const ScoringContext& ctx, const ScorerParams& P,
                            MetricRow& row) {
  const auto& obs = *ctx.observation;
  std::unordered_set<std::string> ignore(obs.collided_track_ids.begin(), obs.collided_track_ids.end());
  for (int t = 0; t < g.T && row.nc > 0.0; ++t) {
    for (const auto& o : obs.at(t)) {
      if (is_red_light(o) || ignore.count(o.token)) continue;
      if (!o.bbox.overlaps(g.bbs[t]) || !geos::intersects(g.polys[t].get(), o.geom.get())) continue;
      const UniqueObject& u = obs.unique.at(o.token);
      double speed = std::hypot(st[t].vx, st[t].vy);
      std::string kind;
      if (speed <= P.stopped_ego_collision_speed_mps) {
        kind = "stopped_ego";
      } else if (!u.is_agent || u.speed <= P.stopped_ego_collision_speed_mps) {
        kind = "stopped_track";
      } else if (is_behind(st[t], o.centroid, P)) {
        kind = "active_rear";
      } else {
        geos::Geom bumper = geos::linestring({g.coords[t].c[0], g.coords[t].c[3]});
        kind = geos::intersects(bumper.get(), o.geom.get()) ? "active_front" : "active_lateral";
      }
      bool at_fault = kind == "stopped_track" || kind == "active_front" ||
                      (kind == "active_lateral" && (g.areas[t].multiple_lanes || g.areas[t].non_drivable));
      if (at_fault) {
        double v = u.is_agent ? 0.0 : 0.5;
        row.collided[t] = 1;
        if (v < row.nc || row.collision_step < 0) {
          if (row.collision_step < 0) row.collision_step = t;
          if (v < row.nc || row.collision_token.empty()) {
            row.collision_token = o.token;
            row.collision_kind = kind;
          }
        }
        row.nc = std::min(row.nc, v);
      } else {
        ignore.insert(o.token);
      }
    }
  }
}

// DAC (§1.7): every corner on the drivable area at every step.
void drivable_area_compliance(const ProposalGeometry& g, MetricRow& row) {
  for (int t = 0; t < g.T; ++t) {
    row.off_road[t] = g.areas[t].non_drivable;
    if (g.areas[t].non_drivable && row.dac_step < 0) {
      row.dac = 0.0;
      row.dac_step = t;
      row.dac_corner = g.areas[t].off_corner;
    }
  }
}

// DDC (§1.8, §2.2): the largest distance driven against traffic within any 1 s window
// (v2: not counted while the centre is inside an intersection).
void driving_direction_compliance(const ProposalGeometry& g, const ScoringContext& ctx, const ScorerParams& P, MetricRow& row) {
  const bool v2 = ctx.version == ScorerVersion::V2_2;
  const int T = g.T;
  std::vector<double> d(T, 0.0);
  auto excused = [&](int t) { return !g.areas[t].oncoming || (v2 && g.areas[t].center_in_intersection); };
  for (int t = 1; t < T; ++t) {
    double dx = g.coords[t].c[4].x - g.coords[t - 1].c[4].x, dy = g.coords[t].c[4].y - g.coords[t - 1].c[4].y;
    d[t] = std::sqrt(dx * dx + dy * dy);
    if (excused(t)) d[t] = 0.0;
  }
  if (excused(0)) d[0] = 0.0;
  const int horizon = static_cast<int>(std::lround(P.driving_direction_horizon_s / kDt));
  double m = 0.0;
  for (int t = 0; t < T; ++t) {
    int a = std::max(0, t - horizon);
    double s = np_sum(d.data() + a, t + 1 - a);
    if (s > m) {
      m = s;
      row.ddc_step = t;
    }
  }
  row.ddc_max_m = m;
  row.ddc = m < P.driving_direction_compliance_m ? 1.0 : (m < P.driving_direction_violation_m ? 0.5 : 0.0);
  if (row.ddc == 1.0) row.ddc_step = -1;
}

// EP, raw (§1.9): progress of the centre along the PDM-Closed centreline (normalised per batch).
void raw_progress(const ProposalGeometry& g, const ScoringContext& ctx, MetricRow& row) {
  double p0 = ctx.centerline->project(g.coords[0].c[4].x, g.coords[0].c[4].y);
  double p1 = ctx.centerline->project(g.coords[g.T - 1].c[4].x, g.coords[g.T - 1].c[4].y);
  row.progress_raw = std::max(0.0, p1 - p0);
}

// TTC (§1.10): the ego box projected ahead at constant velocity must not hit an object ahead
// (or beside, on several lanes / off road / in an intersection) within the horizon.
void time_to_collision(const States& st, const ProposalGeometry& g, const ScoringContext& ctx, const ScorerParams& P,
                       MetricRow& row) {
  const auto& obs = *ctx.observation;
  std::unordered_set<std::string> ignore(obs.collided_track_ids.begin(), obs.collided_track_ids.end());
  std::vector<int> offs;  // 0, 3, 6, 9 steps
  for (int i = 0; i * P.ttc_projection_step_s < P.ttc_horizon_s - 1e-9; ++i)
    offs.push_back(static_cast<int>(std::lround(i * P.ttc_projection_step_s / kDt)));
  int last = std::min(ttc_last_step(ctx.version), g.T - 1);
  for (int t = 0; t <= last && row.ttc > 0.0; ++t) {
    double speed = std::hypot(st[t].vx, st[t].vy);
    double dxs = std::cos(st[t].heading) * speed, dys = std::sin(st[t].heading) * speed;
    int rear_in_int = -1;
    for (int k : offs) {
      if (row.ttc == 0.0) break;
      int step = t + k;
      if (step >= obs.num_steps()) break;
      double dtk = static_cast<double>(k) * 0.1;
      geom::Vec2 c[4];
      for (int i = 0; i < 4; ++i) c[i] = {g.coords[t].c[i].x + dxs * dtk, g.coords[t].c[i].y + dys * dtk};
      geos::BBox bb = geos::bbox_of({c[0], c[1], c[2], c[3]});
      geos::Geom poly;
      for (const auto& o : obs.at(step)) {
        if (is_red_light(o) || ignore.count(o.token)) continue;
        if (speed < P.ttc_stopped_speed_mps) continue;
        if (!o.bbox.overlaps(bb)) continue;
        if (!poly) poly = ring_polygon(c);
        if (!geos::intersects(poly.get(), o.geom.get())) continue;
        if (rear_in_int < 0) rear_in_int = ctx.drivable->in_layer(st[t].x, st[t].y, MapLayer::Intersection) ? 1 : 0;
        bool special = g.areas[t].multiple_lanes || g.areas[t].non_drivable || rear_in_int == 1;
        if (is_ahead(st[t], o.centroid, P) || (special && !is_behind(st[t], o.centroid, P))) {
          row.ttc = 0.0;
          row.ttc_step = t;
          row.ttc_token = o.token;
          break;
        }
        ignore.insert(o.token);
      }
    }
  }
}

// C (v1.1, §1.11): the six comfort checks on the 41 simulated states.
void comfort_v1_metric(const States& st, MetricRow& row) {
  std::vector<double> t(st.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = static_cast<double>(i) * 0.1;
  row.comfort_checks = comfort_v1(st, t);
  row.c = 1.0;
  for (bool b : row.comfort_checks)
    if (!b) row.c = 0.0;
}

// LK (v2.2, §2.3): consecutive steps off the centreline, intersections skipped (not reset).
void lane_keeping(const ProposalGeometry& g, const ScoringContext& ctx, const ScorerParams& P, MetricRow& row) {
  const int limit = static_cast<int>(std::ceil(P.lane_keeping_horizon_s / kDt));
  int count = 0;
  for (int t = 0; t < g.T; ++t) {
    if (g.areas[t].center_in_intersection) continue;
    double dev = ctx.centerline->distance(g.coords[t].c[4].x, g.coords[t].c[4].y);
    count = dev > P.lane_keeping_deviation_m ? count + 1 : 0;
    if (count >= limit) {
      row.lk = 0.0;
      row.lk_step = t;
      break;
    }
  }
}

// TLC (v2.2, §2.2): the footprint must not touch a red connector of its step; the first hit
// decides, every hit is kept for reports and the golden comparison.
void traffic_light_compliance(const ProposalGeometry& g, const ScoringContext& ctx, MetricRow& row) {
  const auto& obs = *ctx.observation;
  for (int t = 0; t < g.T; ++t)
    for (const auto& o : obs.at(t)) {
      if (!o.red_light) continue;
      if (o.bbox.overlaps(g.bbs[t]) && geos::intersects(g.polys[t].get(), o.geom.get())) {
        if (row.tlc_step < 0) {
          row.tlc = 0.0;
          row.tlc_step = t;
          row.tlc_token = o.token;
        }
        row.tlc_hit_steps.push_back(t);
        break;
      }
    }
}

// HC (v2.2, §2.3): the comfort checks on the logged past prepended to the simulation (1 without a past).
void history_comfort(const States& st, const ScoringContext& ctx, MetricRow& row) {
  if (!ctx.past || ctx.past->empty()) return;
  States all(*ctx.past);
  all.insert(all.end(), st.begin(), st.end());
  std::vector<double> t(all.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = static_cast<double>(i) * 0.1;
  row.comfort_checks = comfort_v2(all, t);
  row.hc = 1.0;
  for (bool b : row.comfort_checks)
    if (!b) row.hc = 0.0;
}
}  // namespace

MetricRow score_proposal(const States& st, const ScoringContext& ctx) {
  const ScorerParams& P = navsim_scorer_params();
  const bool v2 = ctx.version == ScorerVersion::V2_2;
  MetricRow row;
  const ProposalGeometry g = proposal_geometry(st, ctx);
  row.off_road.assign(g.T, 0);
  row.collided.assign(g.T, 0);
  no_at_fault_collisions(st, g, ctx, P, row);
  drivable_area_compliance(g, row);
  driving_direction_compliance(g, ctx, P, row);
  raw_progress(g, ctx, row);
  time_to_collision(st, g, ctx, P, row);
  if (!v2) {
    comfort_v1_metric(st, row);
    row.lk = row.hc = row.tlc = std::numeric_limits<double>::quiet_NaN();
  } else {
    row.c = std::numeric_limits<double>::quiet_NaN();
    lane_keeping(g, ctx, P, row);
    traffic_light_compliance(g, ctx, row);
    history_comfort(st, ctx, row);
  }
  return row;
}

namespace {
// v2.2's weighted average without EC (PDM-Closed's selection score and the one-stage rows).
double weighted_v2_without_ec(const MetricRow& x, const ScorerParams& P) {
  return (((P.w_progress * x.ep + P.w_ttc * x.ttc) + P.w_lane_keeping * x.lk) + P.w_history_comfort * x.hc);
}
double weight_sum_v2_without_ec(const ScorerParams& P) {
  return P.w_progress + P.w_ttc + P.w_lane_keeping + P.w_history_comfort;
}
}  // namespace

const std::vector<std::string>& metric_names(ScorerVersion v) {
  static const std::vector<std::string> v1{"NC", "DAC", "DDC", "TTC", "EP", "C"};
  static const std::vector<std::string> v2{"NC", "DAC", "DDC", "TLC", "EP", "TTC", "LK", "HC", "EC"};
  return v == ScorerVersion::V2_2 ? v2 : v1;
}

double metric_value(const MetricRow& r, const std::string& c) {
  if (c == "NC") return r.nc;
  if (c == "DAC") return r.dac;
  if (c == "DDC") return r.ddc;
  if (c == "TLC") return r.tlc;
  if (c == "EP") return r.ep;
  if (c == "TTC") return r.ttc;
  if (c == "C") return r.c;
  if (c == "LK") return r.lk;
  if (c == "HC") return r.hc;
  if (c == "EC") return r.ec;
  return std::numeric_limits<double>::quiet_NaN();
}

const ScorerParams& navsim_scorer_params() {
  static const ScorerParams p;
  return p;
}

void aggregate_batch(std::vector<MetricRow>& rows, ScorerVersion version) {
  const ScorerParams& P = navsim_scorer_params();
  if (version == ScorerVersion::V1_1) {
    double maxr = 0.0;
    std::vector<double> r(rows.size());
    for (size_t i = 0; i < rows.size(); ++i) {
      rows[i].multiplicative = rows[i].nc * rows[i].dac;
      r[i] = rows[i].progress_raw * rows[i].multiplicative;
      if (i == 0 || r[i] > maxr) maxr = r[i];
    }
    const double wsum = P.w_progress + P.w_ttc + P.w_comfort_v1 + P.w_ddc_v1;
    for (size_t i = 0; i < rows.size(); ++i) {
      auto& x = rows[i];
      if (maxr > P.progress_distance_threshold_m)
        x.ep = r[i] / maxr;  // v1.1: the masked progress
      else
        x.ep = x.multiplicative == 0.0 ? 0.0 : 1.0;
      double weighted = (((P.w_progress * x.ep + P.w_ttc * x.ttc) + P.w_comfort_v1 * x.c) + P.w_ddc_v1 * x.ddc) / wsum;
      x.pdm_score = x.multiplicative * weighted;
      x.score = x.pdm_score;
    }
  } else {
    double maxr = 0.0;
    std::vector<double> r(rows.size());
    for (size_t i = 0; i < rows.size(); ++i) {
      auto& x = rows[i];
      x.multiplicative = x.nc * x.dac * x.ddc * x.tlc;
      r[i] = x.progress_raw * x.multiplicative;
      if (i == 0 || r[i] > maxr) maxr = r[i];
    }
    for (size_t i = 0; i < rows.size(); ++i) {
      auto& x = rows[i];
      // v2.2: the unmasked progress over the best masked one; no zeroing below the threshold.
      x.ep = maxr > P.progress_distance_threshold_m ? std::clamp(x.progress_raw / maxr, 0.0, 1.0) : 1.0;
      x.pdm_score = x.multiplicative * (weighted_v2_without_ec(x, P) / weight_sum_v2_without_ec(P));
      x.score = epdms_final(x);
    }
  }
}

double epdms_final(const MetricRow& x) {
  const ScorerParams& P = navsim_scorer_params();
  double w = weighted_v2_without_ec(x, P);
  if (std::isnan(x.ec)) return x.multiplicative * (w / weight_sum_v2_without_ec(P));
  return x.multiplicative * ((w + P.w_extended_comfort * x.ec) / (weight_sum_v2_without_ec(P) + P.w_extended_comfort));
}

void apply_human_filter(MetricRow& a, const MetricRow& h) {
  // filter_m = 1 if m(human) == 0 else m(agent), for every sub-score but EC (§2.5).
  auto f = [](double& av, double hv) {
    if (hv == 0.0) av = 1.0;
  };
  f(a.nc, h.nc);
  f(a.dac, h.dac);
  f(a.ddc, h.ddc);
  f(a.tlc, h.tlc);
  f(a.ep, h.ep);
  f(a.ttc, h.ttc);
  f(a.lk, h.lk);
  f(a.hc, h.hc);
  const ScorerParams& P = navsim_scorer_params();
  a.multiplicative = a.nc * a.dac * a.ddc * a.tlc;
  a.pdm_score = a.multiplicative * (weighted_v2_without_ec(a, P) / weight_sum_v2_without_ec(P));
  a.score = epdms_final(a);
}

}  // namespace prix::eval
