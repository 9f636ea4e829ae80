// Failed sub-scores in words, for the report's table and scene view.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "prix/report/report.h"

namespace prix::report {

using eval::MetricRow;
using eval::ScorerVersion;

namespace {
const char* kCorner[5] = {"front-left", "rear-left", "rear-right", "front-right", "centre"};
const char* kComfort[6] = {"longitudinal acceleration", "lateral acceleration", "jerk", "longitudinal jerk",
                           "yaw acceleration", "yaw rate"};

std::string at(int step) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f s", step * 0.1);
  return b;
}

// "vehicle veh_7" when the scorer knows the track, else the token.
std::string object(const std::string& token, const eval::SceneScorer* sc) {
  if (token.empty()) return "an object";
  if (sc) {
    auto it = sc->cache().observation.unique.find(token);
    if (it != sc->cache().observation.unique.end()) {
      std::string t = scene::agent_type_name(it->second.type);
      std::replace(t.begin(), t.end(), '_', ' ');
      return t + " " + token;
    }
  }
  return token;
}

// Separating-axis test of two convex quadrilaterals.
bool convex_overlap(const std::vector<geom::Vec2>& a, const std::vector<geom::Vec2>& b) {
  for (const auto* p : {&a, &b})
    for (size_t i = 0; i < p->size(); ++i) {
      const auto& u = (*p)[i];
      const auto& w = (*p)[(i + 1) % p->size()];
      const double nx = -(w.y - u.y), ny = w.x - u.x;
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (auto& q : a) amin = std::min(amin, nx * q.x + ny * q.y), amax = std::max(amax, nx * q.x + ny * q.y);
      for (auto& q : b) bmin = std::min(bmin, nx * q.x + ny * q.y), bmax = std::max(bmax, nx * q.x + ny * q.y);
      if (amax < bmin || bmax < amin) return false;
    }
  return true;
}

// The TTC check's projection offset (0, 0.3, 0.6 or 0.9 s) that met the object, as scorer.cpp
// projects the ego box along its heading; -1 if it cannot be recovered.
double ttc_seconds(const MetricRow& r, const eval::SceneScorer* sc, const eval::States* sim) {
  if (!sc || !sim || r.ttc_step < 0 || r.ttc_step >= (int)sim->size()) return -1;
  const auto& obs = sc->cache().observation;
  const auto& s = (*sim)[r.ttc_step];
  const double speed = std::hypot(s.vx, s.vy);
  const auto e = eval::ego_coords(s.x, s.y, s.heading);
  for (int k : {0, 3, 6, 9}) {
    const int step = r.ttc_step + k;
    if (step >= obs.num_steps()) break;
    const double d = k * 0.1 * speed;
    std::vector<geom::Vec2> box;
    for (int i = 0; i < 4; ++i) box.push_back({e.c[i].x + std::cos(s.heading) * d, e.c[i].y + std::sin(s.heading) * d});
    for (auto& o : obs.at(step))
      if (o.token == r.ttc_token && o.ring.size() >= 3 && convex_overlap(box, o.ring)) return k * 0.1;
  }
  return -1;
}

std::string checks(const std::array<bool, 6>& c) {
  std::string s;
  for (int i = 0; i < 6; ++i)
    if (!c[i]) s += std::string(s.empty() ? "" : ", ") + kComfort[i];
  return s.empty() ? "a comfort bound" : s;
}
}  // namespace

std::vector<Failure> failures(const MetricRow& r, ScorerVersion version, const eval::SceneScorer* sc,
                              const eval::States* sim) {
  const bool v2 = version == ScorerVersion::V2_2;
  std::vector<Failure> out;
  char b[256];
  if (r.nc < 1.0) {
    std::string how;
    if (r.collision_kind == "stopped_track") how = " (it was standing still)";
    else if (r.collision_kind == "active_front") how = " (with ego's front)";
    else if (r.collision_kind == "active_lateral") how = " (lateral, ego across lanes or off-road)";
    out.push_back({"NC", r.collision_step,
                   "at-fault collision with " + object(r.collision_token, sc) + " at " + at(r.collision_step) + how});
  }
  if (r.dac < 1.0)
    out.push_back({"DAC", r.dac_step,
                   "left the drivable area at " + at(r.dac_step) + " (" + kCorner[std::clamp(r.dac_corner, 0, 4)] + " corner)"});
  if (r.ddc < 1.0) {
    std::snprintf(b, sizeof b, "drove %.1f m against traffic within 1 s, up to %s", r.ddc_max_m, at(r.ddc_step).c_str());
    out.push_back({"DDC", r.ddc_step, b});
  }
  if (v2 && r.tlc < 1.0) out.push_back({"TLC", r.tlc_step, "ran a red light (" + r.tlc_token + ") at " + at(r.tlc_step)});
  if (r.ttc == 0.0) {
    const double t = ttc_seconds(r, sc, sim);
    if (t >= 0) {
      std::snprintf(b, sizeof b, "TTC %.1f s to %s at %s", t, object(r.ttc_token, sc).c_str(), at(r.ttc_step).c_str());
      out.push_back({"TTC", r.ttc_step, b});
    } else {
      out.push_back({"TTC", r.ttc_step, "time to collision under 0.9 s to " + object(r.ttc_token, sc) + " at " + at(r.ttc_step)});
    }
  }
  if (r.ep == 0.0) out.push_back({"EP", -1, "no progress along the route"});
  if (!v2 && r.c == 0.0) out.push_back({"C", -1, "uncomfortable: " + checks(r.comfort_checks) + " out of bounds"});
  if (v2) {
    if (r.lk == 0.0) out.push_back({"LK", r.lk_step, "more than 0.5 m off the lane centreline for 2 s, at " + at(r.lk_step)});
    if (r.hc == 0.0) out.push_back({"HC", -1, "uncomfortable with the history: " + checks(r.comfort_checks) + " out of bounds"});
    if (r.ec == 0.0) out.push_back({"EC", -1, "plan inconsistent with the previous frame's plan"});
  }
  std::stable_sort(out.begin(), out.end(), [](const Failure& a, const Failure& b) {
    const int sa = a.step < 0 ? 1 << 20 : a.step, sb = b.step < 0 ? 1 << 20 : b.step;
    return sa < sb;
  });
  return out;
}

}  // namespace prix::report
