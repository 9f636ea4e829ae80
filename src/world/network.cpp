#include "prix/world/network.h"

#include <algorithm>
#include <cmath>

#include "prix/core/error.h"
#include "prix/geom/polygon.h"
#include "prix/geom/se2.h"

namespace prix::world {

using geom::OrientedBox;
using geom::Polyline;
using geom::Ring;
using geom::Pose2;
using geom::Vec2;

size_t Rng::pick(const std::vector<double>& w) {
  double tot = 0;
  for (double x : w) tot += x;
  double r = u() * tot;
  for (size_t i = 0; i < w.size(); ++i) {
    if (r < w[i]) return i;
    r -= w[i];
  }
  return w.size() - 1;
}

uint64_t mix_seed(uint64_t a, uint64_t b) {
  Rng r(a ^ (b * 0xD1B54A32D192ED03ull + 0x8CB92BA72F3D8DD7ull));
  r.next();
  return r.next();
}

Polyline make_reference(const Pose2& start, const std::vector<std::pair<double, double>>& pieces, double ramp_m,
                        double step) {
  // Curvature as a function of s: piecewise constant with linear ramps at the joints.
  std::vector<double> s_end, k;
  double acc = 0;
  for (auto& [len, kap] : pieces) acc += len, s_end.push_back(acc), k.push_back(kap);
  auto kappa = [&](double s) {
    size_t i = 0;
    while (i + 1 < s_end.size() && s > s_end[i]) ++i;
    double kv = k[i];
    if (i > 0 && s - s_end[i - 1] < ramp_m / 2) {
      double t = 0.5 + (s - s_end[i - 1]) / ramp_m;
      kv = k[i - 1] + (k[i] - k[i - 1]) * t;
    } else if (i + 1 < s_end.size() && s_end[i] - s < ramp_m / 2) {
      double t = 0.5 - (s_end[i] - s) / ramp_m;
      kv = k[i] + (k[i + 1] - k[i]) * t;
    }
    return kv;
  };
  Polyline out{{start.x, start.y}};
  double x = start.x, y = start.y, h = start.heading;
  const int n = (int)std::ceil(acc / step);
  const int sub = 4;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < sub; ++j) {
      const double s = (i + (j + 0.5) / sub) * step, ds = step / sub;
      const double hm = h + 0.5 * kappa(s) * ds;
      x += std::cos(hm) * ds, y += std::sin(hm) * ds;
      h += kappa(s) * ds;
    }
    out.push_back({x, y});
  }
  return out;
}

namespace {
Polyline join_ring(const Polyline& a, const Polyline& b_rev_of) {
  Polyline r = a;
  for (auto it = b_rev_of.rbegin(); it != b_rev_of.rend(); ++it) r.push_back(*it);
  return r;
}
// Point at arc length s along ref with lateral offset d (> 0 left).
Pose2 frame_at(const Polyline& ref, double s) { return geom::interpolate_pose(ref, s); }
Vec2 at(const Polyline& ref, double s, double d) {
  Pose2 p = frame_at(ref, s);
  return {p.x - d * std::sin(p.heading), p.y + d * std::cos(p.heading)};
}
Polyline sub_offset(const Polyline& ref, double s0, double s1, double d, double step = 1.0) {
  Polyline out;
  const int n = std::max(1, (int)std::ceil((s1 - s0) / step));
  for (int i = 0; i <= n; ++i) out.push_back(at(ref, s0 + (s1 - s0) * i / n, d));
  return out;
}
Ring strip(const Polyline& ref, double s0, double s1, double d0, double d1) {
  return join_ring(sub_offset(ref, s0, s1, d0, 2.0), sub_offset(ref, s0, s1, d1, 2.0));
}

const uint8_t kBuildingColours[][3] = {{196, 180, 150}, {160, 160, 165}, {150, 90, 70},  {220, 215, 205},
                                       {120, 140, 160}, {180, 150, 120}, {110, 110, 115}, {200, 190, 170}};

void add_roadside(Net& net, const Polyline& ref, double side_offset, int side, double s_from, Rng& rng) {
  // side = +1 left, -1 right of ref. Buildings or trees, plus street lamps.
  const double L = geom::length(ref);
  const bool trees = rng.p(0.3);
  double s = s_from + rng.u(0, 6);
  while (s < L - 5) {
    if (trees) {
      const double off = side * (side_offset + rng.u(1.0, 3.0));
      Vec2 p = at(ref, s, off);
      Solid trunk;
      trunk.box = {{p.x, p.y, 0}, 0.35, 0.35};
      trunk.z0 = 0, trunk.z1 = 2.6;
      trunk.rgb[0] = 90, trunk.rgb[1] = 65, trunk.rgb[2] = 45;
      net.solids.push_back(trunk);
      Solid crown;
      const double r = rng.u(2.2, 3.6);
      crown.box = {{p.x, p.y, rng.u(0, 1.5)}, r, r};
      crown.z0 = 2.2, crown.z1 = 2.2 + rng.u(2.5, 4.5);
      crown.rgb[0] = (uint8_t)rng.i(40, 80), crown.rgb[1] = (uint8_t)rng.i(100, 140), crown.rgb[2] = (uint8_t)rng.i(40, 70);
      crown.kind = 2;
      net.solids.push_back(crown);
      s += rng.u(6, 12);
    } else {
      const double len = rng.u(8, 28), depth = rng.u(8, 18);
      if (s + len > L) break;
      const double setback = rng.u(1.0, 5.0);
      const double off = side * (side_offset + setback + depth / 2);
      Pose2 f = frame_at(ref, s + len / 2);
      Vec2 c = at(ref, s + len / 2, off);
      Solid b;
      b.box = {{c.x, c.y, f.heading}, len, depth};
      b.z0 = 0, b.z1 = rng.p(0.2) ? rng.u(15, 35) : rng.u(4, 14);
      const auto& col = kBuildingColours[rng.i(0, 7)];
      b.rgb[0] = col[0], b.rgb[1] = col[1], b.rgb[2] = col[2];
      b.kind = 1;
      net.solids.push_back(b);
      s += len + rng.u(1, 10);
    }
  }
  // Street lamps on the walkway edge.
  for (double sl = s_from + rng.u(5, 20); sl < L - 5; sl += rng.u(25, 40)) {
    Vec2 p = at(ref, sl, side * (side_offset - 0.6));
    Solid pole;
    pole.box = {{p.x, p.y, 0}, 0.18, 0.18};
    pole.z0 = 0, pole.z1 = 7.0;
    pole.rgb[0] = pole.rgb[1] = pole.rgb[2] = 85;
    net.solids.push_back(pole);
    Solid head;
    Pose2 f = frame_at(ref, sl);
    Vec2 h = at(ref, sl, side * (side_offset - 1.6));
    head.box = {{h.x, h.y, f.heading}, 0.5, 2.0};
    head.z0 = 6.8, head.z1 = 7.05;
    head.rgb[0] = head.rgb[1] = head.rgb[2] = 70;
    head.kind = 3;
    net.solids.push_back(head);
  }
}
}  // namespace

constexpr double kShoulder = 0.5;

Road add_road(Net& net, const Polyline& ref_in, const RoadOpts& o, Rng& rng, bool roadside) {
  Road r;
  r.ref = ref_in;
  r.opts = o;
  const Polyline& ref = r.ref;
  const double w = o.lane_w;
  scene::Map& m = net.map;
  auto add_lanes = [&](int n, int dir, std::vector<std::string>& ids, std::string& rb_id) {
    if (n == 0) return;
    rb_id = net.new_id("rb");
    scene::Roadblock rb;
    rb.id = rb_id;
    for (int k = 0; k < n; ++k) {
      scene::Lane l;
      l.id = net.new_id("lane");
      l.roadblock_id = rb_id;
      l.lane_index = k;
      l.speed_limit_mps = o.speed_mps;
      if (dir > 0) {
        l.centerline = geom::offset(ref, -(k + 0.5) * w);
        l.left_boundary = geom::offset(ref, -k * w);
        l.right_boundary = geom::offset(ref, -(k + 1) * w);
      } else {
        l.centerline = geom::reversed(geom::offset(ref, (k + 0.5) * w));
        l.left_boundary = geom::reversed(geom::offset(ref, k * w));
        l.right_boundary = geom::reversed(geom::offset(ref, (k + 1) * w));
      }
      l.polygon = join_ring(l.left_boundary, l.right_boundary);
      net.center[l.id] = l.centerline;
      net.speed[l.id] = o.speed_mps;
      ids.push_back(l.id);
      rb.lane_ids.push_back(l.id);
      m.lanes.push_back(std::move(l));
    }
    // The roadblock reaches 0.5 m past the outer lane edge (gutter / shoulder up to the kerb).
    Polyline inner = geom::offset(ref, 0), outer = geom::offset(ref, -dir * (n * w + kShoulder));
    rb.polygon = join_ring(inner, outer);
    m.roadblocks.push_back(std::move(rb));
  };
  add_lanes(o.nf, +1, r.fwd, r.rb_fwd);
  add_lanes(o.nb, -1, r.bwd, r.rb_bwd);
  const double L = geom::length(ref);
  r.right_w = o.nf * w + (o.nf > 0 ? kShoulder : 0.0), r.left_w = o.nb * w + (o.nb > 0 ? kShoulder : 0.0);
  if (o.parking_right) {
    m.carparks.push_back({net.new_id("carpark"), strip(ref, 0, L, -r.right_w, -r.right_w - 2.4)});
    r.right_w += 2.4;
  }
  if (o.parking_left) {
    m.carparks.push_back({net.new_id("carpark"), strip(ref, 0, L, r.left_w, r.left_w + 2.4)});
    r.left_w += 2.4;
  }
  // Markings: double yellow median, dashed lane dividers, solid edge lines.
  if (o.nf > 0 && o.nb > 0) {
    m.markings.push_back({geom::offset(ref, 0.12), false, true, 0.1});
    m.markings.push_back({geom::offset(ref, -0.12), false, true, 0.1});
  }
  for (int k = 1; k < o.nf; ++k) m.markings.push_back({geom::offset(ref, -k * w), true, false, 0.12});
  for (int k = 1; k < o.nb; ++k) m.markings.push_back({geom::offset(ref, k * w), true, false, 0.12});
  m.markings.push_back({geom::offset(ref, -(o.nf * w + 0.1)), false, false, 0.15});
  m.markings.push_back({geom::offset(ref, o.nb * w + 0.1), false, false, 0.15});
  if (o.walk_right) {
    m.walkways.push_back({net.new_id("walkway"), strip(ref, 0, L, -r.right_w, -r.right_w - o.walk_w)});
    net.kerbs.push_back(geom::offset(ref, -r.right_w));
  }
  if (o.walk_left) {
    m.walkways.push_back({net.new_id("walkway"), strip(ref, 0, L, r.left_w, r.left_w + o.walk_w)});
    net.kerbs.push_back(geom::offset(ref, r.left_w));
  }
  if (roadside) {
    add_roadside(net, ref, r.right_w + o.walk_w, -1, 0, rng);
    add_roadside(net, ref, r.left_w + o.walk_w, +1, 0, rng);
  }
  return r;
}

namespace {
Polyline bezier(const Pose2& a, const Pose2& b, double c) {
  Vec2 p0{a.x, a.y}, p3{b.x, b.y};
  Vec2 p1{a.x + c * std::cos(a.heading), a.y + c * std::sin(a.heading)};
  Vec2 p2{b.x - c * std::cos(b.heading), b.y - c * std::sin(b.heading)};
  Polyline out;
  const int n = 40;
  for (int i = 0; i <= n; ++i) {
    const double t = (double)i / n, u = 1 - t;
    out.push_back({u * u * u * p0.x + 3 * u * u * t * p1.x + 3 * u * t * t * p2.x + t * t * t * p3.x,
                   u * u * u * p0.y + 3 * u * u * t * p1.y + 3 * u * t * t * p2.y + t * t * t * p3.y});
  }
  return geom::resample(out, 1.0);
}
Pose2 end_pose(const Polyline& l) {
  const size_t n = l.size();
  return {l[n - 1].x, l[n - 1].y, std::atan2(l[n - 1].y - l[n - 2].y, l[n - 1].x - l[n - 2].x)};
}
Pose2 start_pose(const Polyline& l) { return {l[0].x, l[0].y, std::atan2(l[1].y - l[0].y, l[1].x - l[0].x)}; }
}  // namespace

namespace {
// The four (or three) arms: outward roads from the junction mouth, roadside structures clear of
// the crossing roads. All of the junction's random draws happen here, in arm order.
void add_junction_arms(Net& net, Junction& j, const JunctionOpts& o, Rng& rng, double walk, double half) {
  const Vec2 c = j.center;
  const double w = o.lane_w;
  j.arms.resize(4);
  for (int a = 0; a < 4; ++a) {
    if (!j.present[a]) continue;
    const double h = j.heading[a];
    Vec2 u{std::cos(h), std::sin(h)};
    Polyline ref{c + j.mouth * u, c + (j.mouth + o.arm_len) * u};
    ref = geom::resample(ref, 2.0);
    RoadOpts ro;
    ro.nf = ro.nb = (a % 2 == 0) ? o.main_lanes : o.cross_lanes;
    ro.lane_w = w;
    ro.speed_mps = o.speed_mps;
    ro.walk_w = walk;
    j.arms[a] = add_road(net, ref, ro, rng, false);
    // Roadside structures start clear of the crossing roads.
    add_roadside(net, ref, j.arms[a].right_w + walk, -1, half + walk + 2, rng);
    add_roadside(net, ref, j.arms[a].left_w + walk, +1, half + walk + 2, rng);
  }
}

// The intersection polygon: hull of the arm mouths.
void add_intersection_area(scene::Map& m, const Junction& j) {
  std::vector<Vec2> mouth_pts;
  for (int a = 0; a < 4; ++a) {
    if (!j.present[a]) continue;
    const Road& r = j.arms[a];
    mouth_pts.push_back(at(r.ref, 0, r.left_w));
    mouth_pts.push_back(at(r.ref, 0, -r.right_w));
  }
  {
    auto rings = geom::exterior_rings(geom::convex_hull(mouth_pts));
    m.intersections.push_back({j.id, rings.empty() ? Ring{} : rings[0]});
  }
}

// One lane connector per movement (straight on every lane pair, left from the leftmost lane,
// right from the rightmost), grouped by (arm in, arm out) for the roadblock connectors.
std::map<std::pair<int, int>, std::vector<std::string>> add_connectors(Net& net, Junction& j, const JunctionOpts& o) {
  scene::Map& m = net.map;
  const double w = o.lane_w;
  std::map<std::pair<int, int>, std::vector<std::string>> groups;
  for (int a = 0; a < 4; ++a) {
    if (!j.present[a]) continue;
    const Road& ra = j.arms[a];
    const int nin = (int)ra.bwd.size();
    struct Mv { int b; scene::DrivingCommand turn; };
    const Mv mvs[3] = {{(a + 2) % 4, scene::DrivingCommand::Straight}, {(a + 3) % 4, scene::DrivingCommand::Left},
                       {(a + 1) % 4, scene::DrivingCommand::Right}};
    for (auto& mv : mvs) {
      if (!j.present[mv.b]) continue;
      const Road& rb = j.arms[mv.b];
      const int nout = (int)rb.fwd.size();
      std::vector<std::pair<int, int>> pairs;
      if (mv.turn == scene::DrivingCommand::Straight)
        for (int k = 0; k < std::min(nin, nout); ++k) pairs.push_back({k, k});
      else if (mv.turn == scene::DrivingCommand::Left)
        pairs.push_back({0, 0});
      else
        pairs.push_back({nin - 1, nout - 1});
      for (auto [ki, ko] : pairs) {
        const std::string& lin = ra.bwd[ki];
        const std::string& lout = rb.fwd[ko];
        Pose2 p0 = end_pose(net.center[lin]), p1 = start_pose(net.center[lout]);
        const double d = geom::dist({p0.x, p0.y}, {p1.x, p1.y});
        const double cl = mv.turn == scene::DrivingCommand::Straight ? d / 3 : d * 0.4;
        scene::LaneConnector lc;
        lc.id = net.new_id("connector");
        lc.from_lane_id = lin, lc.to_lane_id = lout;
        lc.centerline = bezier(p0, p1, cl);
        lc.left_boundary = geom::offset(lc.centerline, w / 2);
        lc.right_boundary = geom::offset(lc.centerline, -w / 2);
        lc.polygon = join_ring(lc.left_boundary, lc.right_boundary);
        // On a bend tighter than half the lane width the inner offset loops back on itself
        // (NAVSIM refuses such a polygon): the centreline's corridor is used instead.
        if (!geom::ring_problem(lc.polygon, false).empty()) lc.polygon = geom::corridor_ring(lc.centerline, w / 2);
        lc.turn = mv.turn;
        const double sp = mv.turn == scene::DrivingCommand::Straight ? o.speed_mps : 8.0;
        lc.speed_limit_mps = sp;
        net.center[lc.id] = lc.centerline;
        net.speed[lc.id] = sp;
        net.phase[lc.id] = a % 2;
        net.succ[lin].push_back(lc.id);
        net.succ[lc.id].push_back(lout);
        j.conn[{a, ki, mv.b}] = lc.id;
        groups[{a, mv.b}].push_back(lc.id);
        m.lane_connectors.push_back(std::move(lc));
      }
    }
  }
  return groups;
}

// A roadblock connector per (arm in, arm out): the largest ring of its connectors' union.
void add_roadblock_connectors(Net& net, const Junction& j, const std::map<std::pair<int, int>, std::vector<std::string>>& groups) {
  scene::Map& m = net.map;
  for (auto& [key, ids] : groups) {
    scene::RoadblockConnector rbc;
    rbc.id = net.new_id("rbc");
    rbc.lane_connector_ids = ids;
    rbc.from_roadblock_id = j.arms[key.first].rb_bwd;
    rbc.to_roadblock_id = j.arms[key.second].rb_fwd;
    rbc.intersection_id = j.id;
    std::vector<Ring> polys;
    for (auto& id : ids)
      for (auto& lc : m.lane_connectors)
        if (lc.id == id) {
          lc.roadblock_connector_id = rbc.id;
          polys.push_back(lc.polygon);
        }
    rbc.polygon = geom::union_outline(polys);
    m.roadblock_connectors.push_back(std::move(rbc));
  }
}

// Signals of arm a: a mast arm over the incoming lanes on the near side, and a far-side head.
void add_signals(Net& net, const Junction& j, int a, double w) {
  const Vec2 c = j.center;
  const Road& r = j.arms[a];
  const double h = j.heading[a];
  Vec2 u{std::cos(h), std::sin(h)}, n{-std::sin(h), std::cos(h)};
  Vec2 base = c + j.mouth * u;
  auto P = [&](double along, double lat) { return base + along * u + lat * n; };
    std::vector<std::string> conns;
    for (auto& [key, id] : j.conn)
      if (std::get<0>(key) == a) conns.push_back(id);
    if (conns.empty()) return;
    Solid pole;
    Vec2 pp = P(1.5, r.left_w + 0.8);
    pole.box = {{pp.x, pp.y, 0}, 0.25, 0.25};
    pole.z0 = 0, pole.z1 = 6.0;
    pole.rgb[0] = pole.rgb[1] = pole.rgb[2] = 60;
    net.solids.push_back(pole);
    Solid arm;
    const double lat0 = 0.5 * w, lat1 = r.left_w + 0.8;
    Vec2 am = P(1.5, (lat0 + lat1) / 2);
    arm.box = {{am.x, am.y, h + M_PI / 2}, lat1 - lat0, 0.15};
    arm.z0 = 5.8, arm.z1 = 5.95;
    arm.rgb[0] = arm.rgb[1] = arm.rgb[2] = 60;
    net.solids.push_back(arm);
    for (size_t k = 0; k < r.bwd.size(); ++k)
      net.signals.push_back({P(1.5, (k + 0.5) * w), 5.3, h, conns});
    const int o2 = (a + 2) % 4;
    if (j.present[o2]) {
      const Road& ro = j.arms[o2];
      Vec2 uo{std::cos(j.heading[o2]), std::sin(j.heading[o2])}, no{-uo.y, uo.x};
      Vec2 fp = c + (j.mouth + 1.5) * uo - (ro.right_w + 0.8) * no;
      Solid fpole;
      fpole.box = {{fp.x, fp.y, 0}, 0.2, 0.2};
      fpole.z0 = 0, fpole.z1 = 3.0;
      fpole.rgb[0] = fpole.rgb[1] = fpole.rgb[2] = 60;
      net.solids.push_back(fpole);
      net.signals.push_back({fp, 3.4, j.heading[o2] + M_PI, conns});
    }
}

// Crosswalks, stop lines, corner walkways and kerbs, and the signals of every arm.
void add_junction_furniture(Net& net, const Junction& j, double w, double walk) {
  const Vec2 c = j.center;
  scene::Map& m = net.map;
  // Crosswalks, stop lines, corner walkways, signals.
  for (int a = 0; a < 4; ++a) {
    if (!j.present[a]) continue;
    const Road& r = j.arms[a];
    const Polyline ext{at(r.ref, 0, 0), at(r.ref, 1, 0)};
    const double h = j.heading[a];
    Vec2 u{std::cos(h), std::sin(h)}, n{-std::sin(h), std::cos(h)};
    Vec2 base = c + j.mouth * u;
    auto P = [&](double along, double lat) { return base + along * u + lat * n; };
    m.crosswalks.push_back({net.new_id("crosswalk"),
                            {P(-4.5, -r.right_w), P(-1.0, -r.right_w), P(-1.0, r.left_w), P(-4.5, r.left_w)}});
    m.markings.push_back({{P(0.3, 0.2), P(0.3, r.left_w - 0.1)}, false, false, 0.45});
    int b = (a + 1) % 4;
    while (!j.present[b]) b = (b + 1) % 4;
    const Road& rb = j.arms[b];
    Vec2 hb{std::cos(j.heading[b]), std::sin(j.heading[b])}, nb{-hb.y, hb.x};
    Vec2 bb = c + j.mouth * hb;
    std::vector<Vec2> corner{P(0, r.left_w), P(0, r.left_w + walk), bb - (rb.right_w + walk) * nb, bb - rb.right_w * nb};
    auto rings = geom::exterior_rings(geom::convex_hull(corner));
    if (!rings.empty()) m.walkways.push_back({net.new_id("walkway"), rings[0]});
    net.kerbs.push_back({corner[0], corner[3]});
    add_signals(net, j, a, w);
  }
}
}  // namespace

Junction add_junction(Net& net, const Vec2& c, const JunctionOpts& o, Rng& rng) {
  Junction j;
  j.id = net.new_id("intersection");
  j.center = c;
  j.present.assign(4, true);
  if (o.missing_arm >= 0) j.present[o.missing_arm] = false;
  j.heading.resize(4);
  for (int a = 0; a < 4; ++a)
    j.heading[a] = a * M_PI / 2 + (a == 2 ? 0.0 : rng.u(-o.jitter_deg, o.jitter_deg) * M_PI / 180);
  const double walk = 3.0;
  const double half = std::max(o.main_lanes, o.cross_lanes) * o.lane_w;
  j.mouth = half + walk + 4.0;
  add_junction_arms(net, j, o, rng, walk, half);
  add_intersection_area(net.map, j);
  const auto groups = add_connectors(net, j, o);
  add_roadblock_connectors(net, j, groups);
  add_junction_furniture(net, j, o.lane_w, walk);
  return j;
}

std::string junction_connector(const Junction& j, int a, int k, int b) {
  auto it = j.conn.find({a, k, b});
  return it == j.conn.end() ? std::string() : it->second;
}

// ---- paths ----
namespace {
void finish_path(Path& p) {
  // Light smoothing keeps curvature continuous at lane/connector joints.
  Polyline& l = p.line;
  for (int it = 0; it < 3; ++it) {
    Polyline m = l;
    for (size_t i = 1; i + 1 < l.size(); ++i) m[i] = {(l[i - 1].x + 2 * l[i].x + l[i + 1].x) / 4, (l[i - 1].y + 2 * l[i].y + l[i + 1].y) / 4};
    l = m;
  }
  p.s = geom::arc_lengths(l);
  p.length = p.s.empty() ? 0 : p.s.back();
  p.heading = geom::vertex_headings(l);
  const size_t n = l.size();
  p.kappa.assign(n, 0.0);
  for (size_t i = 0; i < n; ++i) {
    const size_t a = i >= 2 ? i - 2 : 0, b = std::min(n - 1, i + 2);
    if (b <= a) continue;
    const double ha = a + 1 < n ? std::atan2(l[a + 1].y - l[a].y, l[a + 1].x - l[a].x) : 0;
    const double hb = std::atan2(l[b].y - l[b - 1].y, l[b].x - l[b - 1].x);
    const double ds = p.s[b] - p.s[a];
    if (ds > 0.5) p.kappa[i] = geom::wrap_angle(hb - ha) / (ds - 1.0 > 0.5 ? ds - 1.0 : ds);
  }
}
}  // namespace

Path make_path(const Net& net, const std::vector<std::string>& ids) {
  Path p;
  Polyline raw;
  double acc = 0;
  for (auto& id : ids) {
    auto it = net.center.find(id);
    if (it == net.center.end()) throw Error("world: unknown lane '" + id + "' in path");
    const Polyline& c = it->second;
    if (!raw.empty()) acc += geom::dist(raw.back(), c.front());
    p.pieces.push_back({acc, id});
    for (size_t i = 0; i < c.size(); ++i) {
      if (!raw.empty() && geom::dist(raw.back(), c[i]) < 0.05) continue;
      if (i > 0) acc += geom::dist(c[i - 1], c[i]);
      raw.push_back(c[i]);
    }
  }
  p.line = geom::resample(raw, 1.0);
  finish_path(p);
  return p;
}

Path path_from_line(const Polyline& line) {
  Path p;
  p.line = geom::resample(line, 1.0);
  p.pieces.push_back({0.0, ""});
  finish_path(p);
  return p;
}

Path blend_paths(const Path& a, const Path& b, double s0, double len) {
  Polyline out;
  for (size_t i = 0; i < a.line.size(); ++i) {
    const double t = std::clamp((a.s[i] - s0) / len, 0.0, 1.0);
    const double wgt = t * t * (3 - 2 * t);
    if (wgt <= 0) {
      out.push_back(a.line[i]);
      continue;
    }
    geom::Projection pr = b.project(a.line[i]);
    Pose2 q = b.pose(pr.s);
    out.push_back({a.line[i].x + wgt * (q.x - a.line[i].x), a.line[i].y + wgt * (q.y - a.line[i].y)});
  }
  Path p;
  p.line = geom::resample(out, 1.0);
  p.pieces = a.pieces;
  finish_path(p);
  return p;
}

geom::Pose2 Path::pose(double sq) const {
  if (line.size() < 2) return {};
  sq = std::clamp(sq, 0.0, length);
  size_t i = std::min(line.size() - 2, (size_t)(std::upper_bound(s.begin(), s.end(), sq) - s.begin()) - 1);
  const double L = s[i + 1] - s[i], t = L > 0 ? (sq - s[i]) / L : 0;
  const double h0 = heading[i], h1 = i + 1 < heading.size() - 1 ? heading[i + 1] : heading[i];
  return {line[i].x + t * (line[i + 1].x - line[i].x), line[i].y + t * (line[i + 1].y - line[i].y),
          geom::wrap_angle(h0 + t * geom::wrap_angle(h1 - h0))};
}
double Path::curvature(double sq) const {
  if (line.size() < 2) return 0;
  sq = std::clamp(sq, 0.0, length);
  size_t i = std::min(line.size() - 2, (size_t)(std::upper_bound(s.begin(), s.end(), sq) - s.begin()) - 1);
  const double L = s[i + 1] - s[i], t = L > 0 ? (sq - s[i]) / L : 0;
  return kappa[i] + t * (kappa[i + 1] - kappa[i]);
}
geom::Projection Path::project(const Vec2& p) const {
  geom::Projection best;
  if (line.size() < 2) return best;
  size_t bi = 0;
  double bd = 1e300;
  for (size_t i = 0; i < line.size(); i += 6) {
    double d = (line[i].x - p.x) * (line[i].x - p.x) + (line[i].y - p.y) * (line[i].y - p.y);
    if (d < bd) bd = d, bi = i;
  }
  const size_t lo = bi > 8 ? bi - 8 : 0, hi = std::min(line.size() - 1, bi + 8);
  bd = 1e300;
  for (size_t i = lo; i < hi; ++i) {
    const Vec2 a = line[i], d = line[i + 1] - line[i];
    const double L2 = geom::dot(d, d);
    double t = L2 > 0 ? std::clamp(geom::dot(p - a, d) / L2, 0.0, 1.0) : 0.0;
    const Vec2 q = a + t * d;
    const double dd = geom::dist(p, q);
    if (dd < bd) {
      bd = dd;
      best.s = s[i] + t * (s[i + 1] - s[i]);
      best.distance = dd;
      best.segment = (int)i;
      best.lateral = geom::cross(d, p - a) >= 0 ? dd : -dd;
    }
  }
  // Beyond the ends: extend along the end tangents so "ahead" distances stay meaningful.
  return best;
}
const std::string& Path::piece_at(double sq) const {
  static const std::string none;
  const std::string* r = &none;
  for (auto& [s0, id] : pieces)
    if (sq >= s0) r = &id;
  return *r;
}

}  // namespace prix::world
