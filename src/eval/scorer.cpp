#include "prix/eval/scorer.h"

#include <algorithm>
#include <cmath>
#include <unordered_set>

#include "prix/core/error.h"

namespace prix::eval {
namespace {
constexpr double kStoppedEgoCollision = 5e-2;
constexpr double kStoppedTtc = 5e-3;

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
bool is_ahead(const SimState& e, const geom::Vec2& o) {
  return std::fabs(relative_angle(e, o)) < 30.0 * (M_PI / 180.0);
}
bool is_behind(const SimState& e, const geom::Vec2& o) {
  return std::fabs(relative_angle(e, o)) > 150.0 * (M_PI / 180.0);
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

MetricRow score_proposal(const States& st, const ScoringContext& ctx) {
  const auto& obs = *ctx.observation;
  const auto& map = *ctx.drivable;
  const bool v2 = ctx.version == ScorerVersion::V2_2;
  const int T = static_cast<int>(st.size());
  std::unordered_set<std::string> route(ctx.route_lane_ids->begin(), ctx.route_lane_ids->end());
  MetricRow row;
  row.off_road.assign(T, 0);
  row.collided.assign(T, 0);

  std::vector<EgoCoords> coords(T);
  std::vector<EgoArea> areas(T);
  std::vector<geos::Geom> polys(T);
  std::vector<geos::BBox> bbs(T);
  for (int t = 0; t < T; ++t) {
    coords[t] = ego_coords(st[t].x, st[t].y, st[t].heading);
    areas[t] = ego_area(coords[t], map, route);
    polys[t] = ring_polygon(coords[t].c);
    bbs[t] = geos::bbox_of({coords[t].c[0], coords[t].c[1], coords[t].c[2], coords[t].c[3]});
    row.off_road[t] = areas[t].non_drivable;
  }

  // NC
  {
    std::unordered_set<std::string> ignore(obs.collided_track_ids.begin(), obs.collided_track_ids.end());
    for (int t = 0; t < T && row.nc > 0.0; ++t) {
      for (const auto& o : obs.at(t)) {
        if (o.red_light || o.token.find("red_light") != std::string::npos || ignore.count(o.token)) continue;
        if (!o.bbox.overlaps(bbs[t]) || !geos::intersects(polys[t].get(), o.geom.get())) continue;
        const UniqueObject& u = obs.unique.at(o.token);
        double speed = std::hypot(st[t].vx, st[t].vy);
        std::string kind;
        if (speed <= kStoppedEgoCollision) {
          kind = "stopped_ego";
        } else if (!u.is_agent || u.speed <= kStoppedEgoCollision) {
          kind = "stopped_track";
        } else if (is_behind(st[t], o.centroid)) {
          kind = "active_rear";
        } else {
          geos::Geom bumper = geos::linestring({coords[t].c[0], coords[t].c[3]});
          kind = geos::intersects(bumper.get(), o.geom.get()) ? "active_front" : "active_lateral";
        }
        bool at_fault = kind == "stopped_track" || kind == "active_front" ||
                        (kind == "active_lateral" && (areas[t].multiple_lanes || areas[t].non_drivable));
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
  // DAC
  for (int t = 0; t < T; ++t)
    if (areas[t].non_drivable) {
      row.dac = 0.0;
      row.dac_step = t;
      row.dac_corner = areas[t].off_corner;
      break;
    }
  // DDC
  {
    std::vector<double> d(T, 0.0);
    for (int t = 1; t < T; ++t) {
      double dx = coords[t].c[4].x - coords[t - 1].c[4].x, dy = coords[t].c[4].y - coords[t - 1].c[4].y;
      d[t] = std::sqrt(dx * dx + dy * dy);
      if (!areas[t].oncoming || (v2 && areas[t].center_in_intersection)) d[t] = 0.0;
    }
    if (!areas[0].oncoming || (v2 && areas[0].center_in_intersection)) d[0] = 0.0;
    const int horizon = 10;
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
    row.ddc = m < 2.0 ? 1.0 : (m < 6.0 ? 0.5 : 0.0);
    if (row.ddc == 1.0) row.ddc_step = -1;
  }
  // EP (raw)
  {
    double p0 = ctx.centerline->project(coords[0].c[4].x, coords[0].c[4].y);
    double p1 = ctx.centerline->project(coords[T - 1].c[4].x, coords[T - 1].c[4].y);
    row.progress_raw = std::max(0.0, p1 - p0);
  }
  // TTC
  {
    std::unordered_set<std::string> ignore(obs.collided_track_ids.begin(), obs.collided_track_ids.end());
    const int offs[4] = {0, 3, 6, 9};
    int last = std::min(ttc_last_step(ctx.version), T - 1);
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
        for (int i = 0; i < 4; ++i) c[i] = {coords[t].c[i].x + dxs * dtk, coords[t].c[i].y + dys * dtk};
        geos::BBox bb = geos::bbox_of({c[0], c[1], c[2], c[3]});
        geos::Geom poly;
        for (const auto& o : obs.at(step)) {
          if (o.red_light || o.token.find("red_light") != std::string::npos || ignore.count(o.token)) continue;
          if (speed < kStoppedTtc) continue;
          if (!o.bbox.overlaps(bb)) continue;
          if (!poly) poly = ring_polygon(c);
          if (!geos::intersects(poly.get(), o.geom.get())) continue;
          if (rear_in_int < 0) rear_in_int = map.in_layer(st[t].x, st[t].y, MapLayer::Intersection) ? 1 : 0;
          bool special = areas[t].multiple_lanes || areas[t].non_drivable || rear_in_int == 1;
          if (is_ahead(st[t], o.centroid) || (special && !is_behind(st[t], o.centroid))) {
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
  // Comfort (v1) / LK, TLC, HC (v2)
  if (!v2) {
    std::vector<double> t(T);
    for (int i = 0; i < T; ++i) t[i] = static_cast<double>(i) * 0.1;
    row.comfort_checks = comfort_v1(st, t);
    row.c = 1.0;
    for (bool b : row.comfort_checks)
      if (!b) row.c = 0.0;
    row.lk = row.hc = row.tlc = std::numeric_limits<double>::quiet_NaN();
  } else {
    row.c = std::numeric_limits<double>::quiet_NaN();
    int count = 0;
    for (int t = 0; t < T; ++t) {
      if (areas[t].center_in_intersection) continue;
      double dev = ctx.centerline->distance(coords[t].c[4].x, coords[t].c[4].y);
      count = dev > 0.5 ? count + 1 : 0;
      if (count >= 20) {
        row.lk = 0.0;
        row.lk_step = t;
        break;
      }
    }
    // TLC needs only the first hit; all hits are kept for reports and the golden comparison.
    for (int t = 0; t < T; ++t)
      for (const auto& o : obs.at(t)) {
        if (!o.red_light) continue;
        if (o.bbox.overlaps(bbs[t]) && geos::intersects(polys[t].get(), o.geom.get())) {
          if (row.tlc_step < 0) {
            row.tlc = 0.0;
            row.tlc_step = t;
            row.tlc_token = o.token;
          }
          row.tlc_hit_steps.push_back(t);
          break;
        }
      }
    if (ctx.past && !ctx.past->empty()) {
      States all(*ctx.past);
      all.insert(all.end(), st.begin(), st.end());
      std::vector<double> t(all.size());
      for (size_t i = 0; i < t.size(); ++i) t[i] = static_cast<double>(i) * 0.1;
      row.comfort_checks = comfort_v2(all, t);
      row.hc = 1.0;
      for (bool b : row.comfort_checks)
        if (!b) row.hc = 0.0;
    }
  }
  return row;
}

void aggregate_batch(std::vector<MetricRow>& rows, ScorerVersion version) {
  if (version == ScorerVersion::V1_1) {
    double maxr = 0.0;
    std::vector<double> r(rows.size());
    for (size_t i = 0; i < rows.size(); ++i) {
      rows[i].multiplicative = rows[i].nc * rows[i].dac;
      r[i] = rows[i].progress_raw * rows[i].multiplicative;
      if (i == 0 || r[i] > maxr) maxr = r[i];
    }
    for (size_t i = 0; i < rows.size(); ++i) {
      auto& x = rows[i];
      if (maxr > 5.0)
        x.ep = r[i] / maxr;
      else
        x.ep = x.multiplicative == 0.0 ? 0.0 : 1.0;
      double weighted = (((5.0 * x.ep + 5.0 * x.ttc) + 2.0 * x.c) + 0.0 * x.ddc) / 12.0;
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
      x.ep = maxr > 5.0 ? std::clamp(x.progress_raw / maxr, 0.0, 1.0) : 1.0;
      x.pdm_score = x.multiplicative * ((((5.0 * x.ep + 5.0 * x.ttc) + 2.0 * x.lk) + 2.0 * x.hc) / 14.0);
      x.score = epdms_final(x);
    }
  }
}

double epdms_final(const MetricRow& x) {
  double w = (((5.0 * x.ep + 5.0 * x.ttc) + 2.0 * x.lk) + 2.0 * x.hc);
  if (std::isnan(x.ec)) return x.multiplicative * (w / 14.0);
  return x.multiplicative * ((w + 2.0 * x.ec) / 16.0);
}

void apply_human_filter(MetricRow& a, const MetricRow& h) {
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
  a.multiplicative = a.nc * a.dac * a.ddc * a.tlc;
  a.pdm_score = a.multiplicative * ((((5.0 * a.ep + 5.0 * a.ttc) + 2.0 * a.lk) + 2.0 * a.hc) / 14.0);
  a.score = epdms_final(a);
}

}  // namespace prix::eval
