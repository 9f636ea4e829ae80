#include "prix/scene/navsim.h"

#include <algorithm>
#include <chrono>
#include <functional>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/safe_name.h"
#include "prix/scene/nuplan_map.h"

namespace prix::scene {
namespace fs = std::filesystem;

namespace {

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::string(v) : fallback;
}

// The three front cameras prix plans from, as NAVSIM's channel names and prix's camera names.
const std::pair<const char*, const char*> kFrontCameras[] = {{"CAM_L0", "cam_l0"}, {"CAM_F0", "cam_f0"}, {"CAM_R0", "cam_r0"}};
constexpr int kNuplanImageWidth = 1920, kNuplanImageHeight = 1080;

}  // namespace

NavsimSpec parse_navsim_spec(const std::string& rest) {
  NavsimSpec s;
  std::vector<std::string> parts;
  size_t a = 0;
  while (true) {
    size_t c = rest.find(',', a);
    parts.push_back(rest.substr(a, c == std::string::npos ? std::string::npos : c - a));
    if (c == std::string::npos) break;
    a = c + 1;
  }
  bool first = true;
  for (auto& p : parts) {
    const size_t eq = p.find('=');
    if (first && eq == std::string::npos) {
      s.root = p;
      first = false;
      continue;
    }
    first = false;
    if (p.empty()) continue;
    if (eq == std::string::npos) throw Error("--data navsim:" + rest + ": '" + p + "' is not KEY=VALUE");
    const std::string k = p.substr(0, eq), v = p.substr(eq + 1);
    if (k == "split") s.split = v;
    else if (k == "filter") s.filter = v;
    else if (k == "maps") s.maps = v;
    else if (k == "logs") s.logs = v;
    else if (k == "blobs") s.blobs = v;
    else if (k == "root") s.root = v;
    else if (k == "allow_missing") {
      if (v != "0" && v != "1") throw Error("--data navsim:" + rest + ": allow_missing must be 0 or 1");
      s.allow_missing = v == "1";
    } else
      throw Error("--data navsim:" + rest + ": unknown key '" + k + "' (valid: split, filter, maps, logs, blobs, root, allow_missing)");
  }
  if (s.root.empty()) s.root = env_or("OPENSCENE_DATA_ROOT", "");
  if (s.root.empty() && (s.logs.empty() || s.blobs.empty()))
    throw Error("--data navsim:" + rest + ": no data root (give navsim:ROOT or set OPENSCENE_DATA_ROOT)");
  if (s.maps.empty()) s.maps = env_or("NUPLAN_MAPS_ROOT", s.root.empty() ? "" : s.root + "/maps");
  if (s.split.empty() && s.logs.empty()) {
    std::vector<std::string> found;
    std::error_code ec;
    for (auto& e : fs::directory_iterator(s.root + "/navsim_logs", ec))
      if (e.is_directory()) found.push_back(e.path().filename().string());
    std::sort(found.begin(), found.end());
    if (found.size() != 1) {
      std::string list;
      for (auto& f : found) list += (list.empty() ? "" : ", ") + f;
      throw Error("--data navsim:" + rest + ": say which log split to read (split=NAME); " + s.root +
                  "/navsim_logs holds " + (found.empty() ? std::string("none") : list));
    }
    s.split = found[0];
  }
  if (s.logs.empty()) s.logs = s.root + "/navsim_logs/" + s.split;
  if (s.blobs.empty()) s.blobs = s.root + "/sensor_blobs/" + s.split;
  return s;
}

namespace {
// A frame's annotations as agents in the global frame (boxes and velocities rotated by the ego's
// heading, NAVSIM's normalize_angle applied twice as there).
AgentFrame agent_frame(const NavsimFrame& f, const EgoState& e, double t_s, const std::function<void(const std::string&)>& fail) {
  AgentFrame af;
  af.t_s = t_s;
  if (!f.has_anns) fail("frame " + f.token + " has no annotations (anns): private test logs cannot be scored or trained on");
  const double cs = std::cos(e.rear_axle.heading), sn = std::sin(e.rear_axle.heading);
  for (auto& an : f.anns) {
    Agent ag;
    try {
      ag.type = agent_type_from_name(an.name);
    } catch (const Error&) {
      fail("frame " + f.token + ": unknown object class '" + an.name + "' in anns.gt_names");
    }
    ag.token = an.track_token;
    ag.category = an.name;
    const double lx = an.box[0], ly = an.box[1];
    const double hd = geom::wrap_angle(an.box[6] + e.rear_axle.heading);
    ag.box.center = {lx * cs - ly * sn + e.rear_axle.x, lx * sn + ly * cs + e.rear_axle.y, geom::wrap_angle(hd)};
    ag.box.length = an.box[3];
    ag.box.width = an.box[4];
    ag.height = an.box[5];
    ag.z = an.box[2];
    ag.vx = an.velocity[0] * cs - an.velocity[1] * sn;
    ag.vy = an.velocity[0] * sn + an.velocity[1] * cs;
    af.agents.push_back(std::move(ag));
  }
  return af;
}

// The current frame's front cameras: intrinsics, camera -> ego (lidar2ego * sensor2lidar), the
// image path inside the blobs folder (symlinks included: a data_path of ../../etc/passwd is
// refused) and, with_images, the checked 1920x1080 image.
std::vector<Camera> front_cameras(const NavsimFrame& cur, const std::string& blobs_dir, bool with_images, const std::string& log_path,
                                  const std::function<void(const std::string&)>& fail) {
  Rigid3 lidar_to_ego;
  const auto r = navsim_quaternion_matrix(cur.lidar2ego_rotation);
  std::copy(r.begin(), r.end(), lidar_to_ego.rotation);
  std::copy(cur.lidar2ego_translation.begin(), cur.lidar2ego_translation.end(), lidar_to_ego.translation);
  std::vector<Camera> cams;
  for (auto& [channel, name] : kFrontCameras) {
    const NavsimCameraInfo* info = nullptr;
    for (auto& c : cur.cams)
      if (c.channel == channel) info = &c;
    if (!info) fail(std::string("the current frame has no ") + channel + " in cams");
    Camera cam;
    cam.name = name;
    cam.width = kNuplanImageWidth;
    cam.height = kNuplanImageHeight;
    cam.fx = info->intrinsic[0];
    cam.cx = info->intrinsic[2];
    cam.fy = info->intrinsic[4];
    cam.cy = info->intrinsic[5];
    Rigid3 sensor_to_lidar;
    std::copy(info->sensor2lidar_rotation.begin(), info->sensor2lidar_rotation.end(), sensor_to_lidar.rotation);
    std::copy(info->sensor2lidar_translation.begin(), info->sensor2lidar_translation.end(), sensor_to_lidar.translation);
    const Rigid3 cam_to_ego = sensor_to_lidar.then(lidar_to_ego);
    std::copy(std::begin(cam_to_ego.rotation), std::end(cam_to_ego.rotation), cam.rotation);
    std::copy(std::begin(cam_to_ego.translation), std::end(cam_to_ego.translation), cam.translation);
    cam.image_path = resolve_under(blobs_dir, info->data_path, log_path, "scene " + cur.token + ": cams." + channel + ".data_path");
    if (with_images) {
      if (!file_exists(cam.image_path)) throw FileError(cam.image_path, "missing " + std::string(channel) + " image of scene " + cur.token);
      RgbImage img = read_image_rgb(cam.image_path);
      if (img.width != kNuplanImageWidth || img.height != kNuplanImageHeight)
        throw FileError(cam.image_path, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                            ", nuPlan cameras are 1920x1080 (the feature builders crop for that size)");
      cam.image_rgb = std::move(img.rgb);
    }
    cams.push_back(std::move(cam));
  }
  return cams;
}
}  // namespace

Scene navsim_scene(const std::vector<NavsimFrame>& frames, int start, const NavsimSceneFilter& filter,
                   const std::string& blobs_dir, const NuplanMaps* maps, bool with_images, const std::string& log_path) {
  const int n = filter.num_frames(), h = filter.num_history_frames - 1;
  if (start < 0 || start + n > static_cast<int>(frames.size()))
    throw FileError(log_path, "a scene needs " + std::to_string(n) + " frames from frame " + std::to_string(start) +
                                  ", the log has " + std::to_string(frames.size()));
  const NavsimFrame& cur = frames[start + h];
  const std::function<void(const std::string&)> fail = [&](const std::string& what) {
    throw FileError(log_path, "scene " + cur.token + ": " + what);
  };
  // The token names the scene's folder in a converted dataset and its files in caches.
  check_plain_name(cur.token, log_path, "frame " + std::to_string(start + h) + ": token");
  Scene sc;
  sc.token = cur.token;
  sc.log_name = cur.log_name;
  sc.scenario = cur.map_location;
  sc.current_index = h;
  sc.frame_interval_s = 0.5;
  sc.agent_rate_hz = 2.0;
  for (int i = 0; i < n; ++i) {
    const NavsimFrame& f = frames[start + i];
    EgoState e;
    e.rear_axle = {f.ego_translation[0], f.ego_translation[1], navsim_quaternion_yaw(f.ego_rotation)};
    // EgoStatus stores velocity and acceleration as float32 (spec §0 numeric types).
    e.vx = static_cast<float>(f.ego_dynamic_state[0]);
    e.vy = static_cast<float>(f.ego_dynamic_state[1]);
    e.ax = static_cast<float>(f.ego_dynamic_state[2]);
    e.ay = static_cast<float>(f.ego_dynamic_state[3]);
    e.time_us = f.timestamp_us;
    sc.ego.push_back(e);
    sc.agent_frames.push_back(agent_frame(f, e, (i - h) * 0.5, fail));
    std::vector<TrafficLight> lights;
    for (auto& [id, red] : f.traffic_lights) lights.push_back({id, red});
    sc.traffic_lights.push_back(std::move(lights));
  }
  sc.route_roadblock_ids = cur.roadblock_ids;
  sc.command = DrivingCommand::Unknown;
  for (int i = 0; i < 4; ++i)
    if (cur.driving_command[i] != 0) {
      sc.command = static_cast<DrivingCommand>(i);
      break;
    }
  if (maps) {
    const EgoState& e = sc.current();
    sc.map = maps->open(cur.map_location)->region(e.rear_axle.x, e.rear_axle.y, NavsimSource::kMapRadiusM, sc.route_roadblock_ids);
  } else {
    sc.map.name = cur.map_location;
  }
  sc.cameras = front_cameras(cur, blobs_dir, with_images, log_path, fail);
  return sc;
}

NavsimSource::NavsimSource(NavsimSpec spec) : spec_(std::move(spec)) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!spec_.filter.empty()) filter_ = load_navsim_scene_filter(spec_.filter);
  else filter_.name = "all";
  std::error_code ec;
  if (!fs::is_directory(spec_.logs, ec)) throw FileError(spec_.logs, "no NAVSIM log folder here (expected <root>/navsim_logs/<split>/*.pkl)");
  std::set<std::string> wanted_logs;
  if (filter_.log_names) wanted_logs.insert(filter_.log_names->begin(), filter_.log_names->end());
  for (auto& e : fs::directory_iterator(spec_.logs, ec)) {
    if (!e.is_regular_file() || e.path().extension() != ".pkl") continue;
    const std::string log = e.path().stem().string();
    if (filter_.log_names && !wanted_logs.count(log)) continue;
    logs_.push_back(e.path().string());
  }
  std::sort(logs_.begin(), logs_.end());
  if (logs_.empty()) throw FileError(spec_.logs, "no log pickles (*.pkl)" + std::string(filter_.log_names ? " of the filter's log_names" : ""));
  if (!spec_.maps.empty()) {
    if (!fs::is_directory(spec_.maps, ec))
      throw FileError(spec_.maps, "no nuPlan maps folder here (give maps=DIR or set NUPLAN_MAPS_ROOT)");
    maps_ = std::make_shared<NuplanMaps>(spec_.maps);
  }
  bool stop = false;
  for (int li = 0; li < static_cast<int>(logs_.size()) && !stop; ++li) {
    auto frames = frames_of(li);
    for (auto& w : navsim_windows(*frames, filter_)) {
      auto [it, fresh] = index_.emplace(w.token, Where{li, w.start});
      if (fresh) tokens_.push_back(w.token);
      else it->second = Where{li, w.start};  // NAVSIM's dict: the later window wins
      if (filter_.max_scenes && static_cast<int64_t>(index_.size()) >= *filter_.max_scenes) {
        stop = true;
        break;
      }
    }
  }
  if (filter_.tokens) check_requested_tokens();
  open_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

NavsimSource::~NavsimSource() = default;

void NavsimSource::check_requested_tokens() {
  // NAVSIM silently drops a filter token no window holds (issue navsim#28: a partly downloaded
  // split scores fewer scenes than it should). prix says which and why, unless allow_missing=1.
  if (filter_.max_scenes && static_cast<int64_t>(index_.size()) >= *filter_.max_scenes) return;
  std::vector<std::string> missing;
  for (auto& t : *filter_.tokens)
    if (!index_.count(t)) missing.push_back(t);
  if (missing.empty()) return;
  std::string why;
  for (int li = 0; li < static_cast<int>(logs_.size()) && why.empty(); ++li) {
    auto frames = frames_of(li);
    for (size_t i = 0; i < frames->size(); ++i) {
      if ((*frames)[i].token != missing[0]) continue;
      const int h = filter_.num_history_frames - 1;
      if ((*frames)[i].roadblock_ids.empty() && filter_.has_route)
        why = "its frame has no route (roadblock_ids) and the filter says has_route";
      else if (static_cast<int>(i) < h || i + filter_.num_future_frames >= frames->size())
        why = "the log has " + std::to_string(i) + " frames before it and " + std::to_string(frames->size() - 1 - i) +
              " after it; a scene needs " + std::to_string(h) + " and " + std::to_string(filter_.num_future_frames);
      else
        why = "no window of frame_interval " + std::to_string(filter_.interval()) + " has it as the current frame";
      why = "token " + missing[0] + " of " + logs_[li] + ": " + why;
      break;
    }
  }
  if (why.empty()) why = "token " + missing[0] + " is in none of the " + std::to_string(logs_.size()) + " logs read (missing logs?)";
  const std::string msg = spec_.filter + ": " + std::to_string(missing.size()) + " of the filter's " +
                          std::to_string(filter_.tokens->size()) + " tokens make no scene; first: " + why;
  if (!spec_.allow_missing) throw Error(msg + " (add ,allow_missing=1 to the navsim: spec to skip them as NAVSIM does)");
  missing_tokens_ = missing;
}

std::string NavsimSource::name() const {
  std::string n = "navsim:" + spec_.root + ",split=" + spec_.split;
  if (!spec_.filter.empty()) n += ",filter=" + spec_.filter;
  return n;
}

std::vector<std::string> NavsimSource::tokens(const std::string& split) const {
  if (split != filter_.name)
    throw Error(name() + ": no split '" + split + "' (this source offers '" + filter_.name +
                "'; a NAVSIM split is a scene filter: add filter=FILE.yaml)");
  return tokens_;
}

std::shared_ptr<const std::vector<NavsimFrame>> NavsimSource::frames_of(int log) const {
  {
    std::lock_guard<std::mutex> g(mu_);
    for (auto it = cache_.begin(); it != cache_.end(); ++it)
      if (it->first == log) {
        cache_.splice(cache_.begin(), cache_, it);
        return cache_.front().second;
      }
  }
  auto frames = std::make_shared<const std::vector<NavsimFrame>>(read_navsim_log(logs_[log]));
  std::lock_guard<std::mutex> g(mu_);
  cache_.emplace_front(log, frames);
  while (cache_.size() > 4) cache_.pop_back();
  return frames;
}

Scene NavsimSource::load(const std::string& token, bool with_images) const {
  auto it = index_.find(token);
  if (it == index_.end()) throw Error(name() + ": no scene with token " + token);
  auto frames = frames_of(it->second.log);
  return navsim_scene(*frames, it->second.start, filter_, spec_.blobs, maps_.get(), with_images, logs_[it->second.log]);
}

}  // namespace prix::scene
