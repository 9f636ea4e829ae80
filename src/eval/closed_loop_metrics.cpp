#include "prix/eval/closed_loop_metrics.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <set>

#include "prix/eval/metric_cache.h"
#include "prix/eval/scorer.h"
#include "prix/geom/polygon.h"
#include "prix/geom/polyline.h"
#include "prix/geom/se2.h"

namespace prix::eval {

namespace {

constexpr double kDtS = 0.1;
constexpr double kStoppedMps = 0.05;          // nuPlan stopped_speed_threshold (collisions)
constexpr double kTtcStoppedMps = 5e-3;        // compute_time_to_collision's stopped ego
constexpr double kLeastMinTtcS = 0.95;         // least_min_ttc
constexpr double kTtcHorizonS = 3.0;           // time_horizon (projection 0.1 .. 2.9 s)
constexpr double kDacMaxViolationM = 0.3;      // drivable_area_compliance max_violation_threshold
constexpr double kDdcComplianceM = 2.0, kDdcViolationM = 6.0;  // driving_direction thresholds
constexpr int kDdcHorizonSteps = 10;           // time_horizon 1 s at 0.1 s
constexpr double kProgressThresholdM = 2.0;    // score_progress_threshold
constexpr double kMinProgressRatio = 0.2;      // ego_is_making_progress min_progress_threshold
constexpr double kMaxOverspeedMps = 2.23;      // speed_limit_compliance max_overspeed_value_threshold
constexpr double kAheadDeg = 30.0, kBehindDeg = 150.0;
constexpr int kB2dComfortWindow = 20;          // Bench2Drive: comfort per 20-frame chunk
constexpr double kB2dCompletion = 0.99;        // a route counts as completed above 99 %

bool is_vru(scene::AgentType t) { return t == scene::AgentType::Pedestrian || t == scene::AgentType::Bicycle; }

// The map layers the metrics read, prepared once per rollout (GEOS).
struct MapIndex {
  struct LanePoly {
    std::string id;
    bool connector = false;
    const geom::Polyline* baseline = nullptr;
    std::vector<double> limits;  // lane: its limit; connector: its incoming and outgoing lanes' (spec A.7)
    bool limits_known = true;
    std::unique_ptr<geom::Prepared> poly;
  };
  std::vector<LanePoly> lanes;
  std::unique_ptr<geom::Prepared> drivable, intersections;
  std::map<std::string, const scene::LaneConnector*> connectors;
  std::set<std::string> route_lanes;

  MapIndex(const scene::Map& m, const std::vector<std::string>& route_rbs) {
    auto limit_of = [&](const std::string& lane_id, LanePoly& lp) {
      const scene::Lane* l = m.find_lane(lane_id);
      if (!l || !l->speed_limit_mps || *l->speed_limit_mps <= 0) lp.limits_known = false;
      else lp.limits.push_back(*l->speed_limit_mps);
    };
    for (auto& l : m.lanes) {
      if (l.polygon.size() < 3) continue;
      LanePoly lp;
      lp.id = l.id, lp.baseline = &l.centerline;
      limit_of(l.id, lp);
      lp.poly = std::make_unique<geom::Prepared>(geom::make_polygon(l.polygon));
      lanes.push_back(std::move(lp));
    }
    for (auto& c : m.lane_connectors) {
      connectors[c.id] = &c;
      if (c.polygon.size() < 3) continue;
      LanePoly lp;
      lp.id = c.id, lp.connector = true, lp.baseline = &c.centerline;
      limit_of(c.from_lane_id, lp);
      limit_of(c.to_lane_id, lp);
      lp.poly = std::make_unique<geom::Prepared>(geom::make_polygon(c.polygon));
      lanes.push_back(std::move(lp));
    }
    std::vector<geom::Ring> d, x;
    for (auto& r : m.roadblocks) d.push_back(r.polygon);
    for (auto& r : m.roadblock_connectors) d.push_back(r.polygon);
    for (auto& a : m.intersections) d.push_back(a.polygon), x.push_back(a.polygon);
    for (auto& a : m.carparks) d.push_back(a.polygon);
    drivable = std::make_unique<geom::Prepared>(geom::union_all(d));
    intersections = std::make_unique<geom::Prepared>(geom::union_all(x));
    for (auto& id : route_rbs) {
      if (auto* r = m.find_roadblock(id)) route_lanes.insert(r->lane_ids.begin(), r->lane_ids.end());
      if (auto* r = m.find_roadblock_connector(id)) route_lanes.insert(r->lane_connector_ids.begin(), r->lane_connector_ids.end());
    }
  }
  // The same object, or a connector and the lane it leaves or enters, or two connectors between
  // the same lanes (route_extractor's connected route objects).
  bool connected(const LanePoly& a, const LanePoly& b) const {
    if (&a == &b) return true;
    auto ends = [&](const LanePoly& x, std::string& from, std::string& to) {
      if (!x.connector) return false;
      auto it = connectors.find(x.id);
      if (it == connectors.end()) return false;
      from = it->second->from_lane_id, to = it->second->to_lane_id;
      return true;
    };
    std::string af, at, bf, bt;
    const bool ac = ends(a, af, at), bc = ends(b, bf, bt);
    if (ac && !bc) return af == b.id || at == b.id;
    if (bc && !ac) return bf == a.id || bt == a.id;
    if (ac && bc) return af == bf || at == bt || at == bf || af == bt;
    return false;
  }
  // The lane / connector the ego centre is on (nuPlan's ego_driven_route: route objects first).
  const LanePoly* lane_at(const geom::Vec2& p) const {
    const LanePoly* any = nullptr;
    for (auto& l : lanes)
      if (l.poly->covers_point(p)) {
        if (route_lanes.count(l.id)) return &l;
        if (!any) any = &l;
      }
    return any;
  }
};

// Per-step ego geometry shared by the metrics.
struct EgoStep {
  EgoCoords c;            // FL, RL, RR, FR, centre
  geom::Ring ring;
  double speed = 0;
  // In nuPlan's "common or connected route objects" (T_cc, spec A.0): every corner on a lane or
  // connector, and the corners' objects the same or connected (not straddling unconnected lanes).
  bool in_common = false;
  bool off_drivable = false, far_off = false, in_intersection = false;
  const MapIndex::LanePoly* lane = nullptr;
};

double angle_to(const SimState& e, const geom::Vec2& o) {
  const double a = std::atan2(o.y - e.y, o.x - e.x) - e.heading;
  return std::abs(std::atan2(std::sin(a), std::cos(a))) * 180.0 / M_PI;
}

std::vector<EgoStep> ego_steps(const States& ego, const MapIndex& mi) {
  std::vector<EgoStep> out(ego.size());
  for (size_t k = 0; k < ego.size(); ++k) {
    EgoStep& e = out[k];
    e.c = ego_coords(ego[k].x, ego[k].y, ego[k].heading);
    e.ring = {e.c.c[0], e.c.c[1], e.c.c[2], e.c.c[3]};
    e.speed = std::hypot(ego[k].vx, ego[k].vy);
    std::vector<const MapIndex::LanePoly*> at[4];
    for (auto& l : mi.lanes)
      for (int i = 0; i < 4; ++i)
        if (l.poly->covers_point(e.c.c[i])) at[i].push_back(&l);
    e.in_common = !at[0].empty() && !at[1].empty() && !at[2].empty() && !at[3].empty();
    for (int i = 0; i < 4 && e.in_common; ++i)
      for (int j = i + 1; j < 4 && e.in_common; ++j) {
        bool linked = false;
        for (auto* a : at[i])
          for (auto* b : at[j]) linked |= mi.connected(*a, *b);
        e.in_common = linked;
      }
    for (int i = 0; i < 4; ++i) {
      if (mi.drivable->covers_point(e.c.c[i])) continue;
      e.off_drivable = true;
      if (geom::distance(geom::make_point(e.c.c[i]), mi.drivable->geometry()) >= kDacMaxViolationM) e.far_off = true;
    }
    e.in_intersection = mi.intersections->covers_point({ego[k].x, ego[k].y});
    e.lane = mi.lane_at(e.c.c[4]);
  }
  return out;
}

geom::Ring agent_ring(const scene::Agent& a) { return geom::box_ring(a.box); }

bool boxes_touch(const geom::Ring& a, const geom::Vec2& ca, double ra, const geom::Ring& b, const geom::Vec2& cb, double rb) {
  if (geom::dist(ca, cb) > ra + rb) return false;  // nuPlan's quick radius test first
  return geom::rings_intersect(a, b);
}

struct CollisionPass {
  std::map<std::string, int> collided;  // track -> the step of its first collision, at fault or not (TTC excludes it from then on)
  std::vector<int> at_fault_steps;
  int vru = 0, vehicle = 0, object = 0;
};

// A.1: new collisions per frame, classified; B.2: every new collision is an infraction.
CollisionPass collisions(const RolloutTrace& tr, const std::vector<EgoStep>& es, std::vector<Infraction>& inf) {
  CollisionPass cp;
  const double ego_r = std::hypot(scene::EgoVehicle::kLength, scene::EgoVehicle::kWidth) / 2;
  for (size_t k = 0; k < es.size(); ++k) {
    const EgoStep& e = es[k];
    for (auto& a : tr.agents[k]) {
      if (cp.collided.count(a.token)) continue;
      if (!boxes_touch(e.ring, e.c.c[4], ego_r, agent_ring(a), {a.box.center.x, a.box.center.y},
                       std::hypot(a.box.length, a.box.width) / 2))
        continue;
      cp.collided.emplace(a.token, (int)k);
      const bool agent = !scene::is_static_type(a.type);
      const double speed = agent ? std::hypot(a.vx, a.vy) : 0.0;
      std::string kind;
      if (e.speed <= kStoppedMps) kind = "stopped_ego";
      else if (!agent || speed <= kStoppedMps) kind = "stopped_track";
      else if (angle_to(tr.ego[k], {a.box.center.x, a.box.center.y}) > kBehindDeg) kind = "active_rear";
      else kind = geom::rings_intersect({e.c.c[0], e.c.c[3], e.c.c[3], e.c.c[0]}, agent_ring(a)) ? "active_front" : "active_lateral";
      const bool at_fault = kind == "stopped_track" || kind == "active_front" ||
                            (kind == "active_lateral" && !e.in_common);
      if (at_fault) {
        cp.at_fault_steps.push_back((int)k);
        if (is_vru(a.type)) ++cp.vru;
        else if (a.type == scene::AgentType::Vehicle) ++cp.vehicle;
        else ++cp.object;
      }
      Infraction x;
      x.kind = a.type == scene::AgentType::Pedestrian ? "collision_pedestrian"
               : a.type == scene::AgentType::Bicycle  ? "collision_bicycle"
               : a.type == scene::AgentType::Vehicle  ? "collision_vehicle"
                                                      : "collision_static";
      x.step = (int)k, x.object = a.token + " (" + kind + ")", x.at_fault = at_fault;
      inf.push_back(x);
    }
  }
  return cp;
}

// A.3: the worst distance driven against the lane within any 1 s window.
double driving_direction(const std::vector<EgoStep>& es, std::vector<Infraction>& inf) {
  std::vector<double> p(es.size(), 0.0);
  const MapIndex::LanePoly* prev_lane = nullptr;
  double prev_d = 0;
  for (size_t k = 0; k < es.size(); ++k) {
    const auto* l = es[k].lane;
    if (!l || !l->baseline || l->baseline->size() < 2) {
      prev_lane = nullptr;
      continue;
    }
    const double d = geom::project(*l->baseline, es[k].c.c[4]).s;
    if (k > 0 && l == prev_lane) p[k] = d == 0.0 ? 0.0 : d - prev_d;
    prev_lane = l, prev_d = d;
  }
  double worst = 0;
  int worst_step = -1;
  for (size_t k = 0; k < p.size(); ++k) {
    double s = 0;
    for (size_t j = k >= (size_t)kDdcHorizonSteps ? k - kDdcHorizonSteps : 0; j <= k; ++j) s += p[j];
    if (s < worst) worst = s, worst_step = (int)k;
  }
  const double m = std::abs(worst);
  if (m >= kDdcComplianceM) {
    Infraction x;
    x.kind = "wrong_way", x.step = worst_step, x.object = std::to_string(m).substr(0, 4) + " m against the lane in 1 s";
    inf.push_back(x);
  }
  return m < kDdcComplianceM ? 1.0 : (m < kDdcViolationM ? 0.5 : 0.0);
}

// A.6: time to collision with the objects ahead, both projected at constant speed along heading.
double time_to_collision(const RolloutTrace& tr, const std::vector<EgoStep>& es, const CollisionPass& cp, double& min_ttc) {
  std::set<int> at_fault(cp.at_fault_steps.begin(), cp.at_fault_steps.end());
  const double ego_l = scene::EgoVehicle::kLength, ego_w = scene::EgoVehicle::kWidth;
  const double ego_r = std::hypot(ego_l, ego_w) / 2;
  bool ok = true;
  min_ttc = 1e9;
  for (size_t k = 0; k < es.size(); ++k) {
    double ttc = 1e9;
    const SimState& s = tr.ego[k];
    if (at_fault.count((int)k)) {
      ttc = 0;
    } else if (es[k].speed > kTtcStoppedMps) {
      const geom::Vec2 c0 = es[k].c.c[4];
      const double h = s.heading, v = es[k].speed;
      struct Track { geom::OrientedBox box; double vx, vy, r; };
      std::vector<Track> tracks;
      for (auto& a : tr.agents[k]) {
        auto it = cp.collided.find(a.token);
        if (it != cp.collided.end() && it->second <= (int)k) continue;
        const geom::Vec2 ac{a.box.center.x, a.box.center.y};
        const double ang = angle_to(s, ac);
        const bool keep = ang < kAheadDeg || ((es[k].in_common || es[k].in_intersection) && ang <= kBehindDeg);
        if (!keep) continue;
        const double sp = scene::is_static_type(a.type) ? 0.0 : std::hypot(a.vx, a.vy);
        const double r = std::hypot(a.box.length, a.box.width) / 2;
        if (geom::dist(ac, c0) > r + ego_r + (v + sp) * kTtcHorizonS) continue;  // cannot meet within the horizon
        tracks.push_back({a.box, sp * std::cos(a.box.center.heading), sp * std::sin(a.box.center.heading), r});
      }
      for (int i = 1; i * kDtS < kTtcHorizonS - 1e-9 && ttc > 1e8 && !tracks.empty(); ++i) {
        const double t = i * kDtS;
        geom::OrientedBox eb{{c0.x + v * t * std::cos(h), c0.y + v * t * std::sin(h), h}, ego_l, ego_w};
        const geom::Ring er = geom::box_ring(eb);
        for (auto& tk : tracks) {
          geom::OrientedBox b = tk.box;
          b.center.x += tk.vx * t, b.center.y += tk.vy * t;
          if (boxes_touch(er, {eb.center.x, eb.center.y}, ego_r, geom::box_ring(b), {b.center.x, b.center.y}, tk.r)) {
            ttc = t;
            break;
          }
        }
      }
    }
    min_ttc = std::min(min_ttc, ttc);
    if (!(kLeastMinTtcS < ttc)) ok = false;
  }
  return ok ? 1.0 : 0.0;
}

// A.7: the integral of the speed above the lane's limit, against 2.23 m/s over the duration.
double speed_limit(const std::vector<EgoStep>& es) {
  double sum = 0;
  for (auto& e : es) {
    if (!e.lane || !e.lane->limits_known || e.lane->limits.empty()) continue;
    const double lim = *std::max_element(e.lane->limits.begin(), e.lane->limits.end());
    sum += std::max(0.0, e.speed - lim);
  }
  if (sum <= 0) return 1.0;
  const double T = (es.size() - 1) * kDtS;
  if (T <= 0) return 1.0;
  return std::max(0.0, 1.0 - sum * kDtS / (kMaxOverspeedMps * T));
}

double along(const geom::Polyline& route, const geom::Vec2& p) { return route.size() < 2 ? 0.0 : geom::project(route, p).s; }

std::vector<double> times(size_t n) {
  std::vector<double> t(n);
  for (size_t i = 0; i < n; ++i) t[i] = i * kDtS;
  return t;
}

bool comfortable(const States& s) {
  if (s.size() < 6) return true;  // too short for the yaw-acceleration filter (window 5, order 3)
  for (bool b : comfort_v2(s, times(s.size())))
    if (!b) return false;
  return true;
}

geom::Vec2 center_of(const SimState& s) {
  const EgoCoords c = ego_coords(s.x, s.y, s.heading);
  return c.c[4];
}

}  // namespace

double b2d_penalty(const std::string& kind) {
  if (kind == "collision_pedestrian" || kind == "collision_bicycle") return 0.50;
  if (kind == "collision_vehicle") return 0.60;
  if (kind == "collision_static") return 0.65;
  if (kind == "red_light") return 0.70;
  if (kind == "blocked") return 0.70;
  return 1.0;
}

namespace {

// nuPlan's closed-loop score of the rollout (spec A): the multipliers and the weighted mean.
NuplanScores nuplan_scores(const RolloutTrace& tr, const std::vector<EgoStep>& es, const geom::Polyline& route,
                           CollisionPass& cp, std::vector<Infraction>& inf) {
  NuplanScores np;
  const size_t N = tr.ego.size();
  cp = collisions(tr, es, inf);
  auto f = [](int n, int thr) { return std::max(0.0, 1.0 - (double)n / (thr + 1)); };
  np.no_at_fault_collisions = cp.at_fault_steps.empty() ? 1.0 : f(cp.vru, 0) * f(cp.vehicle, 0) * f(cp.object, 1);
  for (size_t k = 0; k < N; ++k)
    if (es[k].far_off) {
      np.drivable_area_compliance = 0.0;
      break;
    }
  np.driving_direction_compliance = driving_direction(es, inf);
  // A.4 / A.5: progress of the centre along the expert's route, against the expert's.
  const geom::Vec2 e0 = center_of(tr.ego.front()), e1 = center_of(tr.ego.back());
  np.ego_progress_m = along(route, e1) - along(route, e0);
  if (tr.expert.size() >= 2) {
    const size_t last = std::min(tr.expert.size(), N) - 1;
    auto ec = [&](const geom::Pose2& p) { return ego_coords(p.x, p.y, p.heading).c[4]; };
    np.expert_progress_m = along(route, ec(tr.expert[last])) - along(route, ec(tr.expert[0]));
  }
  const double E = np.ego_progress_m, X = np.expert_progress_m;
  np.progress = E < -kProgressThresholdM ? 0.0 : std::min(1.0, std::max(E, kProgressThresholdM) / std::max(X, kProgressThresholdM));
  np.making_progress = np.progress >= kMinProgressRatio ? 1.0 : 0.0;
  np.time_to_collision = time_to_collision(tr, es, cp, np.min_ttc_s);
  np.speed_limit = speed_limit(es);
  np.comfort = comfortable(tr.ego) ? 1.0 : 0.0;
  np.score = np.no_at_fault_collisions * np.drivable_area_compliance * np.driving_direction_compliance * np.making_progress *
             (5 * np.progress + 5 * np.time_to_collision + 4 * np.speed_limit + 2 * np.comfort) / 16.0;
  return np;
}

// The step the route ends at (the ego centre leaves the drivable area; spec B.1), with its
// infractions: route_deviation there and off_road at the first corner off before it.
int route_end(const std::vector<EgoStep>& es, const MapIndex& mi, Bench2DriveScores& b, std::vector<Infraction>& inf) {
  const size_t N = es.size();
  int end = (int)N - 1;
  for (size_t k = 0; k < N; ++k)
    if (es[k].off_drivable && !mi.drivable->covers_point(es[k].c.c[4])) {
      end = (int)k;
      b.route_end_step = (int)k;
      Infraction x;
      x.kind = "route_deviation", x.step = (int)k, x.object = "ego centre off the drivable area";
      inf.push_back(x);
      break;
    }
  for (size_t k = 0; k < N; ++k)
    if (es[k].off_drivable && (int)k <= end) {
      Infraction x;
      x.kind = "off_road", x.step = (int)k, x.object = "a corner off the drivable area";
      inf.push_back(x);
      break;
    }
  return end;
}

// Red light (spec B.2): the ego centre enters a lane connector while its light is red, once per connector.
void red_lights(const RolloutTrace& tr, const std::vector<EgoStep>& es, int end, std::vector<Infraction>& inf) {
  std::set<std::string> ran;
  for (int k = 1; k <= end; ++k) {
    const auto* l = es[k].lane;
    if (!l || !l->connector || (es[k - 1].lane == l) || ran.count(l->id)) continue;
    for (auto& tl : tr.lights[k])
      if (tl.red && tl.lane_connector_id == l->id) {
        ran.insert(l->id);
        Infraction x;
        x.kind = "red_light", x.step = k, x.object = l->id;
        inf.push_back(x);
      }
  }
}

// Efficiency (spec B.6): ego speed over the mean speed of the other vehicles at 20 route checkpoints, %.
double efficiency(const RolloutTrace& tr, const std::vector<EgoStep>& es, const geom::Polyline& route, int end, double route_len) {
  const geom::Vec2 e0 = es.front().c.c[4];
  double eff_sum = 0;
  int eff_n = 0, next_cp = 1;
  for (int k = 0; k <= end && route_len >= kProgressThresholdM; ++k) {
    const double rc = (along(route, es[k].c.c[4]) - along(route, e0)) / route_len;
    if (rc * 20 < next_cp) continue;
    next_cp = (int)std::floor(rc * 20) + 1;
    double vs = 0;
    int n = 0;
    for (auto& a : tr.agents[k])
      if (a.type == scene::AgentType::Vehicle) vs += std::hypot(a.vx, a.vy), ++n;
    if (n == 0 || vs <= 0) continue;
    const double pct = 100.0 * es[k].speed / (vs / n);
    if (pct > 1000) continue;
    eff_sum += pct, ++eff_n;
  }
  return eff_n ? eff_sum / eff_n : -1.0;
}

// Comfortness (spec B.7): the share of 20-frame chunks inside nuPlan's comfort bounds.
double chunk_comfort(const States& ego) {
  int chunks = 0, good = 0;
  for (size_t s0 = 0; s0 + kB2dComfortWindow <= ego.size(); s0 += kB2dComfortWindow) {
    States c(ego.begin() + s0, ego.begin() + s0 + kB2dComfortWindow);
    ++chunks;
    good += comfortable(c) ? 1 : 0;
  }
  return chunks ? (double)good / chunks : 1.0;
}

// Bench2Drive's statistics of the rollout (spec B), the infractions added to `inf`.
Bench2DriveScores b2d_scores(const RolloutTrace& tr, const std::vector<EgoStep>& es, const MapIndex& mi,
                             const geom::Polyline& route, double expert_progress_m, std::vector<Infraction>& inf) {
  Bench2DriveScores b;
  const size_t N = es.size();
  const int end = route_end(es, mi, b, inf);
  red_lights(tr, es, end, inf);
  const double route_len = std::max(expert_progress_m, 0.0);
  const double driven = along(route, es[end].c.c[4]) - along(route, es.front().c.c[4]);
  b.route_completion = route_len < kProgressThresholdM ? 1.0 : std::clamp(driven / route_len, 0.0, 1.0);
  // Blocked: standing still for the last 5 s short of the route's end (Bench2Drive's 60 s on a 15 s run).
  const int still = 50;
  if (b.route_completion < kB2dCompletion && end == (int)N - 1 && (int)N > still) {
    bool stopped = true;
    for (int k = (int)N - still; k < (int)N && stopped; ++k) stopped = es[k].speed < 0.1;
    if (stopped) {
      Infraction x;
      x.kind = "blocked", x.step = (int)N - still, x.object = "stood still for 5 s short of the route's end";
      inf.push_back(x);
    }
  }
  for (auto& x : inf)
    if (x.step <= end) b.penalty *= b2d_penalty(x.kind);
  b.driving_score = b.route_completion * b.penalty;
  bool clean = true;
  for (auto& x : inf) clean &= b2d_penalty(x.kind) == 1.0 && x.kind != "route_deviation";
  b.success = b.route_completion >= kB2dCompletion && clean;
  b.efficiency = efficiency(tr, es, route, end, route_len);
  b.comfort = chunk_comfort(tr.ego);
  return b;
}

}  // namespace

ClosedLoopScores score_rollout(const RolloutTrace& tr, const scene::Map& map, const geom::Polyline& route,
                               const std::vector<std::string>& route_roadblock_ids) {
  ClosedLoopScores out;
  const size_t N = tr.ego.size();
  if (N == 0) return out;
  const MapIndex mi(map, route_roadblock_ids);
  const std::vector<EgoStep> es = ego_steps(tr.ego, mi);
  auto& inf = out.infractions;
  CollisionPass cp;
  out.nuplan = nuplan_scores(tr, es, route, cp, inf);
  out.b2d = b2d_scores(tr, es, mi, route, out.nuplan.expert_progress_m, inf);
  for (auto& x : inf) {
    x.step = std::clamp(x.step, 0, (int)N - 1);
    x.t_s = x.step * kDtS;
    x.position = {tr.ego[x.step].x, tr.ego[x.step].y};
    if (x.step < (int)tr.plan_step.size()) x.plan_step = tr.plan_step[x.step];
  }
  std::stable_sort(inf.begin(), inf.end(), [](const Infraction& a, const Infraction& c) { return a.step < c.step; });
  return out;
}

}  // namespace prix::eval
