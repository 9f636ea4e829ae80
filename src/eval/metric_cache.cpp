#include "prix/eval/metric_cache.h"

#include <algorithm>
#include <cmath>

#include "prix/core/error.h"

namespace prix::eval {
namespace {
constexpr double kMapRadius = 100.0;
}

const char* map_layer_name(MapLayer l) {
  switch (l) {
    case MapLayer::Roadblock: return "ROADBLOCK";
    case MapLayer::Lane: return "LANE";
    case MapLayer::LaneConnector: return "LANE_CONNECTOR";
    case MapLayer::Intersection: return "INTERSECTION";
    case MapLayer::Carpark: return "CARPARK_AREA";
  }
  return "?";
}

bool MapPolygon::contains(double x, double y) const {
  if (!bbox.contains(x, y)) return false;
  geos::Geom p = geos::point(x, y);
  return GEOSPreparedContains_r(geos::ctx(), prepared.get(), p.get()) == 1;
}

bool DrivableMap::in_layer(double x, double y, MapLayer layer) const {
  for (auto& p : polygons)
    if (p.layer == layer && p.contains(x, y)) return true;
  return false;
}

const std::vector<ObsObject>& Observation::at(int step) const {
  if (step < 0 || step >= num_steps()) throw Error("observation step " + std::to_string(step) + " out of range");
  return maps[step_to_map[step]];
}

void PdmPath::build(const std::vector<geom::Pose2>& discrete) {
  if (discrete.size() < 2) throw Error("path needs at least 2 states");
  states = discrete;
  std::vector<double> h(states.size());
  for (size_t i = 0; i < h.size(); ++i) h[i] = states[i].heading;
  np_unwrap(h);
  for (size_t i = 0; i < h.size(); ++i) states[i].heading = h[i];
  progress.assign(states.size(), 0.0);
  double run = 0.0;
  for (size_t i = 1; i < states.size(); ++i) {
    double dx = states[i].x - states[i - 1].x, dy = states[i].y - states[i - 1].y;
    run += std::sqrt(dx * dx + dy * dy);
    progress[i] = run;
  }
  std::vector<geom::Vec2> pts(states.size());
  for (size_t i = 0; i < pts.size(); ++i) pts[i] = {states[i].x, states[i].y};
  line = geos::linestring(pts);
}

geom::Pose2 PdmPath::interpolate(double s) const {
  s = std::clamp(s, 1e-5, length());
  size_t i = std::lower_bound(progress.begin(), progress.end(), s) - progress.begin();
  i = std::clamp<size_t>(i, 1, progress.size() - 1);
  size_t lo = i - 1;
  double xlo = progress[lo], xhi = progress[i];
  auto lerp = [&](double a, double b) { return ((b - a) / (xhi - xlo)) * (s - xlo) + a; };
  geom::Pose2 p{lerp(states[lo].x, states[i].x), lerp(states[lo].y, states[i].y),
                lerp(states[lo].heading, states[i].heading)};
  p.heading = geom::wrap_angle(p.heading);
  if (std::isnan(p.x)) p.x = 0;
  if (std::isnan(p.y)) p.y = 0;
  if (std::isnan(p.heading)) p.heading = 0;
  return p;
}

double PdmPath::distance(double x, double y) const {
  geos::Geom p = geos::point(x, y);
  return geos::distance(line.get(), p.get());
}

std::vector<geom::Pose2> discrete_path(const geom::Polyline& pl) {
  std::vector<geom::Pose2> out(pl.size());
  for (size_t i = 0; i < pl.size(); ++i) {
    out[i].x = pl[i].x;
    out[i].y = pl[i].y;
    if (i + 1 < pl.size())
      out[i].heading = std::atan2(pl[i + 1].y - pl[i].y, pl[i + 1].x - pl[i].x);
    else if (i > 0)
      out[i].heading = out[i - 1].heading;
  }
  return out;
}

EgoCoords ego_coords(double x, double y, double h) {
  const double d = scene::EgoVehicle::kRearAxleToCenter;
  EgoCoords e;
  double cx = x + d * std::cos(h), cy = y + d * std::sin(h);
  const double hl = scene::EgoVehicle::kHalfLength, hw = scene::EgoVehicle::kHalfWidth;
  const double lon[4] = {hl, -hl, -hl, hl}, lat[4] = {hw, hw, -hw, -hw};
  double hp = h + M_PI / 2.0;
  double ch = std::cos(h), sh = std::sin(h), chp = std::cos(hp), shp = std::sin(hp);
  for (int i = 0; i < 4; ++i) {
    e.c[i].x = cx + (lat[i] * chp + lon[i] * ch);
    e.c[i].y = cy + (lat[i] * shp + lon[i] * sh);
  }
  e.c[4] = {cx, cy};
  return e;
}

std::vector<geom::Vec2> box_corners(const geom::Pose2& c, double length, double width) {
  const double hl = length / 2.0, hw = width / 2.0;
  const double lon[4] = {hl, -hl, -hl, hl}, lat[4] = {hw, hw, -hw, -hw};
  double hp = c.heading + M_PI / 2.0;
  double ch = std::cos(c.heading), sh = std::sin(c.heading), chp = std::cos(hp), shp = std::sin(hp);
  std::vector<geom::Vec2> out(4);
  for (int i = 0; i < 4; ++i) {
    out[i].x = c.x + (lat[i] * chp + lon[i] * ch);
    out[i].y = c.y + (lat[i] * shp + lon[i] * sh);
  }
  return out;
}

namespace {
void add_poly(DrivableMap& m, const std::string& id, MapLayer layer, const geom::Ring& ring) {
  MapPolygon p;
  p.id = id;
  p.layer = layer;
  p.ring = ring;
  p.geom = geos::polygon(ring);
  p.prepared = geos::prepare(p.geom.get());
  p.bbox = geos::bbox_of(ring);
  m.polygons.push_back(std::move(p));
}

bool in_square(const geom::Ring& ring, const geos::BBox& sq, const GEOSGeometry* sq_geom) {
  if (ring.size() < 3) return false;
  if (!geos::bbox_of(ring).overlaps(sq)) return false;
  geos::Geom g = geos::polygon(ring);
  return geos::intersects(g.get(), sq_geom);
}

long long id_num(const std::string& s) {
  try {
    return std::stoll(s);
  } catch (...) {
    return 0;
  }
}
template <class T>
std::vector<const T*> sorted_by_id(const std::vector<T>& v) {
  std::vector<const T*> out;
  for (auto& x : v) out.push_back(&x);
  std::stable_sort(out.begin(), out.end(), [](const T* a, const T* b) { return id_num(a->id) < id_num(b->id); });
  return out;
}
}  // namespace

void build_drivable_map(const scene::Scene& sc, const geom::Vec2& c, DrivableMap& out) {
  out.polygons.clear();
  geos::BBox sq{c.x - kMapRadius, c.y - kMapRadius, c.x + kMapRadius, c.y + kMapRadius};
  geos::Geom sq_geom = geos::polygon({{sq.minx, sq.miny}, {sq.maxx, sq.miny}, {sq.maxx, sq.maxy}, {sq.minx, sq.maxy}});
  const auto& m = sc.map;
  auto rbs = sorted_by_id(m.roadblocks);
  auto rbcs = sorted_by_id(m.roadblock_connectors);
  std::vector<const scene::Roadblock*> rb_in;
  std::vector<const scene::RoadblockConnector*> rbc_in;
  for (auto* r : rbs)
    if (in_square(r->polygon, sq, sq_geom.get())) rb_in.push_back(r);
  for (auto* r : rbcs)
    if (in_square(r->polygon, sq, sq_geom.get())) rbc_in.push_back(r);
  for (auto* r : rb_in) add_poly(out, r->id, MapLayer::Roadblock, r->polygon);
  for (auto* r : rb_in) {
    std::vector<const scene::Lane*> lanes;
    for (auto& id : r->lane_ids)
      if (auto* l = m.find_lane(id)) lanes.push_back(l);
    std::stable_sort(lanes.begin(), lanes.end(), [](auto* a, auto* b) { return id_num(a->id) < id_num(b->id); });
    for (auto* l : lanes) add_poly(out, l->id, MapLayer::Lane, l->polygon);
  }
  for (auto* r : rbc_in) {
    std::vector<const scene::LaneConnector*> lcs;
    for (auto& id : r->lane_connector_ids)
      if (auto* l = m.find_connector(id)) lcs.push_back(l);
    std::stable_sort(lcs.begin(), lcs.end(), [](auto* a, auto* b) { return id_num(a->id) < id_num(b->id); });
    for (auto* l : lcs) add_poly(out, l->id, MapLayer::LaneConnector, l->polygon);
  }
  for (auto* a : sorted_by_id(m.intersections))
    if (in_square(a->polygon, sq, sq_geom.get())) add_poly(out, a->id, MapLayer::Intersection, a->polygon);
  for (auto* a : sorted_by_id(m.carparks))
    if (in_square(a->polygon, sq, sq_geom.get())) add_poly(out, a->id, MapLayer::Carpark, a->polygon);
}

namespace {
ObsObject make_obj(const std::string& token, scene::AgentType type, const geom::Pose2& center, double length,
                   double width) {
  ObsObject o;
  o.token = token;
  o.type = type;
  o.ring = box_corners(center, length, width);
  o.geom = geos::polygon(o.ring);
  o.bbox = geos::bbox_of(o.ring);
  o.centroid = geos::centroid(o.geom.get());
  return o;
}

struct TrackSample {
  double t, x, y, h, vx, vy;
};

TrafficObject traffic_object(const std::string& tok, const scene::Agent& a, const geom::Pose2& c, double vx, double vy) {
  TrafficObject o;
  o.token = tok;
  o.type = a.type;
  o.center = c;
  o.length = a.box.length;
  o.width = a.box.width;
  const bool agent = !scene::is_static_type(a.type);
  o.vx = agent ? vx : 0.0;
  o.vy = agent ? vy : 0.0;
  return o;
}

// An agent's 2 Hz samples (headings unwrapped, as np.unwrap) and its first appearance.
struct Track {
  const scene::Agent* first = nullptr;
  std::vector<TrackSample> s;
};

// The tracks of the scene's 2 Hz frames up to `horizon`, in order of first appearance.
std::vector<std::pair<std::string, Track>> tracks_of(const scene::Scene& sc, double horizon) {
  std::vector<std::pair<std::string, Track>> tracks;
  std::unordered_map<std::string, size_t> index;
  const double res = 0.5;
  const int n_frames = static_cast<int>(horizon / res) + 1;
  for (int j = 0; j < n_frames; ++j) {
    const double t = static_cast<double>(j) * res;
    const scene::AgentFrame* fr = nullptr;
    for (auto& f : sc.agent_frames)
      if (std::fabs(f.t_s - t) < 1e-6) fr = &f;
    if (!fr) continue;
    for (auto& a : fr->agents) {
      const bool agent = !scene::is_static_type(a.type);
      TrackSample ts{t, a.box.center.x, a.box.center.y, a.box.center.heading, agent ? a.vx : 0.0, agent ? a.vy : 0.0};
      auto it = index.find(a.token);
      if (it == index.end()) {
        index.emplace(a.token, tracks.size());
        Track tr;
        tr.first = &a;
        tr.s.push_back(ts);
        tracks.emplace_back(a.token, std::move(tr));
      } else {
        tracks[it->second].second.s.push_back(ts);
      }
    }
  }
  for (auto& [tok, tr] : tracks) {
    std::vector<double> h(tr.s.size());
    for (size_t i = 0; i < h.size(); ++i) h[i] = tr.s[i].h;
    np_unwrap(h);
    for (size_t i = 0; i < h.size(); ++i) tr.s[i].h = h[i];
  }
  return tracks;
}
}  // namespace

TrafficFrames gt_traffic_frames(const scene::Scene& sc, int num_steps) {
  TrafficFrames frames(num_steps);
  if (sc.agent_rate_hz >= 9.99) {
    // Already the 10 Hz grid: frame k is step k.
    for (auto& f : sc.agent_frames) {
      int k = static_cast<int>(std::lround(f.t_s * 10.0));
      if (k < 0 || k >= num_steps) continue;
      for (auto& a : f.agents) frames[k].push_back(traffic_object(a.token, a, a.box.center, a.vx, a.vy));
    }
    return frames;
  }
  // 2 Hz frames -> linear 10 Hz interpolation (MetricCacheProcessor._interpolate_gt_observation).
  const auto tracks = tracks_of(sc, (num_steps - 1) * 0.1);
  for (int k = 0; k < num_steps; ++k) {
    const double t = static_cast<double>(k) * 0.1;
    for (auto& [tok, tr] : tracks) {
      const scene::Agent& a0 = *tr.first;
      const double t0 = tr.s.front().t, t1 = tr.s.back().t;
      if (t0 == t1) {  // QUIRK (spec §1.2): a single-frame track is held at every step
        frames[k].push_back(traffic_object(tok, a0, a0.box.center, a0.vx, a0.vy));
        continue;
      }
      if (!(t0 <= t && t <= t1)) continue;
      size_t i = 1;
      while (i < tr.s.size() - 1 && tr.s[i].t < t) ++i;
      const TrackSample &lo = tr.s[i - 1], &hi = tr.s[i];
      auto lerp = [&](double a, double b) { return ((b - a) / (hi.t - lo.t)) * (t - lo.t) + a; };
      geom::Pose2 c{lerp(lo.x, hi.x), lerp(lo.y, hi.y), geom::wrap_angle(lerp(lo.h, hi.h))};
      frames[k].push_back(traffic_object(tok, a0, c, lerp(lo.vx, hi.vx), lerp(lo.vy, hi.vy)));
    }
  }
  return frames;
}

Observation observation_from_frames(const TrafficFrames& frames) {
  Observation obs;
  const int n = static_cast<int>(frames.size());
  obs.maps.resize(n);
  obs.step_to_map.resize(n);
  for (int k = 0; k < n; ++k) {
    obs.step_to_map[k] = k;
    for (auto& o : frames[k]) {
      obs.maps[k].push_back(make_obj(o.token, o.type, o.center, o.length, o.width));
      if (obs.unique.count(o.token)) continue;  // unique objects: first appearance
      UniqueObject u;
      u.type = o.type;
      u.is_agent = !scene::is_static_type(o.type);
      u.speed = u.is_agent ? std::hypot(o.vx, o.vy) : 0.0;
      u.heading = o.center.heading;
      obs.unique[o.token] = u;
    }
  }
  return obs;
}

Observation build_gt_observation(const scene::Scene& sc, int num_steps) {
  return observation_from_frames(gt_traffic_frames(sc, num_steps));
}

}  // namespace prix::eval
