#include "prix/eval/pdm_closed.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <queue>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include "prix/core/error.h"
#include "prix/eval/scorer.h"

namespace prix::eval {
namespace {
using scene::Scene;


long long id_num(const std::string& s) {
  try {
    return std::stoll(s);
  } catch (...) {
    return 0;
  }
}

// Graph view of the map used by route correction and the lane search.
struct Graph {
  const scene::Map& m;
  explicit Graph(const scene::Map& map) : m(map) {}
  bool is_block(const std::string& id) const { return m.find_roadblock(id) || m.find_roadblock_connector(id); }
  const geom::Ring* block_polygon(const std::string& id) const {
    if (auto* r = m.find_roadblock(id)) return &r->polygon;
    if (auto* r = m.find_roadblock_connector(id)) return &r->polygon;
    return nullptr;
  }
  std::vector<std::string> interior(const std::string& id) const {
    std::vector<std::string> v;
    if (auto* r = m.find_roadblock(id)) v = r->lane_ids;
    if (auto* r = m.find_roadblock_connector(id)) v = r->lane_connector_ids;
    std::stable_sort(v.begin(), v.end(), [](auto& a, auto& b) { return id_num(a) < id_num(b); });
    return v;
  }
  std::vector<std::string> outgoing_blocks(const std::string& id) const {
    std::vector<std::string> v;
    if (m.find_roadblock(id)) {
      for (auto& c : m.roadblock_connectors)
        if (c.from_roadblock_id == id) v.push_back(c.id);
    } else if (auto* c = m.find_roadblock_connector(id)) {
      v.push_back(c->to_roadblock_id);
    }
    std::stable_sort(v.begin(), v.end(), [](auto& a, auto& b) { return id_num(a) < id_num(b); });
    return v;
  }
  std::vector<std::string> incoming_blocks(const std::string& id) const {
    std::vector<std::string> v;
    if (m.find_roadblock(id)) {
      for (auto& c : m.roadblock_connectors)
        if (c.to_roadblock_id == id) v.push_back(c.id);
    } else if (auto* c = m.find_roadblock_connector(id)) {
      v.push_back(c->from_roadblock_id);
    }
    std::stable_sort(v.begin(), v.end(), [](auto& a, auto& b) { return id_num(a) < id_num(b); });
    return v;
  }
  const geom::Polyline* lane_centerline(const std::string& id) const {
    if (auto* l = m.find_lane(id)) return &l->centerline;
    if (auto* c = m.find_connector(id)) return &c->centerline;
    return nullptr;
  }
  const geom::Ring* lane_polygon(const std::string& id) const {
    if (auto* l = m.find_lane(id)) return &l->polygon;
    if (auto* c = m.find_connector(id)) return &c->polygon;
    return nullptr;
  }
  std::string lane_block(const std::string& id) const {
    if (auto* l = m.find_lane(id)) return l->roadblock_id;
    if (auto* c = m.find_connector(id)) return c->roadblock_connector_id;
    return "";
  }
  std::optional<double> lane_speed(const std::string& id) const {
    if (auto* l = m.find_lane(id)) return l->speed_limit_mps;
    if (auto* c = m.find_connector(id)) return c->speed_limit_mps;
    return std::nullopt;
  }
  std::vector<std::string> lane_outgoing(const std::string& id) const {
    std::vector<std::string> v;
    if (m.find_lane(id)) {
      for (auto& c : m.lane_connectors)
        if (c.from_lane_id == id) v.push_back(c.id);
    } else if (auto* c = m.find_connector(id)) {
      v.push_back(c->to_lane_id);
    }
    std::stable_sort(v.begin(), v.end(), [](auto& a, auto& b) { return id_num(a) < id_num(b); });
    return v;
  }
};

// BFS over roadblocks (forward: outgoing, backward: incoming). Returns path start..target.
bool bfs_blocks(const Graph& g, const std::string& start, const std::vector<std::string>& targets, bool forward,
                int max_depth, std::vector<std::string>& path) {
  std::set<std::string> tset(targets.begin(), targets.end());
  std::deque<std::pair<std::string, int>> q;
  std::unordered_map<std::string, std::string> parent;
  std::unordered_set<std::string> seen{start};
  q.push_back({start, 0});
  while (!q.empty()) {
    auto [cur, depth] = q.front();
    q.pop_front();
    if (cur != start && tset.count(cur)) {
      path.clear();
      for (std::string x = cur;; x = parent[x]) {
        path.push_back(x);
        if (x == start) break;
      }
      std::reverse(path.begin(), path.end());
      if (!forward) std::reverse(path.begin(), path.end());
      return true;
    }
    if (depth >= max_depth) continue;
    for (auto& n : forward ? g.outgoing_blocks(cur) : g.incoming_blocks(cur)) {
      if (seen.count(n)) continue;
      seen.insert(n);
      parent[n] = cur;
      q.push_back({n, depth + 1});
    }
  }
  return false;
}

double nearest_vertex(const geom::Polyline& pl, double x, double y, size_t& idx) {
  double best = std::numeric_limits<double>::infinity();
  idx = 0;
  for (size_t i = 0; i < pl.size(); ++i) {
    double dx = pl[i].x - x, dy = pl[i].y - y;
    double d = std::sqrt(dx * dx + dy * dy);
    if (d < best) {
      best = d;
      idx = i;
    }
  }
  return best;
}
}  // namespace

namespace {
// The roadblocks and connectors whose polygons meet a 2 m box around the rear axle (in id order),
// else the nearest of each kind.
std::vector<std::string> current_block_candidates(const Scene& sc) {
  std::vector<std::string> cands;
  const auto& ego = sc.current().rear_axle;
  // Current roadblock candidates within a 1 m box of the rear axle.
  geos::Geom box = geos::polygon({{ego.x - 1, ego.y - 1}, {ego.x + 1, ego.y - 1}, {ego.x + 1, ego.y + 1}, {ego.x - 1, ego.y + 1}});
  auto consider = [&](const std::string& id, const geom::Ring& poly) {
    if (poly.size() < 3) return;
    geos::Geom p = geos::polygon(poly);
    if (geos::intersects(p.get(), box.get())) cands.push_back(id);
  };
  std::vector<const scene::Roadblock*> rbs;
  for (auto& r : sc.map.roadblocks) rbs.push_back(&r);
  std::stable_sort(rbs.begin(), rbs.end(), [](auto* a, auto* b) { return id_num(a->id) < id_num(b->id); });
  std::vector<const scene::RoadblockConnector*> rbcs;
  for (auto& r : sc.map.roadblock_connectors) rbcs.push_back(&r);
  std::stable_sort(rbcs.begin(), rbcs.end(), [](auto* a, auto* b) { return id_num(a->id) < id_num(b->id); });
  for (auto* r : rbs) consider(r->id, r->polygon);
  for (auto* r : rbcs) consider(r->id, r->polygon);
  if (cands.empty()) {
    geos::Geom pt = geos::point(ego.x, ego.y);
    auto nearest = [&](auto& list) {
      double best = std::numeric_limits<double>::infinity();
      std::string id;
      for (auto* r : list) {
        if (r->polygon.size() < 3) continue;
        geos::Geom p = geos::polygon(r->polygon);
        double d = geos::distance(p.get(), pt.get());
        if (d < best) {
          best = d;
          id = r->id;
        }
      }
      if (!id.empty()) cands.push_back(id);
    };
    nearest(rbs);
    nearest(rbcs);
  }
  return cands;
}

// The start block: on the route where a lane of a candidate runs within 3 m and 45 degrees of the
// ego (the nearest such), else off the route likewise, else the candidate with the nearest lane;
// `start_cands` the set it was chosen from.
std::string start_block(const Graph& g, const Scene& sc, const std::vector<std::string>& cands,
                        const std::unordered_set<std::string>& route_set, std::vector<std::string>& start_cands) {
  const auto& ego = sc.current().rear_axle;
  std::vector<std::string> on_route, off_route, all_c;
  std::vector<double> on_d, off_d, rb_d;
  for (auto& id : cands) {
    double lane_disp = std::numeric_limits<double>::infinity();
    for (auto& lid : g.interior(id)) {
      const auto* cl = g.lane_centerline(lid);
      if (!cl || cl->empty()) continue;
      auto dp = discrete_path(*cl);
      size_t idx;
      double d = nearest_vertex(*cl, ego.x, ego.y, idx);
      double he = std::fabs(geom::wrap_angle(dp[idx].heading - ego.heading));
      if (d < lane_disp) lane_disp = d;
      if (he < M_PI / 4.0 && d < 3.0) {
        if (route_set.count(id)) {
          on_route.push_back(id);
          on_d.push_back(d);
        } else {
          off_route.push_back(id);
          off_d.push_back(d);
        }
      }
    }
    rb_d.push_back(lane_disp);
  }
  auto argmin = [](const std::vector<double>& v) { return std::min_element(v.begin(), v.end()) - v.begin(); };
  std::string start;
  if (!on_route.empty()) {
    start = on_route[argmin(on_d)];
    start_cands = on_route;
  } else if (!off_route.empty()) {
    start = off_route[argmin(off_d)];
    start_cands = off_route;
  } else if (!cands.empty()) {
    start = cands[argmin(rb_d)];
    start_cands = cands;
  }
  return start;
}

// Fix 1: an off-route start joins the route (a path from it to the route's first block, or the
// route re-entered from it within its first three blocks).
void join_start(const Graph& g, const std::string& start, const std::vector<std::string>& start_cands,
                const std::unordered_set<std::string>& route_set, std::vector<std::string>& route) {
  if (!start.empty() && !route_set.count(start)) {
    std::vector<std::string> path;
    if (bfs_blocks(g, route.front(), start_cands, false, 15, path)) {
      // path runs candidate .. route[0]; prepend all but the last
      route.insert(route.begin(), path.begin(), path.end() - 1);
    } else {
      std::vector<std::string> first3(route.begin(), route.begin() + std::min<size_t>(3, route.size()));
      if (bfs_blocks(g, start, first3, true, 30, path)) {
        size_t end_idx = std::find(route.begin(), route.end(), path.back()) - route.begin();
        std::vector<std::string> rest(route.begin() + end_idx + 1, route.end());
        route = path;
        route.insert(route.end(), rest.begin(), rest.end());
      }
    }
  }
}

// Fix 2: consecutive blocks that do not connect are linked by the shortest path between them.
void link_gaps(const Graph& g, std::vector<std::string>& route) {
  std::vector<std::pair<size_t, std::vector<std::string>>> add;
  for (size_t i = 0; i + 1 < route.size(); ++i) {
    auto inc = g.incoming_blocks(route[i + 1]);
    if (std::find(inc.begin(), inc.end(), route[i]) != inc.end()) continue;
    std::vector<std::string> path;
    if (bfs_blocks(g, route[i], {route[i + 1]}, true, 30, path) && path.size() >= 3)
      add.push_back({i, std::vector<std::string>(path.begin() + 1, path.end() - 1)});
  }
  size_t offset = 1;
  for (auto& [i, p] : add) {
    route.insert(route.begin() + i + offset, p.begin(), p.end());
    offset += p.size();
  }
}

// Fix 3: cut loops at the first roadblock connector overlapping an earlier one by > 1 m^2.
void cut_loops(const Graph& g, const Scene& sc, std::vector<std::string>& route) {
  std::vector<geos::Geom> seen;
  for (size_t i = 0; i < route.size(); ++i) {
    if (!sc.map.find_roadblock_connector(route[i])) continue;
    const auto* poly = g.block_polygon(route[i]);
    if (!poly || poly->size() < 3) continue;
    geos::Geom p = geos::polygon(*poly);
    bool loop = false;
    for (auto& s : seen) {
      geos::Geom in = geos::intersection(p.get(), s.get());
      if (in && geos::area(in.get()) > 1.0) {
        loop = true;
        break;
      }
    }
    if (loop) {
      route.resize(i);
      break;
    }
    seen.push_back(std::move(p));
  }
}
}  // namespace

std::vector<std::string> correct_route(const Scene& sc) {
  Graph g(sc.map);
  // load_route_dicts: dedupe keeping order, keep only known blocks
  std::vector<std::string> route;
  {
    std::unordered_set<std::string> seen;
    for (auto& id : sc.route_roadblock_ids)
      if (!seen.count(id) && g.is_block(id)) {
        seen.insert(id);
        route.push_back(id);
      }
  }
  if (route.empty()) throw Error("route has no known roadblocks");
  const std::vector<std::string> cands = current_block_candidates(sc);
  const std::unordered_set<std::string> route_set(route.begin(), route.end());
  std::vector<std::string> start_cands;
  const std::string start = start_block(g, sc, cands, route_set, start_cands);
  join_start(g, start, start_cands, route_set, route);
  link_gaps(g, route);
  cut_loops(g, sc, route);
  std::vector<std::string> out;
  std::unordered_set<std::string> seen;
  for (auto& id : route)
    if (!seen.count(id)) {
      seen.insert(id);
      out.push_back(id);
    }
  return out;
}

namespace {
// An object PDM-Closed forecasts: its agent, distance to the ego's centre, and constant velocity
// along its heading (reversed when it drives backwards).
struct ForecastItem {
  const scene::Agent* a;
  double dist;
  double dx, dy;
};

// The agents at t = 0 within 100 m of the ego (their unique-object facts into `obs`), by kind,
// each kind cut to PDM's nearest 50 statics / 50 vehicles / 25 pedestrians / 10 bicycles; the
// dynamic ones (vehicles, pedestrians, bicycles in that order) into `dyn`.
void forecast_items(const Scene& sc, const EgoCoords& ec, Observation& obs, std::vector<ForecastItem>& statics,
                    std::vector<ForecastItem>& dyn) {
  std::vector<ForecastItem> veh, ped, bic;
  if (const auto* f0 = sc.agents_at(0.0))
    for (auto& a : f0->agents) {
      double ddx = ec.c[4].x - a.box.center.x, ddy = ec.c[4].y - a.box.center.y;
      if (std::hypot(ddx, ddy) > 100.0) continue;
      double cdx = a.box.center.x - ec.c[4].x, cdy = a.box.center.y - ec.c[4].y;
      ForecastItem it{&a, std::sqrt(cdx * cdx + cdy * cdy), 0, 0};
      UniqueObject u;
      u.type = a.type;
      u.is_agent = !scene::is_static_type(a.type);
      u.speed = u.is_agent ? std::hypot(a.vx, a.vy) : 0.0;
      u.heading = a.box.center.heading;
      obs.unique[a.token] = u;
      if (!u.is_agent) {
        statics.push_back(it);
        continue;
      }
      double vang = std::atan2(a.vy, a.vx);
      bool fwd = std::fabs(geom::wrap_angle(a.box.center.heading - vang)) < M_PI / 2.0;
      double th = fwd ? a.box.center.heading : geom::wrap_angle(a.box.center.heading + M_PI);
      double mag = std::hypot(a.vx, a.vy);
      it.dx = std::cos(th) * mag;
      it.dy = std::sin(th) * mag;
      if (a.type == scene::AgentType::Vehicle) veh.push_back(it);
      else if (a.type == scene::AgentType::Pedestrian) ped.push_back(it);
      else bic.push_back(it);
    }
  auto nearest = [](std::vector<ForecastItem>& v, size_t k) {
    std::stable_sort(v.begin(), v.end(), [](const ForecastItem& a, const ForecastItem& b) { return a.dist < b.dist; });
    if (v.size() > k) v.resize(k);
  };
  nearest(statics, 50);
  nearest(veh, 50);
  nearest(ped, 25);
  nearest(bic, 10);
  dyn = veh;
  dyn.insert(dyn.end(), ped.begin(), ped.end());
  dyn.insert(dyn.end(), bic.begin(), bic.end());
}

// Forecast observation of PDM-Closed (PDMObservation.update), 26 maps at steps 0, 2, ..., 50.
Observation forecast_observation(const Scene& sc, const std::unordered_map<std::string, const geom::Ring*>& route_lanes,
                                 const std::vector<std::string>& route_lane_order, const SimState& ego) {
  Observation obs;
  EgoCoords ec = ego_coords(ego.x, ego.y, ego.heading);
  std::vector<ForecastItem> statics, dyn;
  forecast_items(sc, ec, obs, statics, dyn);
  // Red lights on the corrected route.
  std::vector<std::pair<std::string, const geom::Ring*>> reds;
  if (!sc.traffic_lights.empty()) {
    size_t fi = std::min<size_t>(sc.current_index, sc.traffic_lights.size() - 1);
    for (auto& tl : sc.traffic_lights[fi]) {
      if (!tl.red) continue;
      auto it = route_lanes.find(tl.lane_connector_id);
      if (it != route_lanes.end()) reds.push_back({"red_light_" + tl.lane_connector_id, it->second});
    }
  }
  for (int sample = 0; sample <= 50; sample += 2) {
    double dt = static_cast<double>(sample) * 0.1;
    std::vector<ObsObject> m;
    auto push = [&](const std::string& tok, scene::AgentType type, std::vector<geom::Vec2> ring, bool red) {
      ObsObject o;
      o.token = tok;
      o.type = type;
      o.red_light = red;
      o.ring = std::move(ring);
      o.geom = geos::polygon(o.ring);
      o.bbox = geos::bbox_of(o.ring);
      o.centroid = geos::centroid(o.geom.get());
      m.push_back(std::move(o));
    };
    for (auto& s : statics) push(s.a->token, s.a->type, box_corners(s.a->box.center, s.a->box.length, s.a->box.width), false);
    for (auto& d : dyn) {
      auto c = box_corners(d.a->box.center, d.a->box.length, d.a->box.width);
      for (auto& p : c) {
        p.x = p.x + dt * d.dx;
        p.y = p.y + dt * d.dy;
      }
      push(d.a->token, d.a->type, c, false);
    }
    for (auto& r : reds) push(r.first, scene::AgentType::GenericObject, *r.second, true);
    obs.maps.push_back(std::move(m));
  }
  for (int i = 0; i < 52; ++i) obs.step_to_map.push_back(i / 2);
  // Objects overlapping the ego footprint at t = 0 are ignored from then on.
  geos::Geom ego_poly = geos::polygon({ec.c[0], ec.c[1], ec.c[2], ec.c[3]});
  for (auto& o : obs.maps[0]) {
    if (!geos::intersects(o.geom.get(), ego_poly.get())) continue;
    if (o.red_light && !geos::within(ego_poly.get(), o.geom.get())) continue;
    obs.collided_track_ids.push_back(o.token);
  }
  return obs;
}

struct LateralPath {
  PdmPath path;
  geos::Geom corridor;
};

// ---- route utilities ----
// Interior lanes of the corrected route, in route order, with their polygons.
struct RouteLanes {
  std::unordered_map<std::string, const geom::Ring*> polygons;
  std::vector<std::string> ids;
};
RouteLanes route_lanes_of(const Graph& g, const std::vector<std::string>& corrected) {
  RouteLanes r;
  for (auto& b : corrected)
    for (auto& l : g.interior(b))
      if (!r.polygons.count(l))
        if (const auto* p = g.lane_polygon(l)) {
          r.polygons[l] = p;
          r.ids.push_back(l);
        }
  return r;
}

// Starting lane: the on-route lane under the rear axle whose nearest baseline heading is closest
// to the ego's; else the route lane containing the centre, or the nearest to the footprint.
std::string starting_lane(const Graph& g, const DrivableMap& drivable, const RouteLanes& route, const SimState& ego) {
  const EgoCoords ec = ego_coords(ego.x, ego.y, ego.heading);
  std::unordered_set<std::string> on_route(route.ids.begin(), route.ids.end());
  std::string start;
  geos::Geom pt = geos::point(ego.x, ego.y);
  double best = std::numeric_limits<double>::infinity();
  for (auto& p : drivable.polygons) {
    if (!on_route.count(p.id)) continue;
    if (!geos::intersects(p.geom.get(), pt.get())) continue;
    const auto* cl = g.lane_centerline(p.id);
    if (!cl || cl->empty()) continue;
    auto dp = discrete_path(*cl);
    size_t idx;
    nearest_vertex(*cl, ego.x, ego.y, idx);
    double he = std::fabs(geom::wrap_angle(dp[idx].heading - ego.heading));
    if (he < best) {
      best = he;
      start = p.id;
    }
  }
  if (!start.empty()) return start;
  double closest = std::numeric_limits<double>::infinity();
  geos::Geom fp = geos::polygon({ec.c[0], ec.c[1], ec.c[2], ec.c[3]});
  geos::Geom cpt = geos::point(ec.c[4].x, ec.c[4].y);
  for (auto& id : route.ids) {
    geos::Geom lp = geos::polygon(*route.polygons.at(id));
    if (GEOSContains_r(geos::ctx(), lp.get(), cpt.get()) == 1) return id;
    double d = geos::distance(lp.get(), fp.get());
    if (d < closest) {
      closest = d;
      start = id;
    }
  }
  if (start.empty()) throw Error("PDM-Closed: no on-route starting lane");
  return start;
}

// ---- lane graph search ----
// Dijkstra over on-route lanes from the starting lane to a lane of the roadblock `search_depth`
// blocks ahead (else the deepest lane reached); the plan's baselines form the centreline.
std::vector<geom::Pose2> dijkstra_centerline(const Graph& g, const std::string& start,
                                             const std::vector<std::string>& rids, const RouteLanes& route,
                                             const PdmClosedParams& P) {
  std::unordered_set<std::string> on_route(route.ids.begin(), route.ids.end());
  std::string start_block = g.lane_block(start);
  size_t si = std::find(rids.begin(), rids.end(), start_block) - rids.begin();
  if (si >= rids.size()) si = 0;
  size_t ei = std::min(rids.size(), si + P.search_depth_roadblocks) - 1;
  std::string goal_block = rids[ei];
  auto lane_len = [&](const std::string& id) {
    const auto* cl = g.lane_centerline(id);
    double L = 0;
    for (size_t i = 1; i < cl->size(); ++i) {
      double dx = (*cl)[i].x - (*cl)[i - 1].x, dy = (*cl)[i].y - (*cl)[i - 1].y;
      L += std::sqrt(dx * dx + dy * dy);
    }
    return L;
  };
  std::unordered_map<std::string, double> dist;
  std::unordered_map<std::string, int> depth;
  std::unordered_map<std::string, std::string> parent;
  using QE = std::pair<double, std::string>;
  std::priority_queue<QE, std::vector<QE>, std::greater<QE>> pq;
  dist[start] = 1.0;
  depth[start] = 1;
  pq.push({1.0, start});
  std::string end;
  std::unordered_set<std::string> done;
  while (!pq.empty()) {
    auto [d, cur] = pq.top();
    pq.pop();
    if (done.count(cur)) continue;
    done.insert(cur);
    if (g.lane_block(cur) == goal_block) {
      end = cur;
      break;
    }
    for (auto& n : g.lane_outgoing(cur)) {
      if (!on_route.count(n)) continue;
      double nd = d + lane_len(n);
      if (!dist.count(n) || nd < dist[n]) {
        dist[n] = nd;
        depth[n] = depth[cur] + 1;
        parent[n] = cur;
        pq.push({nd, n});
      }
    }
  }
  if (end.empty()) {
    int maxd = -1;
    double bestd = 0;
    for (auto& id : done) {
      int dp = depth[id];
      if (dp > maxd || (dp == maxd && dist[id] < bestd)) {
        maxd = dp;
        bestd = dist[id];
        end = id;
      }
    }
  }
  std::vector<std::string> plan;
  for (std::string x = end;; x = parent[x]) {
    plan.push_back(x);
    if (x == start) break;
  }
  std::reverse(plan.begin(), plan.end());
  std::vector<geom::Pose2> centerline;
  for (auto& id : plan) {
    auto dp = discrete_path(*g.lane_centerline(id));
    centerline.insert(centerline.end(), dp.begin(), dp.end());
  }
  return centerline;
}

// ---- proposals ----
// The centreline shifted laterally by each offset (left positive).
std::vector<LateralPath> lateral_paths(const std::vector<geom::Pose2>& centerline, const PdmClosedParams& P) {
  std::vector<LateralPath> paths(P.lateral_offsets_m.size());
  for (size_t l = 0; l < paths.size(); ++l) {
    std::vector<geom::Pose2> dp = centerline;
    if (l > 0)
      for (auto& s : dp) {
        double th = s.heading + M_PI / 2.0;
        s.x = s.x + std::cos(th) * P.lateral_offsets_m[l];
        s.y = s.y + std::sin(th) * P.lateral_offsets_m[l];
      }
    paths[l].path.build(dp);
  }
  return paths;
}

// The 15 IDM proposals (3 lateral paths x 5 target speeds) rolled out along their paths against
// the forecast observation, the leading object re-read every other step.
class ProposalRollout {
 public:
  ProposalRollout(std::vector<LateralPath>& paths, const Observation& fobs, double speed_limit, const PdmClosedParams& P)
      : paths_(paths), fobs_(fobs), P_(P), collided_(fobs.collided_track_ids.begin(), fobs.collided_track_ids.end()) {
    for (double f : P.target_fractions) targets_.push_back(f * speed_limit);
    max_target_ = *std::max_element(targets_.begin(), targets_.end());
    const size_t n = paths.size() * targets_.size();
    idm_.assign(n, std::vector<Idm>(P.trajectory_steps + 1));
    lead_.assign(n, std::vector<Lead>(P.trajectory_steps + 1));
    se2_.assign(n, std::vector<geom::Pose2>(P.trajectory_steps + 1));
  }
  int proposals() const { return static_cast<int>(idm_.size()); }
  int lateral_of(int p) const { return p / static_cast<int>(targets_.size()); }
  std::vector<int> proposals_of(int lat) const {
    std::vector<int> v;
    for (size_t lon = 0; lon < targets_.size(); ++lon) v.push_back(lat * static_cast<int>(targets_.size()) + lon);
    return v;
  }
  void start(int lat, const SimState& ego) {
    double p0 = paths_[lat].path.project(ego.x, ego.y);
    geom::Pose2 s0 = paths_[lat].path.interpolate(p0);
    for (int p : proposals_of(lat)) {
      idm_[p][0] = {p0, ego.vx};
      se2_[p][0] = s0;
    }
  }
  void step(int lat, const std::vector<int>& props, int t) {
    if (t % 2 != 0) {
      for (int p : props) lead_[p][t] = lead_[p][t - 1];
    } else {
      update_leads(lat, props, t);
    }
    for (int p : props) idm_update(lat, p, t);
  }
  const std::vector<geom::Pose2>& poses(int p) const { return se2_[p]; }

 private:
  struct Idm {
    double x = 0, v = 0;
  };
  struct Lead {
    double x = 0, v = 0, lr = 0;
  };

  // The corridor ahead of the path (ego width, square caps), built once per path.
  const geos::Geom& corridor(int lat, const std::vector<int>& props) {
    LateralPath& lp = paths_[lat];
    if (lp.corridor) return lp.corridor;
    double a = idm_[props[0]][0].x;
    double b = a + std::fabs(max_target_) * P_.trajectory_steps * kDt;
    a = std::clamp(a, 0.0, lp.path.length());
    b = std::clamp(b, 0.0, lp.path.length());
    std::vector<geom::Vec2> pts;
    for (size_t i = 0; i < lp.path.states.size(); ++i)
      if (a <= lp.path.progress[i] && lp.path.progress[i] <= b) pts.push_back({lp.path.states[i].x, lp.path.states[i].y});
    geos::Geom line;
    if (pts.size() > 1) {
      line = geos::linestring(pts);
    } else {
      geom::Vec2 pa = geos::interpolate(lp.path.line.get(), a), pb = geos::interpolate(lp.path.line.get(), b);
      std::vector<geom::Vec2> sub{pa};
      for (size_t i = 0; i < lp.path.states.size(); ++i)
        if (a < lp.path.progress[i] && lp.path.progress[i] < b) sub.push_back({lp.path.states[i].x, lp.path.states[i].y});
      sub.push_back(pb);
      line = geos::linestring(sub);
    }
    lp.corridor = geos::buffer(line.get(), scene::EgoVehicle::kWidth / 2.0, GEOSBUF_CAP_SQUARE);
    return lp.corridor;
  }

  // Leading object per proposal: the nearest object in the corridor ahead of its progress
  // (distance from the ego footprint), else the path's end.
  void update_leads(int lat, const std::vector<int>& props, int t) {
    const LateralPath& lp = paths_[lat];
    const geos::Geom& corr = corridor(lat, props);
    std::vector<std::pair<const ObsObject*, double>> prog;
    for (auto& o : fobs_.at(t)) {
      if (!geos::intersects(o.geom.get(), corr.get())) continue;
      if (collided_.count(o.token)) continue;
      prog.push_back({&o, lp.path.project(o.centroid.x, o.centroid.y)});
    }
    Lead scratch;  // NB: carried from proposal to proposal, as the official code's buffer is
    for (int p : props) {
      double cur = idm_[p][t - 1].x;
      std::vector<std::pair<const ObsObject*, double>> ahead;
      for (auto& pr : prog)
        if (pr.second > cur) ahead.push_back(pr);
      if (!ahead.empty()) {
        const auto& s = se2_[p][t - 1];
        EgoCoords c = ego_coords(s.x, s.y, s.heading);
        geos::Geom ep = geos::polygon({c.c[0], c.c[1], c.c[2], c.c[3]});
        double best = std::numeric_limits<double>::infinity();
        const ObsObject* nearest = nullptr;
        for (auto& a : ahead) {
          double d = geos::distance(ep.get(), a.first->geom.get());
          if (d < best) {
            best = d;
            nearest = a.first;
          }
        }
        scratch.x = cur + best;
        if (!nearest->red_light) {
          const auto& u = fobs_.unique.at(nearest->token);
          if (u.is_agent) {
            double rel = geom::wrap_angle(u.heading - s.heading);
            scratch.v = std::cos(rel) * u.speed + (-std::sin(rel)) * 0.0;
          } else {
            scratch.v = 0.0;
          }
        }
      } else {
        scratch.x = lp.path.length();
        scratch.lr = scene::EgoVehicle::kLength / 2.0;
      }
      lead_[p][t] = scratch;
    }
  }

  // PDM's IDM policy (exponent 10), forward Euler along the path.
  void idm_update(int lat, int p, int t) {
    const int lon = p % static_cast<int>(targets_.size());
    const Idm& s = idm_[p][t - 1];
    const Lead& L = lead_[p][t];
    const double s0 = P_.idm_min_gap_m, T = P_.idm_headway_s, amax = P_.idm_accel_max, b = P_.idm_decel_max;
    double s_star = s0 + s.v * T + (s.v * (s.v - L.v)) / (2 * std::sqrt(amax * b));
    double s_alpha = std::max(L.x - s.x - L.lr, s0);
    double ratio = s_star / s_alpha;
    double vdot = amax * (1 - std::pow(s.v / targets_[lon], P_.idm_exponent) - ratio * ratio);
    vdot = std::clamp(vdot, -b, amax);
    idm_[p][t].x = s.x + kDt * s.v;
    idm_[p][t].v = s.v + kDt * vdot;
    se2_[p][t] = paths_[lat].path.interpolate(idm_[p][t].x);
  }

  std::vector<LateralPath>& paths_;
  const Observation& fobs_;
  const PdmClosedParams& P_;
  std::unordered_set<std::string> collided_;
  std::vector<double> targets_;
  double max_target_ = 0;
  std::vector<std::vector<Idm>> idm_;
  std::vector<std::vector<Lead>> lead_;
  std::vector<std::vector<geom::Pose2>> se2_;
};

// ---- scoring ----
// Simulates and scores every proposal over the proposal horizon; the best PDM score wins
// (first on ties).
int choose_proposal(const ProposalRollout& roll, const SimState& ego, const std::vector<geom::Pose2>& centerline,
                    const std::vector<std::string>& route_lane_ids, const Observation& fobs, const DrivableMap& drivable,
                    ScorerVersion version, const PdmClosedParams& P) {
  PdmPath centre;
  centre.build(centerline);
  ScoringContext ctx;
  ctx.observation = &fobs;
  ctx.centerline = &centre;
  ctx.route_lane_ids = &route_lane_ids;
  ctx.drivable = &drivable;
  ctx.version = version;
  std::vector<MetricRow> rows;
  for (int p = 0; p < roll.proposals(); ++p) {
    std::vector<geom::Pose2> ref(roll.poses(p).begin(), roll.poses(p).begin() + P.proposal_steps + 1);
    States st = simulate(ego, ref);
    rows.push_back(score_proposal(st, ctx));
  }
  aggregate_batch(rows, version);
  int best = 0;
  for (int p = 1; p < roll.proposals(); ++p)
    if (rows[p].pdm_score > rows[best].pdm_score) best = p;
  return best;
}
}  // namespace

const PdmClosedParams& pdm_closed_params() {
  static const PdmClosedParams p;
  return p;
}

PdmClosedResult run_pdm_closed(const Scene& sc, const DrivableMap& drivable, ScorerVersion version) {
  const PdmClosedParams& P = pdm_closed_params();
  Graph g(sc.map);
  PdmClosedResult res;
  res.corrected_route_roadblock_ids = correct_route(sc);
  const RouteLanes route = route_lanes_of(g, res.corrected_route_roadblock_ids);
  res.route_lane_ids = route.ids;
  const SimState ego = initial_sim_state(sc.current());
  res.starting_lane_id = starting_lane(g, drivable, route, ego);
  res.speed_limit_mps = g.lane_speed(res.starting_lane_id).value_or(P.default_speed_limit_mps);
  res.centerline = dijkstra_centerline(g, res.starting_lane_id, res.corrected_route_roadblock_ids, route, P);

  std::vector<LateralPath> paths = lateral_paths(res.centerline, P);
  Observation fobs = forecast_observation(sc, route.polygons, res.route_lane_ids, ego);
  ProposalRollout roll(paths, fobs, res.speed_limit_mps, P);
  for (int lat = 0; lat < static_cast<int>(paths.size()); ++lat) {
    roll.start(lat, ego);
    const auto props = roll.proposals_of(lat);
    for (int t = 1; t <= P.proposal_steps; ++t) roll.step(lat, props, t);
  }
  const int best = choose_proposal(roll, ego, res.centerline, res.route_lane_ids, fobs, drivable, version, P);
  res.chosen_proposal = best;
  // The chosen proposal continues to the 5 s trajectory horizon.
  for (int t = P.proposal_steps + 1; t <= P.trajectory_steps; ++t) roll.step(roll.lateral_of(best), {best}, t);
  for (int t = 0; t <= P.trajectory_steps; ++t) {
    TimedPose tp;
    tp.time_us = sc.current().time_us + static_cast<int64_t>(t) * 100000;
    tp.x = roll.poses(best)[t].x;
    tp.y = roll.poses(best)[t].y;
    tp.heading = roll.poses(best)[t].heading;
    res.trajectory.push_back(tp);
  }
  return res;
}

}  // namespace prix::eval
