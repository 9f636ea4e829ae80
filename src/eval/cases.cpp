#include "prix/eval/cases.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix::eval {
using nlohmann::json;
namespace {

std::vector<json> load_objects(const std::string& path) {
  std::string text = read_file(path);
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
  std::optional<double> opt_num(const json& j, const std::string& key) const {
    if (!j.contains(key) || j.at(key).is_null()) return std::nullopt;
    return num(j, key);
  }
};

NavsimCase parse_navsim(const json& j, const std::string& file) {
  Ctx c{file, ""};
  NavsimCase out;
  out.file = file;
  out.name = c.str(j, "name");
  c.where = "case '" + out.name + "': ";
  if (j.contains("description") && j["description"].is_string()) out.description = j["description"];
  scene::Scene& s = out.scene;
  s.token = j.contains("token") && j["token"].is_string() ? j["token"].get<std::string>() : out.name;
  if (j.contains("log_name") && j["log_name"].is_string()) s.log_name = j["log_name"];
  s.scenario = out.name;
  const json& m = c.get(j, "map");
  if (m.contains("map_name") && m["map_name"].is_string()) s.map.name = m["map_name"];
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
    s.map.lanes.push_back(std::move(lane));
  }
  for (auto& l : arr("lane_connectors")) {
    scene::LaneConnector lc;
    lc.id = c.str(l, "id");
    lc.from_lane_id = c.str(l, "from_lane_id");
    lc.to_lane_id = c.str(l, "to_lane_id");
    lc.centerline = c.pts(l, "centerline");
    lc.polygon = c.pts(l, "polygon");
    lc.speed_limit_mps = c.opt_num(l, "speed_limit_mps");
    s.map.lane_connectors.push_back(std::move(lc));
  }
  for (auto& r : arr("roadblocks")) {
    scene::Roadblock rb;
    rb.id = c.str(r, "id");
    rb.lane_ids = c.ids(r, "lane_ids");
    rb.polygon = c.pts(r, "polygon");
    s.map.roadblocks.push_back(std::move(rb));
  }
  for (auto& r : arr("roadblock_connectors")) {
    scene::RoadblockConnector rb;
    rb.id = c.str(r, "id");
    rb.lane_connector_ids = c.ids(r, "lane_connector_ids");
    rb.from_roadblock_id = c.str(r, "from_roadblock_id");
    rb.to_roadblock_id = c.str(r, "to_roadblock_id");
    if (r.contains("intersection_id") && !r["intersection_id"].is_null()) rb.intersection_id = c.str(r, "intersection_id");
    rb.polygon = c.pts(r, "polygon");
    s.map.roadblock_connectors.push_back(std::move(rb));
  }
  for (auto& r : arr("intersections")) s.map.intersections.push_back({c.str(r, "id"), c.pts(r, "polygon")});
  for (auto& r : arr("carparks")) s.map.carparks.push_back({c.str(r, "id"), c.pts(r, "polygon")});
  for (auto& rb : s.map.roadblocks)
    for (size_t i = 0; i < rb.lane_ids.size(); ++i)
      for (auto& l : s.map.lanes)
        if (l.id == rb.lane_ids[i]) {
          l.roadblock_id = rb.id;
          l.lane_index = static_cast<int>(i);
        }
  for (auto& rb : s.map.roadblock_connectors)
    for (auto& id : rb.lane_connector_ids)
      for (auto& l : s.map.lane_connectors)
        if (l.id == id) l.roadblock_connector_id = rb.id;
  s.route_roadblock_ids = c.ids(j, "route_roadblock_ids");
  const json& e = c.get(j, "ego");
  scene::EgoState ego;
  ego.rear_axle = {c.num(e, "x"), c.num(e, "y"), c.num(e, "heading")};
  ego.vx = c.num_or(e, "vx", 0);
  ego.vy = c.num_or(e, "vy", 0);
  ego.ax = c.num_or(e, "ax", 0);
  ego.ay = c.num_or(e, "ay", 0);
  ego.time_us = e.contains("time_us") ? e["time_us"].get<int64_t>() : 0;
  s.ego = {ego};
  s.current_index = 0;
  const json& ag = c.get(j, "agents");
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
  std::vector<scene::TrafficLight> tls;
  if (j.contains("traffic_lights"))
    for (auto& t : j["traffic_lights"]) tls.push_back({c.str(t, "lane_connector_id"), t.value("red", false)});
  s.traffic_lights = {tls};
  if (j.contains("trajectory")) {
    const json& t = j["trajectory"];
    s.trajectory_interval_s = c.num_or(t, "interval_s", 0.5);
    for (auto& p : c.get(t, "poses")) {
      if (!p.is_array() || p.size() != 3) c.fail("trajectory.poses", "each pose must be [x, y, heading]");
      s.trajectory.push_back({p[0].get<double>(), p[1].get<double>(), p[2].get<double>()});
    }
  }
  return out;
}

NuscCase parse_nusc(const json& j, const std::string& file) {
  Ctx c{file, ""};
  NuscCase out;
  out.file = file;
  out.name = c.str(j, "name");
  c.where = "case '" + out.name + "': ";
  if (j.contains("description") && j["description"].is_string()) out.description = j["description"];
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

std::string case_file_format(const std::string& path) {
  try {
    auto objs = load_objects(path);
    if (objs.empty() || !objs[0].is_object() || !objs[0].contains("format")) return "";
    return objs[0]["format"].get<std::string>();
  } catch (...) {
    return "";
  }
}

std::vector<NavsimCase> read_navsim_cases(const std::string& path) {
  std::vector<NavsimCase> out;
  for (auto& j : load_objects(path)) {
    if (!j.is_object() || j.value("format", "") != "navsim-case/1")
      throw FileError(path, "not a navsim-case/1 object");
    out.push_back(parse_navsim(j, path));
  }
  return out;
}

std::vector<NuscCase> read_nuscenes_cases(const std::string& path) {
  std::vector<NuscCase> out;
  for (auto& j : load_objects(path)) {
    if (!j.is_object() || j.value("format", "") != "nuscenes-plan-case/1")
      throw FileError(path, "not a nuscenes-plan-case/1 object");
    out.push_back(parse_nusc(j, path));
  }
  return out;
}

}  // namespace prix::eval
