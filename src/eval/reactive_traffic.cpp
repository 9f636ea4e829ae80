#include "prix/eval/reactive_traffic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "prix/geom/geos.h"
#include "prix/scene/scene.h"

namespace prix::eval {

// ---- map ----
namespace {
struct Area {
    geos::Geom geom;
    geos::Prepared prepared;
    geos::BBox bbox;
    bool contains(const geom::Vec2& p) const {
      if (!bbox.contains(p.x, p.y)) return false;
      geos::Geom pt = geos::point(p.x, p.y);
      return GEOSPreparedContains_r(geos::ctx(), prepared.get(), pt.get()) == 1;
    }
};

void add_area(std::vector<Area>& v, const geom::Ring& ring) {
  Area a;
  if (ring.size() >= 3) {
    a.geom = geos::polygon(ring);
    a.prepared = geos::prepare(a.geom.get());
    a.bbox = geos::bbox_of(ring);
  }
  v.push_back(std::move(a));
}
}  // namespace

struct IdmMap::Impl {
  std::vector<Segment> lanes, connectors;
  std::vector<Area> lane_areas, connector_areas, intersections;
};

IdmMap::IdmMap(const scene::Map& map) : impl_(std::make_unique<Impl>()) {
  for (auto& l : map.lanes) {
    impl_->lanes.push_back({l.id, &l.centerline, l.speed_limit_mps});
    add_area(impl_->lane_areas, l.polygon);
  }
  for (auto& c : map.lane_connectors) {
    impl_->connectors.push_back({c.id, &c.centerline, c.speed_limit_mps});
    add_area(impl_->connector_areas, c.polygon);
  }
  for (auto& i : map.intersections) add_area(impl_->intersections, i.polygon);
}
IdmMap::~IdmMap() = default;

std::vector<const IdmMap::Segment*> IdmMap::starting_candidates(const geom::Vec2& p) const {
  std::vector<const Segment*> out;
  for (size_t i = 0; i < impl_->lanes.size(); ++i)
    if (impl_->lane_areas[i].geom && impl_->lane_areas[i].contains(p)) out.push_back(&impl_->lanes[i]);
  if (!out.empty()) return out;
  bool in_intersection = false;
  for (auto& a : impl_->intersections) in_intersection |= a.geom && a.contains(p);
  if (!in_intersection) return out;
  for (size_t i = 0; i < impl_->connectors.size(); ++i)
    if (impl_->connector_areas[i].geom && impl_->connector_areas[i].contains(p)) out.push_back(&impl_->connectors[i]);
  return out;
}

bool IdmMap::in_lane_or_intersection(const geom::Vec2& p) const {
  for (auto& a : impl_->lane_areas)
    if (a.geom && a.contains(p)) return true;
  for (auto& a : impl_->intersections)
    if (a.geom && a.contains(p)) return true;
  return false;
}

namespace {

// nuPlan InterpolatedPath over a baseline: progress = cumulative vertex distance (vertices with
// a ~0 increment dropped), x, y and the numpy-unwrapped heading linear in progress.
struct IdmPath {
  std::vector<geom::Pose2> v;
  std::vector<double> s;
  double start() const { return s.front(); }
  double end() const { return s.back(); }
  geom::Pose2 at(double p) const {
    p = std::clamp(p, start(), end());
    size_t i = std::upper_bound(s.begin(), s.end(), p) - s.begin();
    if (i >= s.size()) i = s.size() - 1;
    if (i == 0) i = 1;
    const double f = (s[i] == s[i - 1]) ? 0.0 : (p - s[i - 1]) / (s[i] - s[i - 1]);
    return {v[i - 1].x + f * (v[i].x - v[i - 1].x), v[i - 1].y + f * (v[i].y - v[i - 1].y),
            principal_value(v[i - 1].heading + f * (v[i].heading - v[i - 1].heading))};
  }
  // nuPlan trim_path: the state at `a`, the vertices strictly between, the state at `b`.
  std::vector<geom::Vec2> trimmed(double a, double b) const {
    a = std::clamp(a, start(), end());
    b = std::clamp(b, start(), end());
    std::vector<geom::Vec2> out;
    geom::Pose2 pa = at(a), pb = at(b);
    out.push_back({pa.x, pa.y});
    for (size_t i = 0; i < s.size(); ++i)
      if (s[i] > a && s[i] < b) out.push_back({v[i].x, v[i].y});
    out.push_back({pb.x, pb.y});
    return out;
  }
};

IdmPath make_path(const geom::Polyline& baseline) {
  IdmPath p;
  std::vector<double> headings;
  double acc = 0;
  const std::vector<geom::Pose2> dp = discrete_path(baseline);
  for (size_t i = 0; i < dp.size(); ++i) {
    if (i > 0) {
      const double inc = std::hypot(dp[i].x - dp[i - 1].x, dp[i].y - dp[i - 1].y);
      if (std::fabs(inc) <= 1e-8) continue;  // numpy isclose(inc, 0)
      acc += inc;
    }
    p.v.push_back(dp[i]);
    p.s.push_back(acc);
    headings.push_back(dp[i].heading);
  }
  np_unwrap(headings);
  for (size_t i = 0; i < p.v.size(); ++i) p.v[i].heading = headings[i];
  return p;
}

// Nearest pose on a baseline (shapely project/interpolate, heading towards s + 0.5).
struct NearestPose {
  double s = 0;
  geom::Pose2 pose;
};
NearestPose nearest_pose(const geom::Polyline& baseline, const geom::Vec2& c) {
  geos::Geom line = geos::linestring(baseline);
  NearestPose n;
  n.s = geos::project(line.get(), c.x, c.y);
  geom::Vec2 p = geos::interpolate(line.get(), n.s);
  geom::Vec2 q = geos::interpolate(line.get(), n.s + 0.5);
  double h;
  if (q.x == p.x && q.y == p.y) {
    geom::Vec2 b = geos::interpolate(line.get(), n.s - 0.5);
    h = std::atan2(p.y - b.y, p.x - b.x);
  } else {
    h = std::atan2(q.y - p.y, q.x - p.x);
  }
  n.pose = {p.x, p.y, h};
  return n;
}

geos::Geom box_geom(const geom::Pose2& center, double length, double width) {
  return geos::polygon(box_corners(center, length, width));
}

// The ego as the IDM agents see it (QUIRK): the Pacifica box centred on the rear-axle point.
geos::Geom ego_geom_for_idm(const SimState& e) {
  return box_geom({e.x, e.y, e.heading}, scene::EgoVehicle::kLength, scene::EgoVehicle::kWidth);
}

struct IdmAgent {
  std::string token;
  const TrafficObject* frame0 = nullptr;
  IdmPath path;
  std::optional<double> segment_limit;
  double progress = 0, v = 0, target = 0;
  double length = 0, width = 0;
  geos::Geom occupancy;  // projected footprint of the last step (snapped box at the start)
  bool active = true;
  geom::Pose2 pose() const { return path.at(progress); }
};

// An occupancy entry: the ego or an IDM agent (index), with its geometry.
struct Occupant {
  int agent = -1;  // -1 = ego
  const GEOSGeometry* geom = nullptr;
};

}  // namespace

namespace {
// The IDM agents of frame 0 (nuPlan's IDMAgentManager set-up): each vehicle snapped to its best
// starting lane baseline unless the initial ego footprint or an earlier agent occupies it; the
// vehicles off any lane and slow, or too far off their baseline, stay as logged (`parked`).
void init_idm_agents(const IdmMap& map, const std::vector<TrafficObject>& frame0, const SimState& ego0, const IdmParams& prm,
                     std::vector<IdmAgent>& agents, std::vector<const TrafficObject*>& parked) {
  std::vector<geos::Geom> init_occupancy;
  {
    EgoCoords ec = ego_coords(ego0.x, ego0.y, ego0.heading);
    init_occupancy.push_back(geos::polygon({ec.c[0], ec.c[1], ec.c[2], ec.c[3]}));
  }
  double fallback_target = prm.target_velocity_mps;
  const double ego_speed0 = std::hypot(ego0.vx, ego0.vy);
  for (auto& o : frame0) {
    if (o.type != scene::AgentType::Vehicle) continue;
    const geom::Vec2 c{o.center.x, o.center.y};
    const double speed = std::hypot(o.vx, o.vy);
    auto cands = map.starting_candidates(c);
    if (cands.empty()) {
      if (speed < prm.parked_speed_mps && !map.in_lane_or_intersection(c)) parked.push_back(&o);
      continue;
    }
    const IdmMap::Segment* best = nullptr;
    NearestPose best_pose;
    double best_diff = std::numeric_limits<double>::infinity();
    for (auto* seg : cands) {
      if (seg->baseline->size() < 2) continue;
      NearestPose np = nearest_pose(*seg->baseline, c);
      const double diff = std::fabs(np.pose.heading - o.center.heading);  // raw, not wrapped (nuPlan)
      if (diff < best_diff) best_diff = diff, best = seg, best_pose = np;
    }
    if (!best) continue;
    if (std::hypot(best_pose.pose.x - c.x, best_pose.pose.y - c.y) > prm.snap_distance_m) {
      parked.push_back(&o);  // rule (b): off its baseline, kept as logged
      continue;
    }
    geos::Geom snapped = box_geom(best_pose.pose, o.length, o.width);
    bool blocked = false;
    for (auto& g : init_occupancy) blocked |= geos::intersects(g.get(), snapped.get());
    if (blocked) continue;
    IdmAgent a;
    a.token = o.token;
    a.frame0 = &o;
    a.path = make_path(*best->baseline);
    if (a.path.s.size() < 2) continue;
    a.segment_limit = best->speed_limit_mps;
    a.progress = best_pose.s;
    a.v = std::isnan(speed) ? ego_speed0 : speed;
    // QUIRK: the fallback target is overwritten by each accepted vehicle's limit.
    if (best->speed_limit_mps && *best->speed_limit_mps != 0.0) fallback_target = *best->speed_limit_mps;
    a.target = (best->speed_limit_mps && *best->speed_limit_mps != 0.0) ? *best->speed_limit_mps : fallback_target;
    a.length = o.length;
    a.width = o.width;
    init_occupancy.push_back(geos::Geom(GEOSGeom_clone_r(geos::ctx(), snapped.get())));
    a.occupancy = std::move(snapped);
    agents.push_back(std::move(a));
  }

}

// One IDM step of agent i: the nearest occupant its corridor meets (the ego or another agent, else
// its path's end), nuPlan's IDM acceleration by forward Euler, and its projected footprint.
void idm_step(std::vector<IdmAgent>& agents, size_t i, const SimState& e, const GEOSGeometry* ego_geom, double ego_speed,
              const IdmParams& prm, double s_star_coef) {
  IdmAgent& a = agents[i];
  // Path to go from the clamped progress (the last two vertices at the very end).
  std::vector<geom::Vec2> to_go;
  if (a.progress >= a.path.end()) {
    const size_t n = a.path.v.size();
    to_go = {{a.path.v[n - 2].x, a.path.v[n - 2].y}, {a.path.v[n - 1].x, a.path.v[n - 1].y}};
  } else {
    to_go = a.path.trimmed(a.progress, a.path.end());
  }
  geos::Geom corridor = geos::buffer(geos::linestring(to_go).get(), a.width / 2, 2);
  // Nearest other occupant hit by the corridor.
  double gap_in = 0, lead_speed = 0, rear = 0;
  double best = std::numeric_limits<double>::infinity();
  int lead = -2;  // -2 none, -1 ego, k agent
  auto consider = [&](int who, const GEOSGeometry* g) {
    if (!geos::intersects(corridor.get(), g)) return;
    const double d = geos::distance(a.occupancy.get(), g);
    if (d < best) best = d, lead = who;
  };
  consider(-1, ego_geom);
  for (size_t k = 0; k < agents.size(); ++k)
    if (k != i && agents[k].active) consider(static_cast<int>(k), agents[k].occupancy.get());
  const double heading = a.pose().heading;
  if (lead != -2) {
    gap_in = best;
    rear = 0;
    const double lh = lead == -1 ? e.heading : agents[lead].pose().heading;
    const double ls = lead == -1 ? ego_speed : agents[lead].v;
    lead_speed = ls * std::cos(principal_value(lh - heading));
  } else {
    gap_in = a.path.end() - a.progress;
    lead_speed = 0;
    rear = a.length / 2;
  }
  if (a.segment_limit && *a.segment_limit > 0) a.target = *a.segment_limit;
  // nuPlan IDM, forward Euler.
  const double v = a.v;
  const double s_star = prm.min_gap_m + prm.headway_s * v + v * (v - lead_speed) * s_star_coef;
  const double gap = std::max(gap_in - rear, prm.min_gap_m);
  const double acc = prm.accel_max * (1.0 - std::pow(v / a.target, prm.exponent) - (s_star / gap) * (s_star / gap));
  a.progress += prm.dt_s * v;
  a.v = std::max(v + prm.dt_s * std::clamp(acc, -prm.decel_max, prm.accel_max), 0.0);
  // Projected footprint: the path ahead for the headway, buffered, and the box.
  geom::Pose2 np = a.pose();
  std::vector<geom::Vec2> ahead = a.path.trimmed(a.progress - a.length / 2, a.progress + a.length / 2 + prm.headway_s * a.v);
  geos::Geom box = box_geom(np, a.length, a.width);
  double len = 0;
  for (size_t k = 1; k < ahead.size(); ++k) len += std::hypot(ahead[k].x - ahead[k - 1].x, ahead[k].y - ahead[k - 1].y);
  if (len > 1e-9) {
    geos::Geom band = geos::buffer(geos::linestring(ahead).get(), a.width / 2, 2);
    a.occupancy = geos::Geom(GEOSUnion_r(geos::ctx(), band.get(), box.get()));
  } else {
    a.occupancy = std::move(box);
  }
}
}  // namespace

TrafficFrames idm_traffic(const IdmMap& map, const TrafficFrames& gt, const States& ego, const IdmParams& prm) {
  const int T = static_cast<int>(gt.size());
  TrafficFrames out(T);
  if (T == 0) return out;
  const auto& frame0 = gt[0];
  out[0] = frame0;  // frame 0: the unfiltered frame-0 objects

  // ---- initialisation (true initial ego footprint) ----
  std::vector<IdmAgent> agents;
  std::vector<const TrafficObject*> parked;  // frame-0 vehicles kept as logged when clear of agents
  init_idm_agents(map, frame0, ego[0], prm, agents, parked);

  // ---- steps ----
  const double s_star_coef = 1.0 / (2.0 * std::sqrt(prm.accel_max * prm.decel_max));
  for (int t = 1; t < T; ++t) {
    const SimState& e = ego[std::min<size_t>(t - 1, ego.size() - 1)];
    geos::Geom ego_geom = ego_geom_for_idm(e);
    const double ego_speed = std::hypot(e.vx, e.vy);
    for (auto& a : agents) {
      if (!a.active) continue;
      geom::Pose2 p = a.pose();
      if (std::hypot(p.x - e.x, p.y - e.y) > prm.radius_m) a.active = false;
    }
    for (size_t i = 0; i < agents.size(); ++i) {
      if (!agents[i].active) continue;
      idm_step(agents, i, e, ego_geom.get(), ego_speed, prm, s_star_coef);
    }
    // Output frame t.
    std::vector<geos::Geom> boxes;
    for (auto& a : agents) {
      if (!a.active) continue;
      geom::Pose2 p = a.pose();
      TrafficObject o = *a.frame0;
      o.center = p;
      o.vx = a.v * std::cos(p.heading);
      o.vy = a.v * std::sin(p.heading);
      out[t].push_back(o);
      boxes.push_back(box_geom(p, a.length, a.width));
    }
    for (auto* o : parked) {
      geos::Geom g = box_geom(o->center, o->length, o->width);
      bool hit = false;
      for (auto& b : boxes) hit |= geos::intersects(g.get(), b.get());
      if (!hit) out[t].push_back(*o);
    }
    for (auto& o : gt[t])
      if (o.type != scene::AgentType::Vehicle) out[t].push_back(o);
  }
  return out;
}

Observation reactive_observation(const TrafficFrames& frames, const Observation& base) {
  Observation obs = observation_from_frames(frames);
  for (int t = 0; t < obs.num_steps() && t < base.num_steps(); ++t)
    for (const auto& o : base.at(t)) {
      if (!o.red_light) continue;
      ObsObject r;
      r.token = o.token;
      r.type = o.type;
      r.red_light = true;
      r.ring = o.ring;
      r.geom = geos::polygon(o.ring);
      r.bbox = o.bbox;
      r.centroid = o.centroid;
      obs.maps[t].push_back(std::move(r));
    }
  return obs;
}

}  // namespace prix::eval
