#include "sim.h"

#include "prix/geom/vehicle.h"

#include <algorithm>
#include <cmath>

#include "prix/geom/se2.h"

namespace prix::world {

using geom::Pose2;
using geom::Vec2;

namespace {
constexpr double kRearToCenter = geom::kPacifica.rear_axle_to_center_m(), kRearToFront = geom::kPacifica.front_length_m;

void update_pose(Actor& a) {
  if (!a.has_path) {
    a.center = a.pose;
    a.vx = a.vy = 0;
    a.kappa = 0;
    return;
  }
  Pose2 p = a.path.pose(a.s);
  a.kappa = a.path.curvature(a.s);
  if (a.kind == Actor::Ego)
    a.center = {p.x + kRearToCenter * std::cos(p.heading), p.y + kRearToCenter * std::sin(p.heading), p.heading};
  else
    a.center = p;
  a.vx = a.v * std::cos(p.heading), a.vy = a.v * std::sin(p.heading);
}

double front_s(const Actor& a) { return a.kind == Actor::Ego ? a.s + kRearToFront : a.s + a.length / 2; }

// Speed that still allows braking (at `b`) to every curvature limit ahead.
double curve_limit(const Actor& a) {
  double lim = 1e9;
  for (double d = 0; d <= 60; d += 2) {
    const double k = std::abs(a.path.curvature(a.s + d));
    if (k < 1e-4) continue;
    const double va = std::sqrt(a.alat / k);
    lim = std::min(lim, std::sqrt(va * va + 2 * 1.2 * std::max(0.0, d - 2)));
  }
  return lim;
}

double idm(const Actor& me, double v0, double gap, double vl) {
  const double v = me.v;
  double acc = me.amax * (1 - std::pow(std::max(0.0, v) / std::max(v0, 0.1), 4));
  if (v0 < 0.05) acc = -me.b * (v > 0 ? 1 : 0);
  if (gap < 1e8) {
    const double ss = me.s0 + std::max(0.0, v * me.T + v * (v - vl) / (2 * std::sqrt(me.amax * me.b)));
    acc -= me.amax * std::pow(ss / std::max(gap, 0.05), 2);
  }
  return acc;
}

// Nearest obstacle along `me`'s path (gap from its front, obstacle speed along the path).
void leader(const Actor& me, size_t self, const std::vector<Actor>& all, const Net& net, const Lights& lights,
            double t, double& gap, double& vl, std::set<std::string>* commit) {
  gap = 1e9, vl = 0;
  const double fs = front_s(me);
  const double half_w = me.width / 2;
  for (size_t i = 0; i < all.size(); ++i) {
    if (i == self) continue;
    const Actor& o = all[i];
    if (o.kind == Actor::Ped && !o.moving() && o.start_t > t + 4) continue;
    if (o.hazard && t < me.aware_t) continue;
    const double dx = o.center.x - me.center.x, dy = o.center.y - me.center.y;
    if (dx * dx + dy * dy > 90 * 90) continue;
    geom::Projection pr = me.path.project({o.center.x, o.center.y});
    if (pr.s >= me.path.length - 0.5 || pr.s <= 0.01) continue;
    const double dth = o.center.heading - me.path.pose(pr.s).heading;
    const double c = std::abs(std::cos(dth)), sn = std::abs(std::sin(dth));
    const double ext_lon = o.length / 2 * c + o.width / 2 * sn, ext_lat = o.length / 2 * sn + o.width / 2 * c;
    const double ds = pr.s - fs;
    if (ds + ext_lon < -0.5 || ds > 80) continue;
    const bool behind_me = pr.s < me.s - (me.kind == Actor::Ego ? 1.2 : me.length / 2);
    if (behind_me) continue;
    if (std::abs(pr.lateral) < half_w + ext_lat + 0.35) {
      const double g = ds - ext_lon;
      if (g < gap) gap = g, vl = std::max(0.0, o.v * std::cos(dth));
      continue;
    }
    // Crossing: pedestrians, or vehicles moving across our path.
    const bool crossing = o.kind == Actor::Ped ? true : (o.kind != Actor::Static && sn > 0.35);
    if (!crossing) continue;
    const double margin = o.kind == Actor::Ped ? 1.0 : 0.8;
    const double tw = o.kind == Actor::Ped ? std::max(0.0, o.start_t - t) : 0.0;
    const double sp = o.kind == Actor::Ped ? (o.v > 0.05 ? o.v : (tw < 4 ? 1.3 : 0.0)) : o.v;
    if (sp <= 0.05) continue;
    const double hx = std::cos(o.center.heading), hy = std::sin(o.center.heading);
    for (double tau = 0.0; tau <= 4.0; tau += 0.25) {
      const double move = std::max(0.0, tau - tw) * sp;
      Vec2 p{o.center.x + hx * move, o.center.y + hy * move};
      geom::Projection q = me.path.project(p);
      if (q.s >= me.path.length - 0.5 || q.s < me.s) continue;
      if (std::abs(q.lateral) < half_w + ext_lat + margin) {
        const double g = q.s - fs - ext_lon - 0.5;
        if (g > -1.0 && g < gap) gap = std::max(g, 0.05), vl = 0;
        break;
      }
    }
  }
  // Red lights on connectors ahead.
  for (auto& [s0, id] : me.path.pieces) {
    auto it = net.phase.find(id);
    if (it == net.phase.end()) continue;
    const double ds = s0 - fs;
    if (ds < -0.5 || ds > 90) continue;
    if (t < me.aware_t) continue;
    bool red = lights.red(it->second, t);
    if (!red && me.kind == Actor::Ego && it->second == 0 && t < lights.g0 + lights.ego_reaction_s && t >= lights.g0)
      red = true;  // reaction time after the light turns green
    if (!red) continue;
    if (me.committed.count(id)) continue;
    if (commit && me.v > 2 && me.v * me.v / (2 * std::max(ds, 0.1)) > 3.2) {
      commit->insert(id);
      continue;
    }
    const double g = ds + me.s0 - 1.2;
    if (g < gap) gap = std::max(g, 0.05), vl = 0;
  }
  // End of the path: stop before it.
  const double ge = me.path.length - fs;
  if (ge < gap) gap = std::max(ge, 0.05), vl = 0;
}
}  // namespace

StepRecord record_step(const std::vector<Actor>& actors) {
  StepRecord r;
  for (auto& a : actors) {
    r.center.push_back(a.center);
    r.vx.push_back(a.vx), r.vy.push_back(a.vy);
  }
  const Actor& e = actors[0];
  r.ego_rear = e.path.pose(e.s);
  r.ego_v = e.v, r.ego_a = e.a, r.ego_kappa = e.kappa;
  return r;
}

void advance_actors(std::vector<Actor>& actors, const Net& net, const Lights& lights, double t, bool ego_external) {
  std::vector<double> acc(actors.size(), 0.0);
  for (size_t i = ego_external ? 1 : 0; i < actors.size(); ++i) {
    Actor& a = actors[i];
    if (a.kind == Actor::Static || !a.has_path) continue;
    if (a.kind == Actor::Ped) continue;
    double gap, vl;
    std::set<std::string> commit;
    leader(a, i, actors, net, lights, t, gap, vl, &commit);
    for (auto& c : commit) a.committed.insert(c);
    if (!commit.empty()) leader(a, i, actors, net, lights, t, gap, vl, nullptr);
    const bool holding = a.v0_before_aware >= 0 && t < a.aware_t;
    double v0 = std::min(holding ? a.v0_before_aware : a.v0, curve_limit(a));
    double ac = idm(a, v0, gap, vl);
    if (a.kind == Actor::Ego) {
      ac = std::clamp(ac, -4.0, 1.6);
      ac = std::clamp(ac, a.a - 0.35, a.a + 0.25);  // jerk limits (3.5 / 2.5 m/s^3)
      ac = std::clamp(ac, -4.0, 1.6);
      ac = std::max(ac, -(0.5 + 1.0 * a.v));  // soft stop: no jerk spike at standstill
    } else {
      if (t >= a.brake_t && a.v > a.brake_v) ac = std::min(ac, -a.brake_decel);
      ac = std::clamp(ac, -6.0, 2.5);
    }
    acc[i] = ac;
  }
  for (size_t i = ego_external ? 1 : 0; i < actors.size(); ++i) {
    Actor& a = actors[i];
    if (a.kind == Actor::Static || !a.has_path) continue;
    if (a.kind == Actor::Ped) {
      a.v = (t >= a.start_t && a.s < a.path.length - 0.3) ? a.v0 : 0.0;
      a.s = std::min(a.path.length, a.s + a.v * kDt);
      a.a = 0;
    } else {
      double v1 = a.v + acc[i] * kDt;
      double ac = acc[i];
      if (v1 < 0) {
        ac = -a.v / kDt;
        v1 = 0;
      }
      a.s += a.v * kDt + 0.5 * ac * kDt * kDt;
      a.v = v1;
      a.a = (a.kind == Actor::Ego && v1 == 0 && ac < 0) ? 0.0 : ac;
      if (a.kind == Actor::Ego && v1 == 0) a.a = 0;
    }
    update_pose(a);
  }
}

void place_ego(Actor& ego, const Pose2& rear_axle, double v, double a) {
  ego.s = ego.path.project({rear_axle.x, rear_axle.y}).s;
  ego.v = v, ego.a = a;
  ego.center = {rear_axle.x + kRearToCenter * std::cos(rear_axle.heading), rear_axle.y + kRearToCenter * std::sin(rear_axle.heading),
                rear_axle.heading};
  ego.vx = v * std::cos(rear_axle.heading), ego.vy = v * std::sin(rear_axle.heading);
  ego.kappa = ego.path.curvature(ego.s);
}

void snap_ego_to_path(Actor& ego) { update_pose(ego); }

std::vector<StepRecord> simulate(std::vector<Actor>& actors, const Net& net, const Lights& lights, int first, int last) {
  std::vector<StepRecord> rec;
  rec.reserve(std::max(0, last - first + 1));
  for (auto& a : actors) update_pose(a);
  for (int k = first; k <= last; ++k) {
    rec.push_back(record_step(actors));
    if (k == last) break;
    advance_actors(actors, net, lights, kT0 + k * kDt, false);
  }
  return rec;
}

}  // namespace prix::world
