#include "prix/world/world.h"

#include "prix/scene/map_check.h"

#include <algorithm>
#include <set>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "prix/core/error.h"
#include "prix/geom/polygon.h"
#include "prix/geom/se2.h"
#include "prix/geom/vehicle.h"
#include "prix/scene/map_check.h"
#include "prix/scene/scene_json.h"
#include "prix/world/render.h"
#include "episode.h"
#include "sim.h"

namespace prix::world {

using geom::Polyline;
using geom::Pose2;
using geom::Vec2;
using scene::AgentType;
using scene::DrivingCommand;

const std::vector<std::string>& scenario_kinds() {
  static const std::vector<std::string> k{"lane_follow", "car_following", "stopped_lead",  "turn_left",
                                          "turn_right",  "intersection_straight", "red_light", "obstacle",
                                          "pedestrian_crossing", "stop_and_go"};
  return k;
}
const std::vector<std::string>& weather_kinds() {
  static const std::vector<std::string> k{"clear", "rain", "snow", "fog", "night"};
  return k;
}

WorldConfig::WorldConfig() {
  scenario_weights = {{"lane_follow", 0.14}, {"car_following", 0.10}, {"stopped_lead", 0.12},
                      {"turn_left", 0.10},   {"turn_right", 0.10},    {"intersection_straight", 0.05},
                      {"red_light", 0.12},   {"obstacle", 0.10},      {"pedestrian_crossing", 0.09},
                      {"stop_and_go", 0.08}};
  weather_weights = {{"clear", 0.40}, {"rain", 0.15}, {"snow", 0.15}, {"fog", 0.15}, {"night", 0.15}};
}

namespace {
void read_later_frames(ConfigReader& r, WorldConfig::LaterFrames& out) {
  ConfigReader lf = r.child("later_frames");
  lf.get("enabled", out.enabled);
  if (lf.has("offsets_s")) {
    out.offsets_s.clear();
    lf.get("offsets_s", out.offsets_s);
    for (double d : out.offsets_s)
      if (!(d > 0 && d <= 10.0 && std::fabs(d * 10 - std::round(d * 10)) < 1e-9))
        throw ConfigError(r.source(), lf.field("offsets_s"), "offsets must be multiples of 0.1 s in (0, 10]");
    if (out.offsets_s.empty() || out.offsets_s.size() > 9)
      throw ConfigError(r.source(), lf.field("offsets_s"), "needs 1 to 9 offsets");
  }
  lf.get("probability", out.probability, 0.0, 1.0);
  lf.finish();
}

void read_perturbed_starts(ConfigReader& r, WorldConfig::PerturbedStarts& out) {
  ConfigReader ps = r.child("perturbed_starts");
  ps.get("enabled", out.enabled);
  ps.get("probability", out.probability, 0.0, 1.0);
  ps.get("lateral_m", out.lateral_m, 0.0, 3.0);
  ps.get("heading_rad", out.heading_rad, 0.0, 0.5);
  ps.get("recovery_s", out.recovery_s, 0.5, 4.0);
  ps.finish();
}
}  // namespace

WorldConfig world_config_from(ConfigReader& r) {
  WorldConfig c;
  auto weights = [&](const char* key, std::vector<std::pair<std::string, double>>& w,
                     const std::vector<std::string>& names) {
    if (!r.has(key)) return;
    // A given map replaces the defaults: kinds it does not name get weight 0.
    ConfigReader ch = r.child(key);
    for (auto& [n, v] : w) v = 0.0;
    for (auto& [n, v] : w) ch.get(n, v, 0.0, 1000.0);
    ch.finish();
    double tot = 0;
    for (auto& [n, v] : w) tot += v;
    if (!(tot > 0)) throw ConfigError(r.source(), r.field(key), "weights must not all be zero");
    (void)names;
  };
  weights("scenarios", c.scenario_weights, scenario_kinds());
  weights("weather", c.weather_weights, weather_kinds());
  if (r.has("camera")) {
    ConfigReader cam = r.child("camera");
    cam.get("width", c.camera_width, 64, 1920);
    cam.get("height", c.camera_height, 36, 1080);
    cam.get("jpeg_quality", c.jpeg_quality, 10, 100);
    cam.get("render", c.render);
    cam.finish();
    if (c.camera_width * 9 != c.camera_height * 16)
      throw ConfigError(r.source(), "camera", "width:height must be 16:9 (the NAVSIM crop rule scales with it)");
  }
  if (r.has("splits")) {
    ConfigReader sp = r.child("splits");
    sp.get("val_fraction", c.val_fraction, 0.0, 0.5);
    sp.get("test_fraction", c.test_fraction, 0.0, 0.5);
    sp.finish();
  }
  if (r.has("curation")) {
    ConfigReader cu = r.child("curation");
    cu.get("enabled", c.curation.enabled);
    cu.get("constant_velocity_below", c.curation.constant_velocity_below, 0.0, 1.0);
    cu.get("expert_at_least", c.curation.expert_at_least, 0.0, 1.0);
    cu.get("max_candidates_per_scene", c.curation.max_candidates_per_scene, 1, 10000);
    cu.finish();
  }
  if (r.has("two_stage")) {
    ConfigReader ts = r.child("two_stage");
    ts.get("enabled", c.two_stage.enabled);
    if (ts.has("followup_offsets_m")) {
      c.two_stage.followup_offsets_m.clear();
      ts.get("followup_offsets_m", c.two_stage.followup_offsets_m);
      for (double d : c.two_stage.followup_offsets_m)
        if (!(std::fabs(d) <= 20.0))
          throw ConfigError(r.source(), ts.field("followup_offsets_m"), "offsets must be within +-20 m");
      if (c.two_stage.followup_offsets_m.empty() || c.two_stage.followup_offsets_m.size() > 16)
        throw ConfigError(r.source(), ts.field("followup_offsets_m"), "needs 1 to 16 offsets");
    }
    ts.finish();
  }
  if (r.has("later_frames")) read_later_frames(r, c.later_frames);
  if (r.has("perturbed_starts")) read_perturbed_starts(r, c.perturbed_starts);
  r.get("max_attempts", c.max_attempts, 1, 1000);
  r.get("agents_hz", c.agents_hz, 2, 10);
  if (c.agents_hz != 2 && c.agents_hz != 10) throw ConfigError(r.source(), r.field("agents_hz"), "must be 2 or 10");
  r.finish();
  return c;
}

WorldConfig load_world_config(const std::string& path) {
  ConfigReader r = ConfigReader::from_file(path);
  return world_config_from(r);
}

std::string world_config_yaml(const WorldConfig& c) {
  std::ostringstream o;
  char buf[64];
  o << "scenarios:\n";
  for (auto& [n, v] : c.scenario_weights) std::snprintf(buf, sizeof buf, "%g", v), o << "  " << n << ": " << buf << "\n";
  o << "weather:\n";
  for (auto& [n, v] : c.weather_weights) std::snprintf(buf, sizeof buf, "%g", v), o << "  " << n << ": " << buf << "\n";
  o << "camera:\n  width: " << c.camera_width << "\n  height: " << c.camera_height << "\n  jpeg_quality: "
    << c.jpeg_quality << "\n  render: " << (c.render ? "true" : "false") << "\n";
  std::snprintf(buf, sizeof buf, "%g", c.val_fraction);
  o << "splits:\n  val_fraction: " << buf << "\n";
  std::snprintf(buf, sizeof buf, "%g", c.test_fraction);
  o << "  test_fraction: " << buf << "\nmax_attempts: " << c.max_attempts << "\nagents_hz: " << c.agents_hz << "\n";
  if (c.curation.enabled) {
    o << "curation:\n  enabled: true\n";
    std::snprintf(buf, sizeof buf, "%g", c.curation.constant_velocity_below);
    o << "  constant_velocity_below: " << buf << "\n";
    std::snprintf(buf, sizeof buf, "%g", c.curation.expert_at_least);
    o << "  expert_at_least: " << buf << "\n  max_candidates_per_scene: " << c.curation.max_candidates_per_scene << "\n";
  }
  if (c.later_frames.enabled) {  // only when on, so that worlds without it keep their manifests
    o << "later_frames:\n  enabled: true\n  offsets_s: [";
    for (size_t i = 0; i < c.later_frames.offsets_s.size(); ++i)
      std::snprintf(buf, sizeof buf, "%s%g", i ? ", " : "", c.later_frames.offsets_s[i]), o << buf;
    std::snprintf(buf, sizeof buf, "%g", c.later_frames.probability);
    o << "]\n  probability: " << buf << "\n";
  }
  if (c.perturbed_starts.enabled) {  // likewise
    const auto& p = c.perturbed_starts;
    std::snprintf(buf, sizeof buf, "%g", p.probability);
    o << "perturbed_starts:\n  enabled: true\n  probability: " << buf << "\n";
    std::snprintf(buf, sizeof buf, "%g", p.lateral_m);
    o << "  lateral_m: " << buf << "\n";
    std::snprintf(buf, sizeof buf, "%g", p.heading_rad);
    o << "  heading_rad: " << buf << "\n";
    std::snprintf(buf, sizeof buf, "%g", p.recovery_s);
    o << "  recovery_s: " << buf << "\n";
  }
  if (c.two_stage.enabled) {
    o << "two_stage:\n  enabled: true\n  followup_offsets_m: [";
    for (size_t i = 0; i < c.two_stage.followup_offsets_m.size(); ++i)
      std::snprintf(buf, sizeof buf, "%s%g", i ? ", " : "", c.two_stage.followup_offsets_m[i]), o << buf;
    o << "]\n";
  }
  return o.str();
}

DrivingCommand driving_command(const Polyline& route, const Pose2& ego) {
  if (route.size() < 2) return DrivingCommand::Unknown;
  const geom::Projection pr = geom::project(route, {ego.x, ego.y});
  const Pose2 a = geom::interpolate_pose(route, pr.s);
  const Vec2 b = geom::interpolate(route, pr.s + 20.0);
  const Vec2 l = geom::to_local(a, b);
  if (l.y >= 2.0) return DrivingCommand::Left;
  if (l.y <= -2.0) return DrivingCommand::Right;
  return DrivingCommand::Straight;
}

namespace {

constexpr geom::VehicleParameters kEgo = geom::kPacifica;  // the world's ego is the scored vehicle

std::string tok(Setup& su, const char* p) { return std::string(p) + std::to_string(su.next_token++); }

void vehicle_dims(Rng& r, Actor& a) {
  const double k = r.u();
  if (k < 0.1) {  // truck / bus
    a.length = r.u(7.5, 11.0), a.width = r.u(2.4, 2.55), a.height = r.u(3.0, 3.6);
  } else if (k < 0.35) {  // SUV / van
    a.length = r.u(4.7, 5.3), a.width = r.u(1.9, 2.05), a.height = r.u(1.75, 2.0);
  } else {
    a.length = r.u(4.2, 4.9), a.width = r.u(1.75, 1.9), a.height = r.u(1.4, 1.6);
  }
}

Actor& add_car(Setup& su, Rng& r, const Path& p, double s, double v, double v0) {
  Actor a;
  a.kind = Actor::Car;
  a.type = AgentType::Vehicle;
  a.token = tok(su, "veh");
  vehicle_dims(r, a);
  a.path = p, a.has_path = true, a.s = s, a.v = v, a.v0 = v0;
  a.T = r.u(1.1, 1.7), a.amax = r.u(1.2, 2.0), a.b = r.u(1.8, 2.8), a.s0 = r.u(2.0, 3.5);
  su.actors.push_back(std::move(a));
  return su.actors.back();
}

void add_static(Setup& su, AgentType type, const Pose2& c, double l, double w, double h) {
  Actor a;
  a.kind = Actor::Static;
  a.type = type;
  a.token = tok(su, type == AgentType::Vehicle ? "veh" : "obj");
  a.pose = c, a.length = l, a.width = w, a.height = h;
  su.actors.push_back(std::move(a));
}

void add_ped(Setup& su, Rng& r, const Polyline& line, double speed, double start_t, double s0 = 0) {
  Actor a;
  a.kind = Actor::Ped;
  a.type = AgentType::Pedestrian;
  a.token = tok(su, "ped");
  a.path = path_from_line(line), a.has_path = true;
  a.s = s0, a.v = 0, a.v0 = speed, a.start_t = start_t;
  a.length = 0.6, a.width = r.u(0.6, 0.75), a.height = r.u(1.55, 1.9);
  su.actors.push_back(std::move(a));
}

// Is `s` on `path` free of cars (any lane) within +-margin (by centre distance)?
bool free_at(const Setup& su, const Path& p, double s, double margin) {
  Pose2 q = p.pose(s);
  for (auto& a : su.actors) {
    if (a.kind == Actor::Ped) continue;
    Pose2 c = a.has_path ? a.path.pose(a.s) : a.pose;
    if (a.kind == Actor::Ego) c = a.path.pose(a.s + kEgo.rear_axle_to_center_m());
    if (std::hypot(c.x - q.x, c.y - q.y) < margin) return false;
  }
  return true;
}

Polyline lane_offset_line(const Path& lane, double s0, double s1, double lat) {
  Polyline out;
  for (double s = s0; s <= s1; s += 1.0) {
    Pose2 p = lane.pose(s);
    out.push_back({p.x - lat * std::sin(p.heading), p.y + lat * std::cos(p.heading)});
  }
  return out;
}

// ---------- road scenarios ----------
struct RoadScn {
  Road road;
  double limit;
};

RoadScn make_road(Setup& su, Rng& r, bool curvy, int nf_min, double curv_scale = 1.0) {
  std::vector<std::pair<double, double>> pieces;
  const double L0 = 100 + r.u(0, 25);
  if (curvy) {
    const double R = r.u(45, 180) / curv_scale;
    const double k = (r.p(0.5) ? 1 : -1) / R;
    const double arc = std::min(r.u(40, 120), 1.4 * M_PI / 2 * R);
    pieces = {{L0, 0}, {arc, k}, {r.p(0.3) ? 60.0 : 40.0, r.p(0.3) ? -k * 0.7 : 0.0}, {std::max(40.0, 330 - L0 - arc - 50), 0}};
  } else {
    const double k = r.p(0.5) ? (r.p(0.5) ? 1 : -1) / r.u(500, 2000) : 0.0;
    pieces = {{330, k}};
  }
  RoadOpts o;
  const double kn = r.u();
  o.nf = std::max(nf_min, kn < 0.45 ? 1 : (kn < 0.85 ? 2 : 3));
  o.nb = std::max(1, std::min(o.nf, r.p(0.7) ? o.nf : o.nf - 1));
  o.lane_w = r.u(3.3, 3.8);
  o.speed_mps = o.nf == 1 ? r.u(10, 14) : r.u(12, 17);
  o.parking_right = r.p(0.35);
  o.parking_left = !o.parking_right && r.p(0.1);
  o.walk_w = r.u(2.5, 4.0);
  Polyline ref = make_reference({-110, 0, 0}, pieces, 15.0, 2.0);
  RoadScn rs;
  rs.road = add_road(su.net, ref, o, r);
  rs.limit = o.speed_mps;
  return rs;
}

void road_background(Setup& su, Rng& r, const RoadScn& rs, int ego_lane, int avoid_lane, double avoid_from,
                     double avoid_to, bool follower) {
  const Road& rd = rs.road;
  const Actor ego = su.actors[0];  // a copy: push_back below reallocates
  // Oncoming.
  for (int n = r.i(0, 4); n > 0; --n) {
    const std::string& id = rd.bwd[r.i(0, (int)rd.bwd.size() - 1)];
    Path p = make_path(su.net, {id});
    const double s = r.u(20, p.length - 80);
    if (!free_at(su, p, s, 25)) continue;
    add_car(su, r, p, s, rs.limit * r.u(0.7, 1.0), rs.limit * r.u(0.8, 1.05));
  }
  // Same direction, other lanes.
  for (int n = r.i(0, 2); n > 0 && rd.fwd.size() > 1; --n) {
    int k = r.i(0, (int)rd.fwd.size() - 1);
    if (k == ego_lane) continue;
    Path p = make_path(su.net, {rd.fwd[k]});
    const double s = ego.s + r.u(-35, 90);
    if (s < 5 || s > p.length - 100) continue;
    if (k == avoid_lane && s > avoid_from - 15 && s < avoid_to + 30) continue;
    if (!free_at(su, p, s, 14)) continue;
    add_car(su, r, p, s, rs.limit * r.u(0.7, 0.95), rs.limit * r.u(0.75, 1.0));
  }
  if (follower && r.p(0.4)) {
    const double s = ego.s - r.u(12, 25);
    if (s > 5 && free_at(su, ego.path, s, 10)) add_car(su, r, ego.path, s, ego.v, ego.v0 * 1.05);
  }
  // Parked cars.
  for (auto& cp : su.net.map.carparks) {
    (void)cp;
  }
  if (rd.opts.parking_right || rd.opts.parking_left) {
    const double lat = rd.opts.parking_right ? -(rd.opts.nf * rd.opts.lane_w + 0.5 + 1.2) : (rd.opts.nb * rd.opts.lane_w + 0.5 + 1.2);
    const Path ref = path_from_line(rd.ref);
    double s = r.u(40, 70);
    for (int n = r.i(2, 7); n > 0 && s < ref.length - 20; --n) {
      Pose2 p = ref.pose(s);
      Actor tmp;
      vehicle_dims(r, tmp);
      tmp.length = std::min(tmp.length, 5.2), tmp.width = std::min(tmp.width, 2.0), tmp.height = std::min(tmp.height, 2.0);
      const double h = rd.opts.parking_right ? p.heading : geom::wrap_angle(p.heading + M_PI);
      add_static(su, AgentType::Vehicle, {p.x - lat * std::sin(p.heading), p.y + lat * std::cos(p.heading), h},
                 tmp.length, tmp.width, tmp.height);
      s += tmp.length + r.u(1.5, 20);
    }
  }
  // Pedestrians on walkways.
  const Path ref = path_from_line(rd.ref);
  for (int n = r.i(0, 5); n > 0; --n) {
    const bool right = r.p(0.5);
    if ((right && !rd.opts.walk_right) || (!right && !rd.opts.walk_left)) continue;
    const double lat = right ? -(rd.right_w + rd.opts.walk_w * r.u(0.5, 0.85)) : (rd.left_w + rd.opts.walk_w * r.u(0.5, 0.85));
    const double s = r.u(90, 220);
    const bool fwd = r.p(0.5);
    Polyline line = lane_offset_line(ref, fwd ? s : s - 30, fwd ? s + 30 : s, lat);
    if (!fwd) line = geom::reversed(line);
    add_ped(su, r, line, r.p(0.2) ? 0.0001 : r.u(0.9, 1.6), -10);
  }
}

Actor make_ego(const Path& p, double s, double v, double v0) {
  Actor e;
  e.kind = Actor::Ego;
  e.token = "ego";
  e.path = p, e.has_path = true;
  e.s = s, e.v = v, e.v0 = v0;
  e.length = kEgo.length_m(), e.width = kEgo.width_m, e.height = kEgo.height_m;
  e.T = 1.5, e.amax = 1.4, e.b = 2.0, e.s0 = 2.5, e.alat = 1.8;
  return e;
}

// When the expert notices the scenario's hazard: around the current frame (t = 0), so that the
// status at t = 0 mostly shows the ego before its reaction.
double aware_time(Rng& r) { return r.u(-0.4, 0.6); }

// Distance the ego covers from t = -1.5 until it reacts (cruising, gaining speed towards the
// limit at up to 1.4 m/s^2) plus a comfortable (2.2 m/s^2) stop from that speed.
double reaction_room(double v, double limit, double t_react) {
  const double dt = t_react - kT0;
  const double v_react = std::min(limit, v + 1.4 * dt);
  return dt * 0.5 * (v + v_react) + v_react * v_react / (2 * 2.2);
}

// The scenario's hazard: 1-3 stopped cars in a row on `lane`, the first one's rear `s` metres
// along it, 2-4 m apart.
void add_stopped_queue(Setup& su, Rng& r, const Path& lane, double s) {
  for (int n = r.i(1, 3); n > 0; --n) {
    Actor& c = add_car(su, r, lane, s + 2.5, 0, 0);
    c.s = s + c.length / 2;
    c.hazard = true;
    s = c.s + c.length / 2 + r.u(2, 4);
  }
}

// Scenery: 1-3 stopped cars, 2-5 m apart, from `s` on the lane beside the ego's (the one to its
// left, or to its right from the leftmost lane).
void add_jammed_neighbour_lane(Setup& su, Rng& r, const Road& rd, int ego_lane, double s) {
  const Path lane = make_path(su.net, {rd.fwd[ego_lane == 0 ? 1 : ego_lane - 1]});
  for (int n = r.i(1, 3); n > 0; --n) {
    Actor& c = add_car(su, r, lane, s, 0, 0);
    c.s = s + c.length / 2;
    s = c.s + c.length / 2 + r.u(2, 5);
  }
}

// What a road scenario kind's set-up reads (the road, the ego's lane and start) and sets (the
// ego's speed and path, the lane the background traffic must keep clear): one function per kind,
// called in the generator's fixed order so that a seed draws the same numbers as before.
struct RoadKind {
  Setup& su;
  Rng& r;
  const RoadScn& rs;
  const Road& rd;
  const Path& lane;
  Path& epath;
  const int ego_lane;
  const bool lc_obstacle;
  const double s_e;
  double& v_e;
  int& avoid_lane;
  double& avoid_from;
  double& avoid_to;
};

// A lead car ahead at a headway, braking with probability 0.6.
void road_car_following(RoadKind& k) {
  auto& [su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to] = k;
  v_e = rs.limit * r.u(0.5, 0.9);
  const double vl = std::max(3.0, v_e + r.u(-2.0, 1.5));
  const double gap = r.u(10, 30) + vl * 0.8;
  su.actors.push_back(make_ego(epath, s_e, v_e, rs.limit));
  Actor& lead = add_car(su, r, lane, s_e + kEgo.front_length_m + gap + 2.5, vl, vl * r.u(1.0, 1.15));
  if (r.p(0.6)) {
    lead.brake_t = r.u(-1.0, 2.5);
    lead.brake_decel = r.u(1.5, 3.5);
    lead.brake_v = r.p(0.4) ? 0.0 : vl * r.u(0.2, 0.6);
    lead.v0 = lead.brake_v;
  }
}

// A stopped queue the ego notices late; sometimes the neighbour lane is jammed too.
void road_stopped_lead(RoadKind& k) {
  auto& [su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to] = k;
  // The ego notices the queue at aware_t, D_react metres from it (front to rear), with room to
  // stop comfortably from the speed it has gained by then.
  v_e = std::min(rs.limit * r.u(0.5, 0.95), 13.0);
  const double t_react = aware_time(r);
  const double D = r.u(10, 30) + reaction_room(v_e, rs.limit, t_react);
  su.actors.push_back(make_ego(epath, s_e, v_e, rs.limit));
  su.actors[0].aware_t = t_react;
  add_stopped_queue(su, r, lane, s_e + kEgo.front_length_m + D);
  if (rd.fwd.size() > 1 && r.p(0.5))
    add_jammed_neighbour_lane(su, r, rd, ego_lane, s_e + kEgo.front_length_m + D + r.u(-15, 5));
}

// A static obstacle in the lane (cones, barriers, a broken-down car, debris), passed by a lane change when the road has two lanes.
void road_obstacle(RoadKind& k) {
  auto& [su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to] = k;
  const double D = r.u(55, 80);
  v_e = std::min(rs.limit * r.u(0.5, 0.9), 12.0);
  const double s_obs = s_e + kEgo.front_length_m + D;
  if (lc_obstacle) {
    const int k2 = ego_lane > 0 ? ego_lane - 1 : ego_lane + 1;
    Path other = make_path(su.net, {rd.fwd[k2]});
    const double len = std::max(30.0, 3.5 * v_e);  // peak lateral acceleration ~1.7 m/s^2
    const double s_lc = s_obs - 14 - len - kEgo.front_length_m;
    epath = blend_paths(lane, other, s_lc, len);
    avoid_lane = k2, avoid_from = s_e - 40, avoid_to = s_obs + 60;
  }
  su.actors.push_back(make_ego(epath, s_e, v_e, rs.limit));
  const double kind_o = r.u();
  auto at = [&](double ds, double lat) {
    Pose2 q = lane.pose(s_obs + ds);
    return Pose2{q.x - lat * std::sin(q.heading), q.y + lat * std::cos(q.heading), q.heading};
  };
  if (kind_o < 0.35) {  // cone taper
    const int n = r.i(4, 7);
    for (int i = 0; i < n; ++i) {
      const double lat = -1.2 + 2.4 * (ego_lane > 0 ? (double)i / (n - 1) : 1.0 - (double)i / (n - 1));
      add_static(su, AgentType::TrafficCone, at(i * 2.0, lat), 0.4, 0.4, 0.75);
    }
    for (int i = 0; i < 3; ++i) add_static(su, AgentType::TrafficCone, at(n * 2.0 + i * 4.0, 0.0), 0.4, 0.4, 0.75);
  } else if (kind_o < 0.6) {  // barriers across the lane
    add_static(su, AgentType::Barrier, at(0, 0.6), 1.0, 0.5, 1.0);
    add_static(su, AgentType::Barrier, at(0.2, -0.6), 1.0, 0.5, 1.0);
    if (r.p(0.5)) add_static(su, AgentType::CzoneSign, at(-3.0, 0.0), 0.5, 0.6, 1.6);
  } else if (kind_o < 0.85) {  // broken-down vehicle
    Actor tmp;
    vehicle_dims(r, tmp);
    add_static(su, AgentType::Vehicle, at(tmp.length / 2 + 0.5, r.u(-0.2, 0.2)), tmp.length, tmp.width, tmp.height);
    if (r.p(0.5)) add_static(su, AgentType::TrafficCone, at(-3.0, 0.0), 0.4, 0.4, 0.75);
  } else {  // debris
    add_static(su, AgentType::GenericObject, at(0.5, r.u(-0.5, 0.5)), r.u(0.8, 1.5), r.u(0.8, 1.5), r.u(0.4, 1.0));
    add_static(su, AgentType::TrafficCone, at(-2.5, 0.0), 0.4, 0.4, 0.75);
  }
}

// Pedestrians crossing on a crosswalk ahead.
void road_pedestrian_crossing(RoadKind& k) {
  auto& [su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to] = k;
  v_e = std::min(rs.limit * r.u(0.5, 0.85), 11.0);
  const double t_react = aware_time(r);
  const double D = r.u(12, 35) + reaction_room(v_e, rs.limit, t_react);
  su.actors.push_back(make_ego(epath, s_e, v_e, rs.limit));
  su.actors[0].aware_t = t_react;
  const Path ref = path_from_line(rd.ref);
  const double s_cw = geom::project(rd.ref, {lane.pose(s_e + kEgo.front_length_m + D).x, lane.pose(s_e + kEgo.front_length_m + D).y}).s;
  const double hw = 2.0;
  geom::Ring cw;
  for (auto [ds, lat] : std::vector<std::pair<double, double>>{{-hw, -rd.right_w}, {hw, -rd.right_w}, {hw, rd.left_w}, {-hw, rd.left_w}}) {
    Pose2 q = ref.pose(s_cw + ds);
    cw.push_back({q.x - lat * std::sin(q.heading), q.y + lat * std::cos(q.heading)});
  }
  su.net.map.crosswalks.push_back({su.net.new_id("crosswalk"), cw});
  const bool from_right = r.p(0.6);
  const int n = r.i(1, 3);
  const double t_first = r.u(-1.5, 0.3);
  for (int i = 0; i < n; ++i) {
    const double ds = r.u(-1.3, 1.3);
    Pose2 q = ref.pose(s_cw + ds);
    const double l0 = -(rd.right_w + 1.2), l1 = rd.left_w + 1.2;
    Vec2 a{q.x - l0 * std::sin(q.heading), q.y + l0 * std::cos(q.heading)};
    Vec2 b{q.x - l1 * std::sin(q.heading), q.y + l1 * std::cos(q.heading)};
    Polyline line = from_right ? Polyline{a, b} : Polyline{b, a};
    add_ped(su, r, line, r.u(1.0, 1.6), t_first + i * r.u(0.3, 1.2));
    su.actors.back().hazard = true;
  }
}

// Creeping in dense traffic: the traffic ahead stopped or moved off.
void road_stop_and_go(RoadKind& k) {
  auto& [su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to] = k;
  // Creeping in dense traffic (1.5-2.7 m/s). Either the traffic ahead has stopped (a queue a few
  // metres ahead: stop behind it) or it has moved off (its last car 35-60 m ahead: pull away to
  // the limit). The ego holds its creeping speed until aware_t in both, so the status at t = 0
  // is drawn the same way for both and only the cameras tell them apart: a blind planner can
  // only hedge between stopping and going, which costs it either a collision or the progress.
  // The reaction starts after t = 0 here (not around it as in the other hazard kinds), so that
  // the acceleration at t = 0 is ~0 for both; stopping is more often kept by the curation
  // (constant velocity fails it at any creep speed, pulling away only below ~3 m/s), hence 40%.
  v_e = r.u(1.5, 2.7);
  const double t_react = r.u(0.0, 0.6);
  const bool stopped = r.p(0.4);
  su.actors.push_back(make_ego(epath, s_e, v_e, rs.limit));
  su.actors[0].aware_t = t_react;
  su.actors[0].v0_before_aware = v_e;
  const double s_front = s_e + kEgo.front_length_m;
  if (stopped) {
    const double D = r.u(3, 8) + reaction_room(v_e, v_e, t_react);
    add_stopped_queue(su, r, lane, s_front + D);
  } else {
    const double vl = rs.limit * r.u(0.7, 0.95);
    add_car(su, r, lane, s_front + r.u(35, 60), vl, rs.limit);
  }
  if (rd.fwd.size() > 1 && r.p(0.5))  // the neighbour lane is jammed in both
    add_jammed_neighbour_lane(su, r, rd, ego_lane, s_front + r.u(-5, 15));
}

// The open road, sometimes a car far ahead.
void road_lane_follow(RoadKind& k) {
  auto& [su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to] = k;
  su.actors.push_back(make_ego(epath, s_e, v_e, rs.limit));
  if (r.p(0.4)) add_car(su, r, lane, s_e + r.u(45, 80), rs.limit * r.u(0.8, 1.0), rs.limit);
}

void scn_road(Setup& su, Rng& r, const std::string& kind) {
  const bool curvy = kind == "lane_follow" ? r.p(0.75) : (kind == "car_following" ? r.p(0.35) : r.p(0.15));
  const bool lc_obstacle = kind == "obstacle" && r.p(0.75);
  RoadScn rs = make_road(su, r, curvy, lc_obstacle ? 2 : 1, kind == "lane_follow" ? 1.0 : 0.6);
  const Road& rd = rs.road;
  const int ego_lane = r.i(0, (int)rd.fwd.size() - 1);
  Path lane = make_path(su.net, {rd.fwd[ego_lane]});
  su.route_ids = {rd.fwd[ego_lane]};
  double s_e = 100 + r.u(-8, 8);
  double v_e = rs.limit * r.u(0.6, 1.0);
  int avoid_lane = -1;
  double avoid_from = 0, avoid_to = 0;
  Path epath = lane;
  RoadKind k{su, r, rs, rd, lane, epath, ego_lane, lc_obstacle, s_e, v_e, avoid_lane, avoid_from, avoid_to};
  if (kind == "car_following") road_car_following(k);
  else if (kind == "stopped_lead") road_stopped_lead(k);
  else if (kind == "obstacle") road_obstacle(k);
  else if (kind == "pedestrian_crossing") road_pedestrian_crossing(k);
  else if (kind == "stop_and_go") road_stop_and_go(k);
  else road_lane_follow(k);
  road_background(su, r, rs, ego_lane, avoid_lane, avoid_from, avoid_to, true);
}

// ---------- junction scenarios ----------
enum class JunctionMode { Approach, Waiting, TurnsGreen, JustGreen };

// A junction scenario's layout: the junction, the ego's movement and where it starts.
struct JunctionScn {
  JunctionOpts jo;
  Junction j;
  int turn = 0;    // 0 straight, 1 left, 3 right (exit arm)
  int lane_k = 0;  // the ego's incoming lane on arm 2
  // Where the ego is at t = -1.5 relative to the stop line.
  // TurnsGreen: waiting at a red light that turns green within the 4 s horizon, so a plan that
  // leaves at once runs the red (NAVSIM v2's TLC) while the expert waits for it.
  JunctionMode mode = JunctionMode::Approach;
  Path ep;         // the ego's path
  double s_line = 0, s_e = 0, v_e = 0;
};

// The junction, the ego on its movement and the light phases. (Random draws in the order the
// catalogue has always made them: changing it changes every junction scene of a seed.)
JunctionScn junction_setup(Setup& su, Rng& r, const std::string& kind) {
  JunctionScn x;
  JunctionOpts& jo = x.jo;
  jo.main_lanes = r.i(1, 3) == 3 ? 3 : r.i(1, 2);
  jo.cross_lanes = r.i(1, 2);
  jo.lane_w = r.u(3.3, 3.7);
  jo.speed_mps = r.u(11, 15);
  int& turn = x.turn;
  if (kind == "turn_left") turn = 1;
  else if (kind == "turn_right") turn = 3;
  else if (kind == "intersection_straight") turn = 0;
  else turn = r.p(0.7) ? 0 : (r.p(0.5) ? 1 : 3);
  if (r.p(0.3)) {
    // T junction: drop an arm the ego does not use.
    std::vector<int> opts;
    for (int a : {0, 1, 3})
      if (a != turn) opts.push_back(a);
    jo.missing_arm = opts[r.i(0, (int)opts.size() - 1)];
  }
  JunctionMode& mode = x.mode;
  double d_line;  // ego front -> stop line at t = -1.5
  double& v_e = x.v_e;
  if (kind == "red_light") {
    const double m = r.u();
    mode = m < 0.55 ? JunctionMode::Approach : (m < 0.68 ? JunctionMode::Waiting : (m < 0.8 ? JunctionMode::TurnsGreen : JunctionMode::JustGreen));
  }
  double t_react = -1e9;
  if (mode == JunctionMode::Approach && kind == "red_light") {
    // The ego notices the red light (and any queue at it) at t_react.
    v_e = r.u(5, 11);
    t_react = aware_time(r);
    d_line = r.u(4, 20) + reaction_room(v_e, jo.speed_mps, t_react);
  } else if (mode == JunctionMode::Approach) {
    d_line = r.u(2, 22);
    v_e = std::min(r.u(5, 11), std::sqrt(2 * 2.2 * std::max(d_line - 4, 1.0)));
  } else {
    d_line = r.u(1.0, 1.4);  // where IDM holds the ego before the line
    v_e = 0;
  }
  x.j = add_junction(su.net, {0, 0}, jo, r);
  const Junction& j = x.j;
  Net& net = su.net;
  const Road& a2 = j.arms[2];
  const int nin = (int)a2.bwd.size();
  x.lane_k = turn == 1 ? 0 : (turn == 3 ? nin - 1 : r.i(0, std::min(nin, (int)j.arms[0].fwd.size()) - 1));
  std::string conn = junction_connector(j, 2, x.lane_k, turn == 0 ? 0 : turn);
  if (conn.empty()) throw Error("world: junction without the ego's connector");
  std::string out = net.map.find_connector(conn)->to_lane_id;
  su.route_ids = {a2.bwd[x.lane_k], conn, out};
  x.ep = make_path(net, su.route_ids);
  x.s_line = x.ep.pieces[1].first;
  x.s_e = x.s_line - kEgo.front_length_m - d_line;
  su.actors.push_back(make_ego(x.ep, x.s_e, v_e, jo.speed_mps));
  su.actors[0].aware_t = t_react;
  // Lights.
  if (kind == "red_light") {
    if (mode == JunctionMode::JustGreen) su.lights.g0 = r.u(-1.3, -0.3), su.lights.g1 = 100;
    else if (mode == JunctionMode::TurnsGreen) su.lights.g0 = r.u(0.8, 3.0), su.lights.g1 = 100, su.lights.cross_red_throughout = true;
    else su.lights.g0 = 100, su.lights.g1 = 101;
  } else {
    su.lights.g0 = -100, su.lights.g1 = 100;
  }
  return x;
}

// A queue ahead of an approaching ego at a red light (the hazard the cameras must show).
void add_red_light_queue(Setup& su, Rng& r, const std::string& kind, const JunctionScn& x) {
  const JunctionOpts& jo = x.jo;
  if (kind == "red_light" && x.mode == JunctionMode::Approach && r.p(0.4)) {
    double s = x.s_line - 1.5;
    for (int n = r.i(1, 2); n > 0; --n) {
      Actor& c = add_car(su, r, x.ep, s, 0, jo.speed_mps);
      c.s = s - c.length / 2;
      c.hazard = true;
      if (c.s - c.length / 2 < x.s_e + kEgo.front_length_m + 12.0) {  // keep room for the ego to stop behind
        su.actors.pop_back();
        break;
      }
      s = c.s - c.length / 2 - r.u(2.0, 3.5);
    }
  }
}

// Cars on the other incoming lanes of the ego's arm.
void add_neighbour_lane_cars(Setup& su, Rng& r, const std::string& kind, const JunctionScn& x) {
  const Junction& j = x.j;
  const JunctionOpts& jo = x.jo;
  const Net& net = su.net;
  const Road& a2 = j.arms[2];
  const int nin = (int)a2.bwd.size();
  for (int k = 0; k < nin; ++k) {
    if (k == x.lane_k || !r.p(0.5)) continue;
    auto it = net.succ.find(a2.bwd[k]);
    if (it == net.succ.end() || it->second.empty()) continue;
    const std::string c2 = it->second[r.i(0, (int)it->second.size() - 1)];
    Path p = make_path(net, {a2.bwd[k], c2, net.map.find_connector(c2)->to_lane_id});
    const double sl = p.pieces[1].first;
    if (kind == "red_light" && x.mode != JunctionMode::JustGreen) {
      add_car(su, r, p, sl - 4.0, 0, jo.speed_mps);
    } else if (x.mode == JunctionMode::Approach) {
      const double s = x.s_e + r.u(-25, 30);
      if (s > 5 && s < sl - 6) add_car(su, r, p, s, std::max(x.v_e, 4.0), jo.speed_mps);
    }
  }
}

// Cross traffic (arms 1 and 3) and oncoming (arm 0): queued at red, flowing at green.
void add_cross_and_oncoming_traffic(Setup& su, Rng& r, const std::string& kind, const JunctionScn& x) {
  const Junction& j = x.j;
  const JunctionOpts& jo = x.jo;
  const Net& net = su.net;
  const bool cross_green = !su.lights.red(1, 0.0);  // phase 1 (cross traffic) green now
  for (int a : {1, 3, 0}) {
    if (!j.present[a]) continue;
    const Road& ra = j.arms[a];
    for (int k = 0; k < (int)ra.bwd.size(); ++k) {
      const int straight = (a + 2) % 4;
      const int right = (a + 1) % 4;
      int exit = j.present[straight] ? straight : right;
      if (a == 0 && x.turn == 1 && exit == straight && r.p(0.5)) continue;
      std::string c2 = junction_connector(j, a, k, exit);
      if (c2.empty()) c2 = junction_connector(j, a, k, right);
      if (c2.empty()) continue;
      Path p = make_path(net, {ra.bwd[k], c2, net.map.find_connector(c2)->to_lane_id});
      const double sl = p.pieces[1].first;
      const bool green = (a % 2 == 0) ? !su.lights.red(0, 0.0) : cross_green;
      if (!green) {
        // Queue at the red light.
        double s = sl - 1.5;
        for (int n = r.i(0, 2); n > 0; --n) {
          Actor& c = add_car(su, r, p, s, 0, jo.speed_mps);
          c.s = s - c.length / 2;
          s = c.s - c.length / 2 - r.u(2.0, 4.0);
        }
      } else {
        double s = sl + r.u(-70, 10);
        for (int n = r.i(0, 2); n > 0; --n) {
          if (s < 5) break;
          if (a == 0 && x.turn == 1) s = std::min(s, sl - 70);  // oncoming stays clear of a left turn
          if (s < 5) break;
          add_car(su, r, p, s, jo.speed_mps * r.u(0.6, 0.9), jo.speed_mps * r.u(0.8, 1.0));
          s -= r.u(22, 40);
        }
      }
    }
  }
}

// Pedestrians crossing the exit arm's crosswalk while the ego turns: it has to yield.
void add_turn_pedestrians(Setup& su, Rng& r, const std::string& kind, const JunctionScn& x) {
  const Junction& j = x.j;
  if ((kind == "turn_left" || kind == "turn_right") && r.p(0.35)) {
    const int ex = x.turn;
    const Road& re = j.arms[ex];
    const double h = j.heading[ex];
    const Vec2 u{std::cos(h), std::sin(h)}, n{-std::sin(h), std::cos(h)};
    const bool from_right = r.p(0.5);
    for (int i = r.i(1, 2); i > 0; --i) {
      const double along = j.mouth - r.u(2.2, 3.3);
      const Vec2 a = j.center + along * u + (-(re.right_w + 1.5)) * n;
      const Vec2 b = j.center + along * u + (re.left_w + 1.5) * n;
      add_ped(su, r, from_right ? Polyline{a, b} : Polyline{b, a}, r.u(1.0, 1.5), r.u(-1.5, 1.5));
    }
  }
}

// A follower behind the ego and pedestrians on the walkways (not crossing).
void add_junction_background(Setup& su, Rng& r, const std::string& kind, const JunctionScn& x) {
  const Junction& j = x.j;
  const JunctionOpts& jo = x.jo;
  // Follower behind the ego.
  if (r.p(0.35) && x.s_e > 30) add_car(su, r, x.ep, x.s_e - r.u(10, 20), x.v_e, jo.speed_mps);
  // Pedestrians on walkways, not crossing.
  for (int n = r.i(0, 4); n > 0; --n) {
    int a = r.i(0, 3);
    if (!j.present[a]) continue;
    const Road& ra = j.arms[a];
    const Path ref = path_from_line(ra.ref);
    const bool right = r.p(0.5);
    const double lat = right ? -(ra.right_w + 2.0) : (ra.left_w + 2.0);
    const double s = r.u(15, 60);
    Polyline line = lane_offset_line(ref, s, s + 30, lat);
    if (r.p(0.5)) line = geom::reversed(line);
    add_ped(su, r, line, r.u(0.9, 1.5), -10);
  }
}

void scn_junction(Setup& su, Rng& r, const std::string& kind) {
  const JunctionScn x = junction_setup(su, r, kind);
  add_red_light_queue(su, r, kind, x);
  add_neighbour_lane_cars(su, r, kind, x);
  add_cross_and_oncoming_traffic(su, r, kind, x);
  add_turn_pedestrians(su, r, kind, x);
  add_junction_background(su, r, kind, x);
}

}  // namespace

// ---------- validation ----------
ExpertCheck check_run(const Setup& su, const std::vector<StepRecord>& rec, const geom::Prepared& drivable) {
  ExpertCheck c;
  for (size_t k = 0; k < rec.size(); ++k) {
    const StepRecord& r = rec[k];
    geom::OrientedBox eb = geom::ego_box(r.ego_rear);
    for (auto& p : geom::box_corners(eb))
      if (!drivable.covers_point(p)) {
        c.ok = false;
        c.why = "ego off drivable area at step " + std::to_string(k);
        return c;
      }
    geom::Ring er = geom::box_ring(eb);
    for (size_t i = 1; i < su.actors.size(); ++i) {
      const Actor& a = su.actors[i];
      const Pose2& ac = r.center[i];
      if (std::hypot(ac.x - eb.center.x, ac.y - eb.center.y) > 3.0 + a.length / 2 + a.width / 2) continue;
      if (geom::rings_intersect(er, geom::box_ring({ac, a.length, a.width}))) {
        c.ok = false;
        c.why = "ego collides with " + a.token + " at step " + std::to_string(k);
        return c;
      }
    }
    if (k >= 5 && std::abs(r.ego_a - rec[k - 5].ego_a) > 2.0) {  // 4 m/s^3 over 0.5 s
      c.ok = false;
      c.why = "jerk limit at step " + std::to_string(k);
      return c;
    }
    if (r.ego_a < -4.0 || r.ego_a > 2.0 || std::abs(r.ego_v * r.ego_v * r.ego_kappa) > 4.0 ||
        std::abs(r.ego_v * r.ego_kappa) > 0.9) {
      c.ok = false;
      c.why = "comfort limit at step " + std::to_string(k);
      return c;
    }
  }
  // A scene must show the expert doing something sensible: not standing still for no reason.
  return c;
}

namespace {
double q3(double v) { return std::round(v * 1000.0) / 1000.0; }
double q6(double v) { return std::round(v * 1e6) / 1e6; }
void quantize(std::vector<Vec2>& v) {
  for (auto& p : v) p.x = q3(p.x), p.y = q3(p.y);
}
void quantize(Pose2& p) { p.x = q3(p.x), p.y = q3(p.y), p.heading = q6(p.heading); }

// Snapping to millimetres can fold a near-degenerate vertex run over itself (the inner offset of
// a tight connector near its ends), and NAVSIM refuses a self-intersecting polygon: such a
// connector gets its centreline's corridor, and a roadblock connector the union of its
// (repaired) connectors, both snapped again.
void repair_snapped_polygons(scene::Map& m) {
  auto bad = [](const geom::Ring& r) { return !geom::ring_problem(r, false).empty(); };
  for (auto& l : m.lane_connectors) {
    if (!bad(l.polygon) || l.left_boundary.empty() || l.right_boundary.empty()) continue;
    const double half = 0.5 * geom::dist(l.left_boundary.front(), l.right_boundary.front());
    l.polygon = geom::corridor_ring(l.centerline, half);
    quantize(l.polygon);
  }
  for (auto& r : m.roadblock_connectors) {
    if (!bad(r.polygon)) continue;
    std::vector<geom::Ring> parts;
    for (auto& id : r.lane_connector_ids)
      if (auto* lc = m.find_connector(id)) parts.push_back(lc->polygon);
    geom::Ring outline = geom::union_outline(parts);
    if (outline.empty()) continue;
    r.polygon = std::move(outline);
    quantize(r.polygon);
  }
}

void quantize_scene(scene::Scene& s) {
  for (auto& e : s.ego) quantize(e.rear_axle);
  for (auto& f : s.agent_frames)
    for (auto& a : f.agents) {
      quantize(a.box.center);
      a.box.length = q3(a.box.length), a.box.width = q3(a.box.width), a.height = q3(a.height);
      a.vx = q3(a.vx), a.vy = q3(a.vy);
    }
  auto& m = s.map;
  for (auto& l : m.lanes) quantize(l.centerline), quantize(l.left_boundary), quantize(l.right_boundary), quantize(l.polygon);
  for (auto& l : m.lane_connectors)
    quantize(l.centerline), quantize(l.left_boundary), quantize(l.right_boundary), quantize(l.polygon);
  for (auto& r : m.roadblocks) quantize(r.polygon);
  for (auto& r : m.roadblock_connectors) quantize(r.polygon);
  for (auto* v : {&m.intersections, &m.walkways, &m.crosswalks, &m.carparks, &m.stop_polygons})
    for (auto& a : *v) quantize(a.polygon);
  for (auto& k : m.markings) quantize(k.line);
  repair_snapped_polygons(m);
  scene::orient_ccw(m);
  quantize(s.route_centerline);
  for (auto& l : m.lanes)
    if (l.speed_limit_mps) l.speed_limit_mps = q3(*l.speed_limit_mps);
  for (auto& l : m.lane_connectors)
    if (l.speed_limit_mps) l.speed_limit_mps = q3(*l.speed_limit_mps);
}

geom::Polyline thin(const geom::Polyline& l, double step) { return geom::resample(l, step); }

}  // namespace

std::string hex_token(uint64_t v, const char* suffix) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", (unsigned long long)v);
  return std::string(hex) + suffix;
}

namespace {
// The ego's record at `step`; a step before the run (the -2.0 s history frame of the previous
// frame: the simulation starts at -1.5 s) is extrapolated back from the run's first step at
// constant acceleration (constant speed where that would reverse), straight along the heading.
StepRecord record_at(const Run& run, int step) {
  const int i = step - run.first;
  if (i >= 0) return run.rec->at((size_t)i);
  const StepRecord& r0 = run.rec->front();
  const double dt = -i * kDt;
  double a = r0.ego_a, v = r0.ego_v - a * dt;
  if (v < 0) a = 0, v = r0.ego_v;
  const double back = r0.ego_v * dt - 0.5 * a * dt * dt;
  StepRecord r = r0;
  r.ego_rear = {r0.ego_rear.x - back * std::cos(r0.ego_rear.heading), r0.ego_rear.y - back * std::sin(r0.ego_rear.heading),
                r0.ego_rear.heading};
  r.ego_v = v, r.ego_a = a;
  for (size_t j = 0; j < r.center.size(); ++j) r.center[j].x -= r.vx[j] * dt, r.center[j].y -= r.vy[j] * dt;
  return r;
}

}  // namespace

scene::Scene assemble_scene(const WorldConfig& cfg, const Run& run, int current, uint64_t seed, const std::string& token,
                            const std::string& kind, const std::string& weather) {
  const Setup& su = *run.su;
  scene::Scene s;
  s.token = token;
  // One log per episode: its frames (the scene, its previous frame) pair for EC, and scenes of
  // other episodes never do, whatever their start times.
  s.log_name = "prixworld_" + kind + "_" + hex_token(seed);
  s.scenario = kind;
  s.weather = weather;
  s.current_index = 3;
  s.frame_interval_s = 0.5;
  s.agent_rate_hz = cfg.agents_hz;
  const int agent_step = cfg.agents_hz == 10 ? 1 : 5;
  const int k0 = current - 15, k1 = current + 50;  // 4 history (1.5 s) + 10 future frames (5 s)
  for (int k = k0; k <= k1; k += agent_step) {
    const StepRecord sr = record_at(run, k);
    scene::AgentFrame f;
    f.t_s = (k - current) / 10.0;
    for (size_t j = 1; j < su.actors.size(); ++j) {
      const Actor& a = su.actors[j];
      const Pose2& c = sr.center[j];
      if (std::hypot(c.x - sr.ego_rear.x, c.y - sr.ego_rear.y) > 100) continue;
      scene::Agent ag;
      ag.token = a.token;
      ag.type = a.type;
      ag.box = {c, a.length, a.width};
      ag.height = a.height;
      ag.vx = scene::is_static_type(a.type) ? 0.0 : sr.vx[j];
      ag.vy = scene::is_static_type(a.type) ? 0.0 : sr.vy[j];
      f.agents.push_back(ag);
    }
    s.agent_frames.push_back(std::move(f));
  }
  s.map = su.net.map;
  s.map.name = "prixworld";
  const int64_t t_base = 1600000000000000LL + (int64_t)(seed % 100000000ULL) * 1000;
  for (int i = 0; i < 14; ++i) {
    const int k = k0 + i * 5;
    const StepRecord sr = record_at(run, k);
    scene::EgoState e;
    e.rear_axle = sr.ego_rear;
    // NAVSIM stores ego velocity / acceleration as float32.
    if (sr.driven) {
      e.vx = (double)(float)sr.ego_vx, e.vy = (double)(float)sr.ego_vy;
      e.ax = (double)(float)sr.ego_ax, e.ay = (double)(float)sr.ego_ay;
    } else {
      e.vx = (double)(float)sr.ego_v, e.vy = 0.0;
      e.ax = (double)(float)sr.ego_a, e.ay = (double)(float)(sr.ego_v * sr.ego_v * sr.ego_kappa);
    }
    e.time_us = t_base + (int64_t)k * 100000;
    s.ego.push_back(e);
    std::vector<scene::TrafficLight> tl;
    for (auto& [id, ph] : su.net.phase) tl.push_back({id, su.lights.red(ph, (k - kCurrentStep) / 10.0)});  // exact multiples of 0.5 s
    s.traffic_lights.push_back(std::move(tl));
  }
  // Route: roadblocks of the route lanes, and the lanes' baseline paths.
  for (auto& id : su.route_ids) {
    std::string rb;
    if (auto* l = s.map.find_lane(id)) rb = l->roadblock_id;
    else if (auto* c = s.map.find_connector(id)) rb = c->roadblock_connector_id;
    if (!rb.empty() && (s.route_roadblock_ids.empty() || s.route_roadblock_ids.back() != rb)) s.route_roadblock_ids.push_back(rb);
    for (auto& p : su.net.center.at(id))
      if (s.route_centerline.empty() || geom::dist(s.route_centerline.back(), p) > 0.05) s.route_centerline.push_back(p);
  }
  s.command = driving_command(s.route_centerline, s.current().rear_axle);
  s.cameras = make_camera_rig(cfg.camera_width, cfg.camera_height);
  return s;
}

geom::Pose2 episode_placement(uint64_t seed) {
  Rng g(mix_seed(seed, 77));
  const double x = g.u(-3000, 3000), y = g.u(-3000, 3000);
  return {x, y, g.u(-M_PI, M_PI)};
}

// Cameras (optionally without the hazard), thinned polylines, the episode's random placement in
// the global frame (one per seed, shared by all frames of the episode), millimetre snapping.
void finish_scene(scene::Scene& s, const WorldConfig& cfg, const Setup& su, const GenerateOptions& opt, uint64_t seed,
                  uint64_t render_seed) {
  if (opt.render && cfg.render) {
    if (opt.hide_hazards) {
      scene::Scene seen = s;  // what the cameras see: the scene without its hazard
      std::set<std::string> hidden;
      for (auto& a : su.actors)
        if (a.hazard) hidden.insert(a.token);
      for (auto& f : seen.agent_frames)
        f.agents.erase(std::remove_if(f.agents.begin(), f.agents.end(), [&](const scene::Agent& a) { return hidden.count(a.token) > 0; }),
                       f.agents.end());
      if (s.scenario == "red_light")
        for (auto& frame : seen.traffic_lights)
          for (auto& l : frame) l.red = false;
      render_cameras(seen, su.net, s.weather, render_seed);
      s.cameras = std::move(seen.cameras);
    } else {
      render_cameras(s, su.net, s.weather, render_seed);
    }
  }
  // Thin the stored polylines (2 m) to keep files small; polygons keep their vertices.
  for (auto& l : s.map.lane_connectors) l.centerline = thin(l.centerline, 1.0);
  for (auto& k : s.map.markings) k.line = thin(k.line, 2.0);
  s.route_centerline = thin(s.route_centerline, 1.0);
  transform_scene(s, episode_placement(seed));
  quantize_scene(s);
  s.command = driving_command(s.route_centerline, s.current().rear_axle);
}

// Drivable area = roadblocks + roadblock connectors + intersections + car parks.
geom::Prepared drivable_area(const Setup& su) {
  std::vector<geom::Ring> polys;
  for (auto& rb : su.net.map.roadblocks) polys.push_back(rb.polygon);
  for (auto& rb : su.net.map.roadblock_connectors) polys.push_back(rb.polygon);
  for (auto& a : su.net.map.intersections) polys.push_back(a.polygon);
  for (auto& a : su.net.map.carparks) polys.push_back(a.polygon);
  return geom::Prepared(geom::union_all(polys));
}

AcceptedSetup accepted_setup(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt) {
  Rng top(seed);
  std::string kind = opt.scenario, weather = opt.weather;
  if (kind.empty()) {
    std::vector<double> w;
    for (auto& [n, v] : cfg.scenario_weights) w.push_back(v);
    kind = cfg.scenario_weights[top.pick(w)].first;
  } else if (std::find(scenario_kinds().begin(), scenario_kinds().end(), kind) == scenario_kinds().end()) {
    throw Error("unknown scenario kind '" + kind + "'");
  }
  if (weather.empty()) {
    std::vector<double> w;
    for (auto& [n, v] : cfg.weather_weights) w.push_back(v);
    weather = cfg.weather_weights[top.pick(w)].first;
  } else if (std::find(weather_kinds().begin(), weather_kinds().end(), weather) == weather_kinds().end()) {
    throw Error("unknown weather '" + weather + "'");
  }
  const uint64_t base = top.next();
  std::string last_why;
  for (int attempt = 0; attempt < cfg.max_attempts; ++attempt) {
    Rng r(mix_seed(base, (uint64_t)attempt));
    AcceptedSetup a;
    Setup& su = a.setup;
    const bool junction = kind == "turn_left" || kind == "turn_right" || kind == "intersection_straight" || kind == "red_light";
    if (junction) scn_junction(su, r, kind);
    else scn_road(su, r, kind);
    a.initial_actors = su.actors;
    a.rec = simulate(su.actors, su.net, su.lights, 0, kSteps);
    ExpertCheck chk = check_run(su, a.rec, drivable_area(su));
    if (!chk.ok) {
      last_why = chk.why;
      if (std::getenv("PRIX_WORLD_DEBUG")) std::fprintf(stderr, "world: %s seed %llu attempt %d rejected: %s\n", kind.c_str(), (unsigned long long)seed, attempt, chk.why.c_str());
      continue;
    }
    a.kind = kind, a.weather = weather;
    a.render_seed = r.next();
    return a;
  }
  throw Error("world: no valid " + kind + " scene for seed " + std::to_string(seed) + " after " +
              std::to_string(cfg.max_attempts) + " attempts (last: " + last_why + ")");
}

Episode generate_episode(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt) {
  AcceptedSetup acc = accepted_setup(cfg, seed, opt);
  const Setup& su = acc.setup;
  const std::string& kind = acc.kind;
  const std::string& weather = acc.weather;
  const uint64_t render_seed = acc.render_seed;
  Episode ep;
  const Run run{&su, &acc.rec, 0};
  ep.scene = assemble_scene(cfg, run, kCurrentStep, seed, hex_token(seed), kind, weather);
  finish_scene(ep.scene, cfg, su, opt, seed, render_seed);
  if (!cfg.two_stage.enabled) return ep;
  // The simulation is causal: rerun from step 0 to the follow-ups' horizon, steps 0..kSteps
  // are the scene's. The actors' state at kPerturbStep seeds the follow-ups.
  std::vector<Actor> at_perturb = acc.initial_actors;
  std::vector<StepRecord> rec = simulate(at_perturb, su.net, su.lights, 0, kPerturbStep);
  {
    std::vector<Actor> on = at_perturb;
    std::vector<StepRecord> more = simulate(on, su.net, su.lights, kPerturbStep, kFollowupSteps);
    rec.insert(rec.end(), more.begin() + 1, more.end());
  }
  const Run full{&su, &rec, 0};
  ep.previous = assemble_scene(cfg, full, kCurrentStep - 5, seed, hex_token(mix_seed(seed, 1)), kind, weather);
  finish_scene(*ep.previous, cfg, su, opt, seed, mix_seed(render_seed, 1));
  const geom::Prepared drivable = drivable_area(su);
  // Follow-ups: the ego moved along its path by each offset at t = 2.0 s (traffic as it was then),
  // simulated on to 9.0 s; a run the expert check refuses (a collision, off-road) is left out.
  for (size_t f = 0; f < cfg.two_stage.followup_offsets_m.size(); ++f) {
    const double d = cfg.two_stage.followup_offsets_m[f];
    std::vector<Actor> actors = at_perturb;
    actors[0].s = std::clamp(actors[0].s + d, 0.0, actors[0].path.length);
    std::vector<StepRecord> frec = simulate(actors, su.net, su.lights, kPerturbStep, kFollowupSteps);
    if (!check_run(su, frec, drivable).ok) continue;
    const Run fr{&su, &frec, kPerturbStep};
    const uint64_t fs = mix_seed(seed, 100 + f);
    scene::Scene now = assemble_scene(cfg, fr, kFollowupStep, seed, hex_token(fs, "n"), kind, weather);
    scene::Scene prev = assemble_scene(cfg, fr, kFollowupStep - 5, seed, hex_token(mix_seed(fs, 1), "p"), kind, weather);
    finish_scene(now, cfg, su, opt, seed, mix_seed(render_seed, 100 + 2 * f));
    finish_scene(prev, cfg, su, opt, seed, mix_seed(render_seed, 101 + 2 * f));
    ep.followups.emplace_back(std::move(now), std::move(prev));
  }
  return ep;
}

scene::Scene generate_scene(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt) {
  if (!cfg.two_stage.enabled) return generate_episode(cfg, seed, opt).scene;
  WorldConfig one = cfg;
  one.two_stage.enabled = false;
  return generate_episode(one, seed, opt).scene;
}

}  // namespace prix::world
