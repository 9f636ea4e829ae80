#include "prix/scene/scene_json.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "prix/core/error.h"

namespace prix::scene {

using nlohmann::json;
using geom::Polyline;
using geom::Pose2;
using geom::Vec2;

namespace {
json pts(const std::vector<Vec2>& v) {
  json a = json::array();
  for (auto& p : v) a.push_back(p.x), a.push_back(p.y);
  return a;
}
std::vector<Vec2> pts_from(const json& a) {
  if (!a.is_array() || a.size() % 2) throw Error("expected a flat [x, y, ...] array");
  std::vector<Vec2> v(a.size() / 2);
  for (size_t i = 0; i < v.size(); ++i) v[i] = {a[2 * i].get<double>(), a[2 * i + 1].get<double>()};
  return v;
}
json pose(const Pose2& p) { return json::array({p.x, p.y, p.heading}); }
Pose2 pose_from(const json& a) { return {a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()}; }
json opt(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }
std::optional<double> opt_from(const json& j) {
  if (j.is_null()) return std::nullopt;
  return j.get<double>();
}
json area(const MapArea& a) { return {{"id", a.id}, {"polygon", pts(a.polygon)}}; }
std::vector<MapArea> areas_from(const json& j) {
  std::vector<MapArea> v;
  for (auto& x : j) v.push_back({x.at("id").get<std::string>(), pts_from(x.at("polygon"))});
  return v;
}
json areas(const std::vector<MapArea>& v) {
  json a = json::array();
  for (auto& x : v) a.push_back(area(x));
  return a;
}
json strs(const std::vector<std::string>& v) { return json(v); }
json rigid(const Rigid3& r) {
  return {{"rotation", std::vector<double>(r.rotation, r.rotation + 9)},
          {"translation", std::vector<double>(r.translation, r.translation + 3)}};
}
Rigid3 rigid_from(const json& j) {
  Rigid3 r;
  auto ro = j.at("rotation").get<std::vector<double>>();
  auto tr = j.at("translation").get<std::vector<double>>();
  if (ro.size() != 9 || tr.size() != 3) throw Error("rotation must hold 9 and translation 3 numbers");
  std::copy(ro.begin(), ro.end(), r.rotation);
  std::copy(tr.begin(), tr.end(), r.translation);
  return r;
}
}  // namespace

std::string scene_to_json(const Scene& s, int indent) {
  json j;
  j["format_version"] = kSceneFormatVersion;
  j["token"] = s.token;
  j["log_name"] = s.log_name;
  j["scenario"] = s.scenario;
  j["weather"] = s.weather;
  j["current_index"] = s.current_index;
  j["frame_interval_s"] = s.frame_interval_s;
  json ego = json::array();
  for (auto& e : s.ego)
    ego.push_back({{"pose", pose(e.rear_axle)}, {"v", {e.vx, e.vy}}, {"a", {e.ax, e.ay}}, {"time_us", e.time_us}});
  j["ego"] = ego;
  j["agent_rate_hz"] = s.agent_rate_hz;
  json frames = json::array();
  for (auto& f : s.agent_frames) {
    json ag = json::array();
    for (auto& a : f.agents)
    {
      json o = {{"token", a.token}, {"type", agent_type_name(a.type)}, {"box", pose(a.box.center)},
                {"size", {a.box.length, a.box.width, a.height}}, {"v", {a.vx, a.vy}}};
      if (!a.category.empty())  // nuScenes annotation fields
        o["nusc"] = {{"category", a.category}, {"z", a.z}, {"num_lidar_pts", a.num_lidar_pts},
                     {"num_radar_pts", a.num_radar_pts}, {"visibility", a.visibility}};
      ag.push_back(std::move(o));
    }
    frames.push_back({{"t_s", f.t_s}, {"agents", ag}});
  }
  j["agent_frames"] = frames;
  json tl = json::array();
  for (auto& fr : s.traffic_lights) {
    json a = json::array();
    for (auto& l : fr) a.push_back({l.lane_connector_id, l.red});
    tl.push_back(a);
  }
  j["traffic_lights"] = tl;
  const Map& m = s.map;
  json jm;
  jm["name"] = m.name;
  json lanes = json::array();
  for (auto& l : m.lanes)
    lanes.push_back({{"id", l.id}, {"roadblock_id", l.roadblock_id}, {"centerline", pts(l.centerline)},
                     {"left", pts(l.left_boundary)}, {"right", pts(l.right_boundary)}, {"polygon", pts(l.polygon)},
                     {"speed_limit_mps", opt(l.speed_limit_mps)}, {"lane_index", l.lane_index}});
  jm["lanes"] = lanes;
  json lcs = json::array();
  for (auto& l : m.lane_connectors)
    lcs.push_back({{"id", l.id}, {"roadblock_connector_id", l.roadblock_connector_id}, {"from", l.from_lane_id},
                   {"to", l.to_lane_id}, {"centerline", pts(l.centerline)}, {"left", pts(l.left_boundary)},
                   {"right", pts(l.right_boundary)}, {"polygon", pts(l.polygon)},
                   {"speed_limit_mps", opt(l.speed_limit_mps)}, {"turn", (int)l.turn}});
  jm["lane_connectors"] = lcs;
  json rbs = json::array();
  for (auto& r : m.roadblocks) rbs.push_back({{"id", r.id}, {"lane_ids", strs(r.lane_ids)}, {"polygon", pts(r.polygon)}});
  jm["roadblocks"] = rbs;
  json rbcs = json::array();
  for (auto& r : m.roadblock_connectors)
    rbcs.push_back({{"id", r.id}, {"lane_connector_ids", strs(r.lane_connector_ids)}, {"from", r.from_roadblock_id},
                    {"to", r.to_roadblock_id},
                    {"intersection_id", r.intersection_id ? json(*r.intersection_id) : json(nullptr)},
                    {"polygon", pts(r.polygon)}});
  jm["roadblock_connectors"] = rbcs;
  jm["intersections"] = areas(m.intersections);
  jm["walkways"] = areas(m.walkways);
  jm["crosswalks"] = areas(m.crosswalks);
  jm["carparks"] = areas(m.carparks);
  jm["stop_polygons"] = areas(m.stop_polygons);
  json mk = json::array();
  for (auto& k : m.markings)
    mk.push_back({{"line", pts(k.line)}, {"dashed", k.dashed}, {"yellow", k.yellow}, {"width_m", k.width_m}});
  jm["markings"] = mk;
  j["map"] = jm;
  j["route_roadblock_ids"] = strs(s.route_roadblock_ids);
  j["route_centerline"] = pts(s.route_centerline);
  j["command"] = (int)s.command;
  json cams = json::array();
  for (auto& c : s.cameras) {
    cams.push_back({{"name", c.name}, {"width", c.width}, {"height", c.height},
                    {"intrinsics", {c.fx, c.fy, c.cx, c.cy}},
                    {"rotation", std::vector<double>(c.rotation, c.rotation + 9)},
                    {"translation", std::vector<double>(c.translation, c.translation + 3)},
                    {"image_path", c.image_path}});
  }
  j["cameras"] = cams;
  json tr = json::array();
  for (auto& p : s.trajectory) tr.push_back(pose(p));
  j["trajectory"] = tr;
  j["trajectory_interval_s"] = s.trajectory_interval_s;
  if (s.has_lidar || !s.future_mask.empty() || s.has_can) {  // nuScenes fields (docs/dataset-format.md)
    json n;
    n["has_lidar"] = s.has_lidar;
    n["lidar_to_ego"] = rigid(s.lidar_to_ego);
    n["lidar_to_global"] = rigid(s.lidar_to_global);
    n["lidar_future"] = pts(s.lidar_future);
    n["future_mask"] = s.future_mask;
    n["has_can"] = s.has_can;
    n["can_status"] = s.can_status;
    j["nuscenes"] = n;
  }
  return j.dump(indent);
}

Scene scene_from_json(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw FileError(source, std::string("not valid JSON: ") + e.what());
  }
  Scene s;
  std::string field = "?";
  try {
    field = "format_version";
    if (j.at(field).get<int>() != kSceneFormatVersion)
      throw Error("unsupported format_version " + j.at(field).dump());
    field = "token"; s.token = j.at(field).get<std::string>();
    field = "log_name"; s.log_name = j.value("log_name", "");
    s.scenario = j.value("scenario", "");
    s.weather = j.value("weather", "");
    field = "current_index"; s.current_index = j.at(field).get<int>();
    field = "frame_interval_s"; s.frame_interval_s = j.at(field).get<double>();
    field = "ego";
    for (auto& e : j.at(field)) {
      EgoState st;
      st.rear_axle = pose_from(e.at("pose"));
      st.vx = e.at("v").at(0).get<double>(), st.vy = e.at("v").at(1).get<double>();
      st.ax = e.at("a").at(0).get<double>(), st.ay = e.at("a").at(1).get<double>();
      st.time_us = e.at("time_us").get<int64_t>();
      s.ego.push_back(st);
    }
    if (s.current_index < 0 || s.current_index >= (int)s.ego.size()) throw Error("current_index out of range");
    field = "agent_rate_hz"; s.agent_rate_hz = j.at(field).get<double>();
    field = "agent_frames";
    for (auto& f : j.at(field)) {
      AgentFrame af;
      af.t_s = f.at("t_s").get<double>();
      for (auto& a : f.at("agents")) {
        Agent ag;
        ag.token = a.at("token").get<std::string>();
        ag.type = agent_type_from_name(a.at("type").get<std::string>());
        ag.box.center = pose_from(a.at("box"));
        ag.box.length = a.at("size").at(0).get<double>();
        ag.box.width = a.at("size").at(1).get<double>();
        ag.height = a.at("size").at(2).get<double>();
        ag.vx = a.at("v").at(0).get<double>(), ag.vy = a.at("v").at(1).get<double>();
        if (a.contains("nusc")) {
          const json& n = a.at("nusc");
          ag.category = n.at("category").get<std::string>();
          ag.z = n.at("z").get<double>();
          ag.num_lidar_pts = n.at("num_lidar_pts").get<int>();
          ag.num_radar_pts = n.at("num_radar_pts").get<int>();
          ag.visibility = n.at("visibility").get<int>();
        }
        af.agents.push_back(ag);
      }
      s.agent_frames.push_back(std::move(af));
    }
    field = "traffic_lights";
    for (auto& fr : j.at(field)) {
      std::vector<TrafficLight> v;
      for (auto& l : fr) v.push_back({l.at(0).get<std::string>(), l.at(1).get<bool>()});
      s.traffic_lights.push_back(std::move(v));
    }
    field = "map";
    const json& jm = j.at("map");
    Map& m = s.map;
    m.name = jm.value("name", "");
    field = "map.lanes";
    for (auto& l : jm.at("lanes")) {
      Lane x;
      x.id = l.at("id").get<std::string>();
      x.roadblock_id = l.at("roadblock_id").get<std::string>();
      x.centerline = pts_from(l.at("centerline"));
      x.left_boundary = pts_from(l.at("left"));
      x.right_boundary = pts_from(l.at("right"));
      x.polygon = pts_from(l.at("polygon"));
      x.speed_limit_mps = opt_from(l.at("speed_limit_mps"));
      x.lane_index = l.at("lane_index").get<int>();
      m.lanes.push_back(std::move(x));
    }
    field = "map.lane_connectors";
    for (auto& l : jm.at("lane_connectors")) {
      LaneConnector x;
      x.id = l.at("id").get<std::string>();
      x.roadblock_connector_id = l.at("roadblock_connector_id").get<std::string>();
      x.from_lane_id = l.at("from").get<std::string>();
      x.to_lane_id = l.at("to").get<std::string>();
      x.centerline = pts_from(l.at("centerline"));
      x.left_boundary = pts_from(l.at("left"));
      x.right_boundary = pts_from(l.at("right"));
      x.polygon = pts_from(l.at("polygon"));
      x.speed_limit_mps = opt_from(l.at("speed_limit_mps"));
      x.turn = (DrivingCommand)l.at("turn").get<int>();
      m.lane_connectors.push_back(std::move(x));
    }
    field = "map.roadblocks";
    for (auto& r : jm.at("roadblocks"))
      m.roadblocks.push_back({r.at("id").get<std::string>(), r.at("lane_ids").get<std::vector<std::string>>(),
                              pts_from(r.at("polygon"))});
    field = "map.roadblock_connectors";
    for (auto& r : jm.at("roadblock_connectors")) {
      RoadblockConnector x;
      x.id = r.at("id").get<std::string>();
      x.lane_connector_ids = r.at("lane_connector_ids").get<std::vector<std::string>>();
      x.from_roadblock_id = r.at("from").get<std::string>();
      x.to_roadblock_id = r.at("to").get<std::string>();
      if (!r.at("intersection_id").is_null()) x.intersection_id = r.at("intersection_id").get<std::string>();
      x.polygon = pts_from(r.at("polygon"));
      m.roadblock_connectors.push_back(std::move(x));
    }
    field = "map.intersections"; m.intersections = areas_from(jm.at("intersections"));
    field = "map.walkways"; m.walkways = areas_from(jm.at("walkways"));
    field = "map.crosswalks"; m.crosswalks = areas_from(jm.at("crosswalks"));
    field = "map.carparks"; m.carparks = areas_from(jm.at("carparks"));
    field = "map.stop_polygons"; m.stop_polygons = areas_from(jm.at("stop_polygons"));
    field = "map.markings";
    for (auto& k : jm.at("markings"))
      m.markings.push_back({pts_from(k.at("line")), k.at("dashed").get<bool>(), k.at("yellow").get<bool>(),
                            k.value("width_m", 0.15)});
    field = "route_roadblock_ids"; s.route_roadblock_ids = j.at(field).get<std::vector<std::string>>();
    field = "route_centerline"; s.route_centerline = pts_from(j.at(field));
    field = "command";
    int c = j.at(field).get<int>();
    if (c < 0 || c > 3) throw Error("command must be 0..3");
    s.command = (DrivingCommand)c;
    field = "cameras";
    for (auto& c : j.at(field)) {
      Camera cam;
      cam.name = c.at("name").get<std::string>();
      cam.width = c.at("width").get<int>();
      cam.height = c.at("height").get<int>();
      auto in = c.at("intrinsics").get<std::vector<double>>();
      auto ro = c.at("rotation").get<std::vector<double>>();
      auto tr = c.at("translation").get<std::vector<double>>();
      if (in.size() != 4 || ro.size() != 9 || tr.size() != 3) throw Error("bad camera calibration sizes");
      cam.fx = in[0], cam.fy = in[1], cam.cx = in[2], cam.cy = in[3];
      std::copy(ro.begin(), ro.end(), cam.rotation);
      std::copy(tr.begin(), tr.end(), cam.translation);
      cam.image_path = c.value("image_path", "");
      s.cameras.push_back(std::move(cam));
    }
    field = "trajectory";
    for (auto& p : j.at(field)) s.trajectory.push_back(pose_from(p));
    s.trajectory_interval_s = j.value("trajectory_interval_s", 0.5);
    if (j.contains("nuscenes")) {
      const json& n = j.at("nuscenes");
      field = "nuscenes.has_lidar"; s.has_lidar = n.at("has_lidar").get<bool>();
      field = "nuscenes.lidar_to_ego"; s.lidar_to_ego = rigid_from(n.at("lidar_to_ego"));
      field = "nuscenes.lidar_to_global"; s.lidar_to_global = rigid_from(n.at("lidar_to_global"));
      field = "nuscenes.lidar_future"; s.lidar_future = pts_from(n.at("lidar_future"));
      field = "nuscenes.future_mask"; s.future_mask = n.at("future_mask").get<std::vector<uint8_t>>();
      if (s.future_mask.size() + s.current_index + 1 != s.ego.size())
        throw Error("must hold one entry per future ego frame (" + std::to_string(s.ego.size() - s.current_index - 1) + ")");
      field = "nuscenes.has_can"; s.has_can = n.at("has_can").get<bool>();
      field = "nuscenes.can_status";
      auto cs = n.at("can_status").get<std::vector<double>>();
      if (cs.size() != 10) throw Error("must hold 10 numbers");
      std::copy(cs.begin(), cs.end(), s.can_status.begin());
    }
  } catch (const prix::Error& e) {
    throw FileError(source, field + ": " + e.what());
  } catch (const std::exception& e) {
    throw FileError(source, field + ": " + e.what());
  }
  return s;
}

void transform_scene(Scene& s, const Pose2& T) {
  const double c = std::cos(T.heading), sn = std::sin(T.heading);
  auto P = [&](Vec2& p) { p = {T.x + c * p.x - sn * p.y, T.y + sn * p.x + c * p.y}; };
  auto PL = [&](std::vector<Vec2>& v) { for (auto& p : v) P(p); };
  auto PO = [&](Pose2& p) {
    Vec2 q{p.x, p.y};
    P(q);
    p = {q.x, q.y, geom::wrap_angle(p.heading + T.heading)};
  };
  for (auto& e : s.ego) PO(e.rear_axle);
  for (auto& f : s.agent_frames)
    for (auto& a : f.agents) {
      PO(a.box.center);
      const double vx = c * a.vx - sn * a.vy, vy = sn * a.vx + c * a.vy;
      a.vx = vx, a.vy = vy;
    }
  Map& m = s.map;
  for (auto& l : m.lanes) PL(l.centerline), PL(l.left_boundary), PL(l.right_boundary), PL(l.polygon);
  for (auto& l : m.lane_connectors) PL(l.centerline), PL(l.left_boundary), PL(l.right_boundary), PL(l.polygon);
  for (auto& r : m.roadblocks) PL(r.polygon);
  for (auto& r : m.roadblock_connectors) PL(r.polygon);
  for (auto* v : {&m.intersections, &m.walkways, &m.crosswalks, &m.carparks, &m.stop_polygons})
    for (auto& a : *v) PL(a.polygon);
  for (auto& k : m.markings) PL(k.line);
  PL(s.route_centerline);
}

}  // namespace prix::scene
