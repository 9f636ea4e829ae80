#include "prix/eval/cases.h"

#include <openssl/evp.h>

#include <array>
#include <cmath>
#include <fstream>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/geom/se2.h"

namespace prix::eval {
using nlohmann::json;
namespace {

std::vector<json> objects_from_text(const std::string& text, const std::string& path) {
  std::vector<json> out;
  auto ends_with = [&](const std::string& suf) {
    return path.size() >= suf.size() && path.compare(path.size() - suf.size(), suf.size(), suf) == 0;
  };
  try {
    if (ends_with(".jsonl")) {
      std::istringstream is(text);
      std::string line;
      while (std::getline(is, line))
        if (line.find_first_not_of(" \t\r") != std::string::npos) out.push_back(json::parse(line));
    } else {
      json j = json::parse(text);
      if (j.is_array())
        for (auto& x : j) out.push_back(x);
      else
        out.push_back(j);
    }
  } catch (const json::exception& e) {
    throw FileError(path, std::string("invalid JSON: ") + e.what());
  }
  return out;
}

std::vector<json> load_objects(const std::string& path) { return objects_from_text(read_file(path), path); }

struct Ctx {
  const std::string& file;
  std::string where;
  [[noreturn]] void fail(const std::string& field, const std::string& msg) const {
    throw FileError(file, where + field + ": " + msg);
  }
  const json& get(const json& j, const std::string& key) const {
    if (!j.is_object() || !j.contains(key)) fail(key, "missing");
    return j.at(key);
  }
  double num(const json& j, const std::string& key) const {
    const json& v = get(j, key);
    if (!v.is_number()) fail(key, "not a number");
    return v.get<double>();
  }
  double num_or(const json& j, const std::string& key, double d) const {
    if (!j.contains(key) || j.at(key).is_null()) return d;
    return num(j, key);
  }
  std::string str(const json& j, const std::string& key) const {
    const json& v = get(j, key);
    if (v.is_string()) return v.get<std::string>();
    if (v.is_number_integer()) return std::to_string(v.get<long long>());
    fail(key, "not a string");
  }
  std::vector<geom::Vec2> pts(const json& j, const std::string& key) const {
    const json& v = get(j, key);
    if (!v.is_array()) fail(key, "not a list of points");
    std::vector<geom::Vec2> out;
    for (auto& p : v) {
      if (!p.is_array() || p.size() < 2 || !p[0].is_number() || !p[1].is_number()) fail(key, "bad point");
      out.push_back({p[0].get<double>(), p[1].get<double>()});
    }
    return out;
  }
  std::vector<std::string> ids(const json& j, const std::string& key) const {
    const json& v = get(j, key);
    if (!v.is_array()) fail(key, "not a list");
    std::vector<std::string> out;
    for (auto& x : v) out.push_back(x.is_string() ? x.get<std::string>() : std::to_string(x.get<long long>()));
    return out;
  }
  // A list of [x, y, heading] poses (`field` names it in errors).
  std::vector<geom::Pose2> poses(const json& v, const std::string& field) const {
    if (!v.is_array()) fail(field, "not a list of poses");
    std::vector<geom::Pose2> out;
    for (auto& p : v) {
      if (!p.is_array() || p.size() != 3 || !p[0].is_number() || !p[1].is_number() || !p[2].is_number())
        fail(field, "each pose must be [x, y, heading]");
      out.push_back({p[0].get<double>(), p[1].get<double>(), p[2].get<double>()});
    }
    return out;
  }
  std::optional<double> opt_num(const json& j, const std::string& key) const {
    if (!j.contains(key) || j.at(key).is_null()) return std::nullopt;
    return num(j, key);
  }
};

// SHA-1 of a string as 40 lowercase hex digits (OpenSSL).
std::string sha1_hex(const std::string& text) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(text.data(), text.size(), md, &len, EVP_sha1(), nullptr) != 1) throw Error("SHA-1 failed");
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += hex[md[i] >> 4];
    out += hex[md[i] & 15];
  }
  return out;
}

bool boolean(const Ctx& c, const json& v, const std::string& field) {
  if (!v.is_boolean()) c.fail(field, "must be true or false");
  return v.get<bool>();
}

scene::EgoState parse_ego_state(const Ctx& c, const json& e, const std::string& field) {
  if (!e.is_object()) c.fail(field, "must be an object");
  Ctx ec{c.file, c.where + field + "."};
  scene::EgoState s;
  s.rear_axle = {ec.num(e, "x"), ec.num(e, "y"), ec.num(e, "heading")};
  s.vx = ec.num_or(e, "vx", 0);
  s.vy = ec.num_or(e, "vy", 0);
  s.ax = ec.num_or(e, "ax", 0);
  s.ay = ec.num_or(e, "ay", 0);
  return s;
}

// The ego states at -2.0, -1.5, -1.0, -0.5 s: given in `ego_history` or extrapolated back from
// the next later state (straight along its heading, its ego-frame velocity and acceleration
// constant), as FORMAT.md of the v2.2 cases defines the default.
std::vector<scene::EgoState> ego_history(const Ctx& c, const json& j, const scene::EgoState& current) {
  constexpr int kN = 4;
  std::array<std::optional<scene::EgoState>, kN> given;  // index k: t = -(kN - k) * 0.5 s
  if (j.contains("ego_history")) {
    const json& h = j["ego_history"];
    if (!h.is_array()) c.fail("ego_history", "must be a list of states");
    for (auto& e : h) {
      double t = c.num(e, "t");
      int k = kN - static_cast<int>(std::lround(-t / 0.5));
      if (k < 0 || k >= kN || std::fabs(t + (kN - k) * 0.5) > 1e-9)
        c.fail("ego_history.t", "must be one of -0.5, -1.0, -1.5, -2.0 (got " + std::to_string(t) + ")");
      if (given[k]) c.fail("ego_history.t", "time " + std::to_string(t) + " given twice");
      given[k] = parse_ego_state(c, e, "ego_history[t=" + std::to_string(t).substr(0, 4) + "]");
    }
  }
  std::vector<scene::EgoState> out(kN);
  const scene::EgoState* later = &current;
  for (int k = kN - 1; k >= 0; --k) {
    if (given[k]) {
      out[k] = *given[k];
    } else {
      const double tau = -0.5;
      const scene::EgoState& n = *later;
      scene::EgoState s = n;
      s.vx = n.vx + n.ax * tau;
      s.vy = n.vy + n.ay * tau;
      if (s.vx < 0)
        c.fail("ego_history", "the default history would drive backwards at t = " + std::to_string(-(kN - k) * 0.5).substr(0, 4) +
                                  " s (vx + ax t < 0): give the history");
      const double dx = n.vx * tau + 0.5 * n.ax * tau * tau, dy = n.vy * tau + 0.5 * n.ay * tau * tau;
      const double ch = std::cos(n.rear_axle.heading), sh = std::sin(n.rear_axle.heading);
      s.rear_axle.x = n.rear_axle.x + ch * dx - sh * dy;
      s.rear_axle.y = n.rear_axle.y + sh * dx + ch * dy;
      out[k] = s;
    }
    out[k].time_us = current.time_us - static_cast<int64_t>(kN - k) * 500000;
    later = &out[k];
  }
  return out;
}

// `human_trajectory`: the logged future, 8-10 ego-frame poses 0.5 s apart, stored as the
// scene's future ego frames (NAVSIM's human trajectory is those frames' poses).
void append_human_future(const Ctx& c, const json& h, scene::Scene& s) {
  if (!h.is_object()) c.fail("human_trajectory", "must be an object {interval_s, poses}");
  if (std::fabs(c.num_or(h, "interval_s", 0.5) - 0.5) > 1e-9) c.fail("human_trajectory.interval_s", "must be 0.5");
  const json& list = c.get(h, "poses");
  if (!list.is_array() || list.size() < 8 || list.size() > 10) c.fail("human_trajectory.poses", "must hold 8 to 10 poses");
  const scene::EgoState cur = s.current();
  int k = 1;
  for (const geom::Pose2& p : c.poses(list, "human_trajectory.poses")) {
    scene::EgoState e;
    e.rear_axle = geom::to_global(cur.rear_axle, p);
    e.time_us = cur.time_us + static_cast<int64_t>(k++) * 500000;
    s.ego.push_back(e);
  }
}

void read_agents(const Ctx& c, const json& ag, scene::Scene& s) {
  s.agent_rate_hz = c.num(ag, "rate_hz");
  if (s.agent_rate_hz != 2 && s.agent_rate_hz != 10) c.fail("agents.rate_hz", "must be 2 or 10");
  int k = 0;
  for (auto& f : c.get(ag, "frames")) {
    scene::AgentFrame fr;
    fr.t_s = c.num(f, "t");
    if (std::fabs(fr.t_s - k / s.agent_rate_hz) > 1e-6)
      c.fail("agents.frames[" + std::to_string(k) + "].t", "must be k / rate_hz");
    for (auto& o : c.get(f, "objects")) {
      scene::Agent a;
      a.token = c.str(o, "token");
      try {
        a.type = scene::agent_type_from_name(c.str(o, "type"));
      } catch (const Error& err) {
        c.fail("agents.frames[" + std::to_string(k) + "].objects.type", err.what());
      }
      a.box.center = {c.num(o, "x"), c.num(o, "y"), c.num(o, "heading")};
      a.box.length = c.num(o, "length");
      a.box.width = c.num(o, "width");
      a.height = c.num_or(o, "height", 1.5);
      a.vx = c.num_or(o, "vx", 0);
      a.vy = c.num_or(o, "vy", 0);
      fr.agents.push_back(a);
    }
    s.agent_frames.push_back(std::move(fr));
    ++k;
  }
}

// `traffic_lights` with the optional 2 Hz `red_by_frame`: one status list per ego frame (history
// frames hold entry 0; frame current + j holds entry j, the last entry holding past the list).
void read_traffic_lights(const Ctx& c, const json& j, scene::Scene& s) {
  struct Light {
    std::string id;
    std::vector<bool> red;
  };
  std::vector<Light> lights;
  size_t frames = 1;
  if (j.contains("traffic_lights")) {
    if (!j["traffic_lights"].is_array()) c.fail("traffic_lights", "must be a list");
    for (auto& t : j["traffic_lights"]) {
      Light l;
      l.id = c.str(t, "lane_connector_id");
      bool red = t.contains("red") ? boolean(c, t["red"], "traffic_lights.red") : false;
      if (t.contains("red_by_frame")) {
        const json& r = t["red_by_frame"];
        if (!r.is_array() || r.empty()) c.fail("traffic_lights.red_by_frame", "must be a non-empty list of booleans");
        for (auto& v : r) l.red.push_back(boolean(c, v, "traffic_lights.red_by_frame"));
        if (l.red[0] != red) c.fail("traffic_lights.red_by_frame", "entry 0 must equal red (light " + l.id + ")");
      } else {
        l.red = {red};
      }
      frames = std::max(frames, l.red.size());
      lights.push_back(std::move(l));
    }
  }
  s.traffic_lights.assign(s.current_index + frames, {});
  for (size_t f = 0; f < s.traffic_lights.size(); ++f) {
    size_t jf = f > static_cast<size_t>(s.current_index) ? f - s.current_index : 0;
    for (auto& l : lights) s.traffic_lights[f].push_back({l.id, l.red[std::min(jf, l.red.size() - 1)]});
  }
}

void read_trajectory(const Ctx& c, const json& t, scene::Scene& s) {
  s.trajectory_interval_s = c.num_or(t, "interval_s", 0.5);
  s.trajectory = c.poses(c.get(t, "poses"), "trajectory.poses");
}

// The case's map: lanes, connectors, roadblocks (which give their lanes roadblock ids and lane
// indices), roadblock connectors, intersections, car parks.
scene::Map parse_case_map(const Ctx& c, const json& m) {
  scene::Map map;
  if (m.contains("map_name") && m["map_name"].is_string()) map.name = m["map_name"];
  auto arr = [&](const char* k) -> json {
    if (!m.contains(k)) return json::array();
    return m.at(k);
  };
  for (auto& l : arr("lanes")) {
    scene::Lane lane;
    lane.id = c.str(l, "id");
    lane.centerline = c.pts(l, "centerline");
    lane.polygon = c.pts(l, "polygon");
    lane.speed_limit_mps = c.opt_num(l, "speed_limit_mps");
    map.lanes.push_back(std::move(lane));
  }
  for (auto& l : arr("lane_connectors")) {
    scene::LaneConnector lc;
    lc.id = c.str(l, "id");
    lc.from_lane_id = c.str(l, "from_lane_id");
    lc.to_lane_id = c.str(l, "to_lane_id");
    lc.centerline = c.pts(l, "centerline");
    lc.polygon = c.pts(l, "polygon");
    lc.speed_limit_mps = c.opt_num(l, "speed_limit_mps");
    map.lane_connectors.push_back(std::move(lc));
  }
  for (auto& r : arr("roadblocks")) {
    scene::Roadblock rb;
    rb.id = c.str(r, "id");
    rb.lane_ids = c.ids(r, "lane_ids");
    rb.polygon = c.pts(r, "polygon");
    map.roadblocks.push_back(std::move(rb));
  }
  for (auto& r : arr("roadblock_connectors")) {
    scene::RoadblockConnector rb;
    rb.id = c.str(r, "id");
    rb.lane_connector_ids = c.ids(r, "lane_connector_ids");
    rb.from_roadblock_id = c.str(r, "from_roadblock_id");
    rb.to_roadblock_id = c.str(r, "to_roadblock_id");
    if (r.contains("intersection_id") && !r["intersection_id"].is_null()) rb.intersection_id = c.str(r, "intersection_id");
    rb.polygon = c.pts(r, "polygon");
    map.roadblock_connectors.push_back(std::move(rb));
  }
  for (auto& r : arr("intersections")) map.intersections.push_back({c.str(r, "id"), c.pts(r, "polygon")});
  for (auto& r : arr("carparks")) map.carparks.push_back({c.str(r, "id"), c.pts(r, "polygon")});
  for (auto& rb : map.roadblocks)
    for (size_t i = 0; i < rb.lane_ids.size(); ++i)
      for (auto& l : map.lanes)
        if (l.id == rb.lane_ids[i]) {
          l.roadblock_id = rb.id;
          l.lane_index = static_cast<int>(i);
        }
  for (auto& rb : map.roadblock_connectors)
    for (auto& id : rb.lane_connector_ids)
      for (auto& l : map.lane_connectors)
        if (l.id == id) l.roadblock_connector_id = rb.id;
  return map;
}

// The case's previous frame (EPDMS's extended comfort): its current state the -0.5 s one of
// `history`, its own human future, agents and lights (else the scene's), and its trajectory.
std::shared_ptr<scene::Scene> parse_previous_frame(const Ctx& c, const json& j, const scene::Scene& s,
                                                   const std::vector<scene::EgoState>& history, const std::string& name,
                                                   const std::string& file) {
  const json& pf = j["previous_frame"];
  if (!pf.is_object()) c.fail("previous_frame", "must be an object");
  auto prev = std::make_shared<scene::Scene>();
  prev->token = sha1_hex(name + "/previous_frame").substr(0, 16);
  prev->log_name = s.log_name;
  prev->scenario = name + " (previous frame)";
  prev->map = s.map;
  prev->route_roadblock_ids = s.route_roadblock_ids;
  // Its current state is the -0.5 s one; its own history the three before it.
  prev->ego.assign(history.begin(), history.end());
  prev->current_index = 3;
  Ctx pc{file, c.where + "previous_frame."};
  if (pf.contains("human_trajectory")) append_human_future(pc, pf["human_trajectory"], *prev);
  if (pf.contains("agents")) {
    read_agents(pc, pf["agents"], *prev);
  } else {
    prev->agent_rate_hz = 10.0;
    prev->agent_frames = {scene::AgentFrame{}};
  }
  read_traffic_lights(pc, pf.contains("traffic_lights") ? pf : j, *prev);
  read_trajectory(pc, pc.get(pf, "trajectory"), *prev);
  return prev;
}

// What every case starts with: its file, name (errors then name the case) and description.
template <class Case>
Ctx read_case_header(const json& j, const std::string& file, Case& out) {
  Ctx c{file, ""};
  out.file = file;
  out.name = c.str(j, "name");
  c.where = "case '" + out.name + "': ";
  if (j.contains("description") && j["description"].is_string()) out.description = j["description"];
  return c;
}

NavsimCase parse_navsim(const json& j, const std::string& file) {
  NavsimCase out;
  const Ctx c = read_case_header(j, file, out);
  scene::Scene& s = out.scene;
  // NAVSIM decides the scene type by the token's length (17 = synthetic); the default is an
  // "original" 16-hex-digit token derived from the name (FORMAT.md).
  s.token = j.contains("token") ? c.str(j, "token") : sha1_hex(out.name).substr(0, 16);
  s.log_name = j.contains("log_name") ? c.str(j, "log_name") : "json-log";
  s.scenario = out.name;
  s.map = parse_case_map(c, c.get(j, "map"));
  s.route_roadblock_ids = c.ids(j, "route_roadblock_ids");
  const json& e = c.get(j, "ego");
  scene::EgoState ego = parse_ego_state(c, e, "ego");
  ego.time_us = e.contains("time_us") ? e["time_us"].get<int64_t>() : 0;
  // v2.2: states at -2.0 ... -0.5 s (given or extrapolated), then the current one.
  std::vector<scene::EgoState> history = ego_history(c, j, ego);
  s.ego.assign(history.begin() + 1, history.end());  // NAVSIM's 4 history frames incl. current
  s.ego.push_back(ego);
  s.current_index = 3;
  if (j.contains("human_trajectory")) append_human_future(c, j["human_trajectory"], s);
  read_agents(c, c.get(j, "agents"), s);
  read_traffic_lights(c, j, s);
  if (j.contains("trajectory")) read_trajectory(c, j["trajectory"], s);
  if (j.contains("previous_frame")) s.previous_frame = parse_previous_frame(c, j, s, history, out.name, file);
  return out;
}

NuscCase parse_nusc(const json& j, const std::string& file) {
  NuscCase out;
  const Ctx c = read_case_header(j, file, out);
  out.pred = c.pts(j, "pred");
  out.gt = c.pts(j, "gt");
  if (out.pred.size() != 6) c.fail("pred", "must hold 6 points");
  if (out.gt.size() != 6) c.fail("gt", "must hold 6 points");
  out.gt_mask.assign(6, 1);
  if (j.contains("gt_mask")) {
    out.gt_mask.clear();
    for (auto& v : j["gt_mask"]) out.gt_mask.push_back(v.get<int>());
    if (out.gt_mask.size() != 6) c.fail("gt_mask", "must hold 6 values");
  }
  out.history_frames = j.value("history_frames", 2);
  if (j.contains("agents"))
    for (auto& a : j["agents"]) {
      NuscAgent ag;
      ag.id = c.str(a, "id");
      ag.category = c.str(a, "category");
      const json& sz = c.get(a, "size");
      if (!sz.is_array() || sz.size() < 2) c.fail("agents.size", "must be [length, width(, height)]");
      ag.length = sz[0].get<double>();
      ag.width = sz[1].get<double>();
      for (auto& b : c.get(a, "boxes")) {
        NuscBox bx;
        bx.t = b.at("t").get<int>();
        bx.x = c.num(b, "x");
        bx.y = c.num(b, "y");
        bx.yaw = c.num(b, "yaw");
        bx.length = ag.length;
        bx.width = ag.width;
        if (b.contains("size")) {
          bx.length = b["size"][0].get<double>();
          bx.width = b["size"][1].get<double>();
        }
        bx.num_lidar_pts = b.value("num_lidar_pts", 1);
        bx.num_radar_pts = b.value("num_radar_pts", 0);
        bx.visibility = b.value("visibility", 4);
        ag.boxes.push_back(bx);
      }
      out.agents.push_back(std::move(ag));
    }
  return out;
}
}  // namespace

namespace {
std::string format_of(const json& j) {
  if (!j.is_object() || !j.contains("format") || !j["format"].is_string()) return "";
  return j["format"].get<std::string>();
}
// Fields the parsers read without an explicit type check (numbers where objects are, ...) throw
// nlohmann's type errors: they become one FileError naming the file, like every other bad field.
template <class F>
auto parse_checked(const std::string& path, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const json::exception& e) {
    throw FileError(path, std::string("a field has the wrong type: ") + e.what());
  }
}
}  // namespace

std::string case_file_format(const std::string& path) {
  try {
    auto objs = load_objects(path);
    return objs.empty() ? "" : format_of(objs[0]);
  } catch (...) {
    return "";
  }
}

std::vector<NavsimCase> read_navsim_cases(const std::string& path) { return navsim_cases_from_text(read_file(path), path); }


std::vector<NavsimCase> navsim_cases_from_text(const std::string& text, const std::string& path) {
  std::vector<NavsimCase> out;
  for (auto& j : objects_from_text(text, path)) {
    if (format_of(j) != "navsim-case/1") throw FileError(path, "not a navsim-case/1 object");
    out.push_back(parse_checked(path, [&] { return parse_navsim(j, path); }));
  }
  return out;
}

std::vector<NuscCase> read_nuscenes_cases(const std::string& path) {
  std::vector<NuscCase> out;
  for (auto& j : load_objects(path)) {
    if (format_of(j) != "nuscenes-plan-case/1") throw FileError(path, "not a nuscenes-plan-case/1 object");
    out.push_back(parse_checked(path, [&] { return parse_nusc(j, path); }));
  }
  return out;
}

}  // namespace prix::eval
