#include "prix/scene/nuscenes.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/safe_name.h"

namespace prix::scene {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {
// SparseDrive's camera order (spec §3.3).
const char* const kCams[6] = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"};
constexpr int kHistory = 3, kFuture = 8, kMetricSteps = 6, kAgentPast = 2;

// Streams a top-level JSON array of objects, handing each record to `fn` as a small json value,
// so multi-gigabyte tables never exist as one DOM.
class RecordSax : public json::json_sax_t {
 public:
  explicit RecordSax(std::function<void(json&)> fn) : fn_(std::move(fn)) {}
  bool null() override { return put(json(nullptr)); }
  bool boolean(bool v) override { return put(json(v)); }
  bool number_integer(number_integer_t v) override { return put(json(v)); }
  bool number_unsigned(number_unsigned_t v) override { return put(json(v)); }
  bool number_float(number_float_t v, const string_t&) override { return put(json(v)); }
  bool string(string_t& v) override { return put(json(std::move(v))); }
  bool binary(binary_t&) override { return put(json(nullptr)); }
  bool start_object(std::size_t) override {
    if (depth_ == 0) return fail("the table must be a JSON array of records");
    ++depth_;
    if (depth_ == 2) {
      rec_ = json::object();
      stack_ = {&rec_};
      return true;
    }
    return push(json::object());
  }
  bool key(string_t& k) override {
    key_ = std::move(k);
    return true;
  }
  bool end_object() override {
    --depth_;
    if (depth_ == 1) {
      fn_(rec_);
      ++count_;
      return true;
    }
    stack_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override {
    ++depth_;
    if (depth_ == 1) return true;
    if (depth_ == 2) return fail("records must be JSON objects");
    return push(json::array());
  }
  bool end_array() override {
    --depth_;
    if (depth_ >= 2) stack_.pop_back();
    return true;
  }
  bool parse_error(std::size_t pos, const std::string&, const nlohmann::detail::exception& e) override {
    error_ = "not valid JSON at byte " + std::to_string(pos) + ": " + e.what();
    return false;
  }
  const std::string& error() const { return error_; }
  size_t count() const { return count_; }

 private:
  bool fail(const std::string& m) {
    error_ = m;
    return false;
  }
  bool put(json v) {
    if (depth_ < 2) return fail("records must be JSON objects");
    json* top = stack_.back();
    if (top->is_array())
      top->push_back(std::move(v));
    else
      (*top)[key_] = std::move(v);
    return true;
  }
  bool push(json v) {
    if (depth_ < 2) return fail("records must be JSON objects");
    json* top = stack_.back();
    json* child;
    if (top->is_array()) {
      top->push_back(std::move(v));
      child = &top->back();
    } else {
      child = &((*top)[key_] = std::move(v));
    }
    stack_.push_back(child);
    return true;
  }
  std::function<void(json&)> fn_;
  json rec_;
  std::vector<json*> stack_;
  std::string key_, error_;
  int depth_ = 0;
  size_t count_ = 0;
};

Rigid3 rigid_from_qt(const std::vector<double>& q, const std::vector<double>& t) {
  Rigid3 r;
  quaternion_to_matrix(q.data(), r.rotation);
  for (int i = 0; i < 3; ++i) r.translation[i] = t[i];
  return r;
}
double yaw_of(const Rigid3& r) { return std::atan2(r.rotation[3], r.rotation[0]); }
}  // namespace

void quaternion_to_matrix(const double q[4], double R[9]) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  R[0] = 1 - 2 * (y * y + z * z), R[1] = 2 * (x * y - w * z), R[2] = 2 * (x * z + w * y);
  R[3] = 2 * (x * y + w * z), R[4] = 1 - 2 * (x * x + z * z), R[5] = 2 * (y * z - w * x);
  R[6] = 2 * (x * z - w * y), R[7] = 2 * (y * z + w * x), R[8] = 1 - 2 * (x * x + y * y);
}

DrivingCommand nuscenes_command(const std::vector<geom::Vec2>& f) {
  if (f.empty()) return DrivingCommand::Straight;
  const double x_end = f.back().x;
  if (x_end >= 2.0) return DrivingCommand::Right;
  if (x_end <= -2.0) return DrivingCommand::Left;
  return DrivingCommand::Straight;
}

AgentType nuscenes_agent_type(const std::string& c) {
  auto starts = [&](const char* p) { return c.rfind(p, 0) == 0; };
  if (c == "vehicle.bicycle" || c == "vehicle.motorcycle") return AgentType::Bicycle;
  if (starts("vehicle.")) return AgentType::Vehicle;
  if (starts("human.pedestrian.")) return AgentType::Pedestrian;
  if (c == "movable_object.trafficcone") return AgentType::TrafficCone;
  if (c == "movable_object.barrier") return AgentType::Barrier;
  return AgentType::GenericObject;
}

// ---- the tables ----------------------------------------------------------------------------
struct NuscTables {
  struct SceneRec {
    std::string token, name, log_token, first, last;
    int nbr_samples = 0;
    std::vector<int> samples;  // keyframes in order (sample.next chain)
  };
  struct SampleRec {
    std::string token, scene_token, prev, next;
    int64_t timestamp = 0;
    int scene = -1;
    std::map<std::string, int> data;  // channel -> keyframe sample_data index
    std::vector<int> anns;
  };
  struct SdRec {
    std::string token, sample_token, ego_pose_token, cs_token, filename, channel;
    int width = 0, height = 0;
    int64_t timestamp = 0;
  };
  struct CsRec {
    Rigid3 T;
    std::vector<double> K;  // 9 (cameras) or empty
    std::string channel;
  };
  struct AnnRec {
    std::string token, sample_token, instance_token, prev, next;
    double t[3], size[3], q[4];
    int lidar = 0, radar = 0, visibility = 0;
    int sample = -1;
  };
  struct LogRec {
    std::string logfile, location, vehicle;
  };
  std::string dir;  // ROOT/VERSION
  const NuscenesTableBytes* mem = nullptr;  // the tables' bytes, when not read from dir
  std::vector<SceneRec> scenes;
  std::vector<SampleRec> samples;
  std::vector<SdRec> sd;
  std::vector<AnnRec> anns;
  std::unordered_map<std::string, int> scene_idx, sample_idx, ann_idx;
  std::unordered_map<std::string, CsRec> cs;
  std::unordered_map<std::string, Rigid3> ego;
  std::unordered_map<std::string, std::string> sensor_channel, instance_category, category_name;
  std::unordered_map<std::string, LogRec> logs;
  std::unordered_map<std::string, int> visibility_level;

  std::string table(const std::string& name) const { return dir + "/" + name + ".json"; }
  void read(const std::string& name, const std::function<void(json&)>& fn) const {
    const std::string path = table(name);
    const std::string* bytes = nullptr;
    std::FILE* f = nullptr;
    if (mem) {
      auto it = mem->find(name);
      if (it != mem->end()) bytes = &it->second;
    } else {
      f = std::fopen(path.c_str(), "rb");
    }
    if (!f && !bytes) throw FileError(path, "missing nuScenes table '" + name + "' (expected in " + dir + ")");
    RecordSax sax([&](json& r) {
      try {
        fn(r);
      } catch (const FileError&) {
        throw;
      } catch (const std::exception& e) {  // nlohmann's, and the field checks' prix::Error
        std::string tok = r.contains("token") && r["token"].is_string() ? r["token"].get<std::string>() : "?";
        throw FileError(path, "record " + tok + ": " + e.what());
      }
    });
    bool ok = false;
    try {
      ok = bytes ? json::sax_parse(*bytes, &sax) : json::sax_parse(f, &sax);  // the same SAX parser
    } catch (...) {
      if (f) std::fclose(f);
      throw;
    }
    if (f) std::fclose(f);
    if (!ok) throw FileError(path, sax.error().empty() ? "not a JSON array of records" : sax.error());
  }
  [[noreturn]] void dangling(const std::string& table_name, const std::string& rec, const std::string& field,
                             const std::string& tok, const std::string& target) const {
    throw FileError(table(table_name), "record " + rec + ": " + field + " '" + tok + "' is not a token of " + target + ".json");
  }
};

namespace {
std::string S(const json& r, const char* k) { return r.at(k).get<std::string>(); }
// Every number the reader keeps is bounded: nuScenes' global frame spans a few km, boxes and
// quaternion parts are small, so |x| <= 1e7 is generous; a pose of 1e308 (or one that overflowed
// to inf while parsing) made plausible-looking metrics out of overflowed arithmetic.
constexpr double kMaxAbsValue = 1e7;
void check_bounded(const std::vector<double>& v, const char* k) {
  for (double x : v)
    if (!std::isfinite(x) || std::fabs(x) > kMaxAbsValue) {
      std::ostringstream os;
      os << k << " must hold finite numbers within +-1e7, not " << x;
      throw Error(os.str());
    }
}
std::vector<double> V(const json& r, const char* k, size_t n) {
  auto v = r.at(k).get<std::vector<double>>();
  if (v.size() != n) throw Error(std::string(k) + " must hold " + std::to_string(n) + " numbers");
  check_bounded(v, k);
  if (n == 4 && std::string(k) == "rotation") {  // a [w, x, y, z] unit quaternion
    const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
    if (std::fabs(norm - 1) > 0.01) throw Error("rotation must be a unit quaternion, its norm is " + std::to_string(norm));
  }
  return v;
}
// An integer field in [lo, hi] (nlohmann's get<int64_t> casts a float as it is: UB past int64).
int64_t I(const json& r, const char* k, int64_t lo, int64_t hi) {
  const json& v = r.at(k);
  const bool ok = v.is_number_unsigned() ? v.get<uint64_t>() <= (uint64_t)hi
                                         : v.is_number_integer() && v.get<int64_t>() >= lo && v.get<int64_t>() <= hi;
  if (!ok) throw Error(std::string(k) + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], not " + v.dump());
  return v.get<int64_t>();
}
int Iopt(const json& r, const char* k) {
  return r.contains(k) ? (int)I(r, k, 0, std::numeric_limits<int>::max()) : 0;
}
// Microsecond time stamps: non-negative and below 2^62, so differences of two never overflow.
int64_t utime(const json& r, const char* k) { return I(r, k, 0, int64_t(1) << 62); }
}  // namespace

NuscenesSource::NuscenesSource(std::string root, std::string version)
    : root_(std::move(root)), version_(std::move(version)), t_(std::make_unique<NuscTables>()) {
  while (root_.size() > 1 && root_.back() == '/') root_.pop_back();
  const std::string dir = root_ + "/" + version_;
  if (!fs::is_directory(root_)) throw FileError(root_, "no such nuScenes root folder");
  if (!fs::is_directory(dir)) {
    std::string hint;
    for (const char* v : {"v1.0-trainval", "v1.0-mini", "v1.0-test"})
      if (v != version_ && fs::is_directory(root_ + "/" + v)) hint += std::string(hint.empty() ? "" : ", ") + v;
    throw FileError(dir, "no table folder for version " + version_ +
                             (hint.empty() ? "" : " (found " + hint + ": add ,version=" + hint.substr(0, hint.find(',')) + ")"));
  }
  open(nullptr);
}

NuscenesSource::NuscenesSource(std::string root, std::string version, const NuscenesTableBytes& tables)
    : root_(std::move(root)), version_(std::move(version)), t_(std::make_unique<NuscTables>()) {
  while (root_.size() > 1 && root_.back() == '/') root_.pop_back();
  open(&tables);
}

namespace {
// sensor, calibrated_sensor, the keyframe sample_data of the six cameras and LIDAR_TOP, and the
// ego poses they use; each reference checked.
void read_sensor_tables(NuscTables& T) {
  T.read("sensor", [&](json& r) { T.sensor_channel[S(r, "token")] = S(r, "channel"); });
  T.read("calibrated_sensor", [&](json& r) {
    NuscTables::CsRec c;
    c.T = rigid_from_qt(V(r, "rotation", 4), V(r, "translation", 3));
    const std::string tok = S(r, "token"), st = S(r, "sensor_token");
    auto it = T.sensor_channel.find(st);
    if (it == T.sensor_channel.end()) T.dangling("calibrated_sensor", tok, "sensor_token", st, "sensor");
    c.channel = it->second;
    const json& k = r.at("camera_intrinsic");
    for (auto& row : k)
      for (auto& x : row) c.K.push_back(x.get<double>());
    if (!c.K.empty() && c.K.size() != 9) throw Error("camera_intrinsic must be 3x3");
    check_bounded(c.K, "camera_intrinsic");
    T.cs[tok] = std::move(c);
  });
  std::unordered_set<std::string> wanted{kCams, kCams + 6};
  wanted.insert("LIDAR_TOP");
  T.read("sample_data", [&](json& r) {
    if (!r.at("is_key_frame").get<bool>()) return;
    const std::string tok = S(r, "token"), cst = S(r, "calibrated_sensor_token");
    auto it = T.cs.find(cst);
    if (it == T.cs.end()) T.dangling("sample_data", tok, "calibrated_sensor_token", cst, "calibrated_sensor");
    if (!wanted.count(it->second.channel)) return;
    NuscTables::SdRec d;
    d.token = tok;
    d.sample_token = S(r, "sample_token");
    d.ego_pose_token = S(r, "ego_pose_token");
    d.cs_token = cst;
    d.filename = S(r, "filename");
    d.channel = it->second.channel;
    d.timestamp = utime(r, "timestamp");
    d.width = Iopt(r, "width");
    d.height = Iopt(r, "height");
    T.sd.push_back(std::move(d));
  });
  std::unordered_set<std::string> poses;
  for (auto& d : T.sd) poses.insert(d.ego_pose_token);
  T.read("ego_pose", [&](json& r) {
    std::string tok = S(r, "token");
    if (poses.count(tok)) T.ego[tok] = rigid_from_qt(V(r, "rotation", 4), V(r, "translation", 3));
  });
}

// log, category, instance, visibility, scene, sample (prev / next checked) and the devkit's
// reverse index sample.data.
void read_scene_tables(NuscTables& T) {
  T.read("log", [&](json& r) { T.logs[S(r, "token")] = {S(r, "logfile"), S(r, "location"), r.value("vehicle", "")}; });
  T.read("category", [&](json& r) { T.category_name[S(r, "token")] = S(r, "name"); });
  T.read("instance", [&](json& r) {
    const std::string tok = S(r, "token"), c = S(r, "category_token");
    if (!T.category_name.count(c)) T.dangling("instance", tok, "category_token", c, "category");
    T.instance_category[tok] = c;
  });
  T.read("visibility", [&](json& r) {
    const std::string tok = S(r, "token");
    const std::string lvl = S(r, "level");  // "v0-40" ... ; the token itself is "1".."4"
    int v = 0;
    try {
      v = std::stoi(tok);
    } catch (const std::exception&) {
      v = 0;
    }
    T.visibility_level[tok] = v;
    (void)lvl;
  });
  T.read("scene", [&](json& r) {
    NuscTables::SceneRec s;
    s.token = S(r, "token");
    s.name = S(r, "name");
    s.log_token = S(r, "log_token");
    s.first = S(r, "first_sample_token");
    s.last = S(r, "last_sample_token");
    s.nbr_samples = Iopt(r, "nbr_samples");
    if (!T.logs.count(s.log_token)) T.dangling("scene", s.token, "log_token", s.log_token, "log");
    if (T.scene_idx.count(s.token)) throw FileError(T.table("scene"), "record " + s.token + ": duplicate token");
    T.scene_idx[s.token] = (int)T.scenes.size();
    T.scenes.push_back(std::move(s));
  });
  T.read("sample", [&](json& r) {
    NuscTables::SampleRec s;
    s.token = S(r, "token");
    s.scene_token = S(r, "scene_token");
    s.prev = S(r, "prev");
    s.next = S(r, "next");
    s.timestamp = utime(r, "timestamp");
    auto it = T.scene_idx.find(s.scene_token);
    if (it == T.scene_idx.end()) T.dangling("sample", s.token, "scene_token", s.scene_token, "scene");
    if (T.sample_idx.count(s.token)) throw FileError(T.table("sample"), "record " + s.token + ": duplicate token");
    s.scene = it->second;
    T.sample_idx[s.token] = (int)T.samples.size();
    T.samples.push_back(std::move(s));
  });
  for (auto& s : T.samples) {
    if (!s.prev.empty() && !T.sample_idx.count(s.prev)) T.dangling("sample", s.token, "prev", s.prev, "sample");
    if (!s.next.empty() && !T.sample_idx.count(s.next)) T.dangling("sample", s.token, "next", s.next, "sample");
  }
  // Reverse index sample.data (devkit): channel -> keyframe sample_data.
  for (size_t i = 0; i < T.sd.size(); ++i) {
    auto& d = T.sd[i];
    auto it = T.sample_idx.find(d.sample_token);
    if (it == T.sample_idx.end()) T.dangling("sample_data", d.token, "sample_token", d.sample_token, "sample");
    if (!T.ego.count(d.ego_pose_token)) T.dangling("sample_data", d.token, "ego_pose_token", d.ego_pose_token, "ego_pose");
    T.samples[it->second].data[d.channel] = (int)i;
  }
}

// sample_annotation with its references, prev / next checked, listed under its sample.
void read_annotations(NuscTables& T) {
  T.read("sample_annotation", [&](json& r) {
    NuscTables::AnnRec a;
    a.token = S(r, "token");
    a.sample_token = S(r, "sample_token");
    a.instance_token = S(r, "instance_token");
    a.prev = S(r, "prev");
    a.next = S(r, "next");
    auto t = V(r, "translation", 3), sz = V(r, "size", 3), q = V(r, "rotation", 4);
    std::copy(t.begin(), t.end(), a.t);
    std::copy(sz.begin(), sz.end(), a.size);
    std::copy(q.begin(), q.end(), a.q);
    a.lidar = Iopt(r, "num_lidar_pts");
    a.radar = Iopt(r, "num_radar_pts");
    const std::string vis = r.value("visibility_token", "");
    auto vit = T.visibility_level.find(vis);
    if (vit == T.visibility_level.end()) T.dangling("sample_annotation", a.token, "visibility_token", vis, "visibility");
    a.visibility = vit->second;
    auto sit = T.sample_idx.find(a.sample_token);
    if (sit == T.sample_idx.end()) T.dangling("sample_annotation", a.token, "sample_token", a.sample_token, "sample");
    a.sample = sit->second;
    if (!T.instance_category.count(a.instance_token))
      T.dangling("sample_annotation", a.token, "instance_token", a.instance_token, "instance");
    if (T.ann_idx.count(a.token)) throw FileError(T.table("sample_annotation"), "record " + a.token + ": duplicate token");
    T.ann_idx[a.token] = (int)T.anns.size();
    T.anns.push_back(std::move(a));
  });
  for (size_t i = 0; i < T.anns.size(); ++i) {
    auto& a = T.anns[i];
    if (!a.prev.empty() && !T.ann_idx.count(a.prev)) T.dangling("sample_annotation", a.token, "prev", a.prev, "sample_annotation");
    if (!a.next.empty() && !T.ann_idx.count(a.next)) T.dangling("sample_annotation", a.token, "next", a.next, "sample_annotation");
    T.samples[a.sample].anns.push_back((int)i);
  }
}

// Each scene's keyframes (first_sample_token, then sample.next inside the scene), each with its
// seven keyframe records; every sample must be on its scene's chain.
void link_scene_chains(NuscTables& T) {
  // Keyframes of each scene: first_sample_token, then sample.next inside the scene.
  std::vector<char> on_chain(T.samples.size(), 0);
  for (auto& sc : T.scenes) {
    auto it = T.sample_idx.find(sc.first);
    if (it == T.sample_idx.end()) T.dangling("scene", sc.token, "first_sample_token", sc.first, "sample");
    int k = it->second;
    while (k >= 0) {
      if (sc.samples.size() > T.samples.size()) throw FileError(T.table("sample"), "sample.next chain of " + sc.name + " loops");
      const auto& s = T.samples[k];
      if (s.scene_token != sc.token)
        throw FileError(T.table("sample"), "record " + s.token + ": reached from " + sc.name + " but its scene_token is " + s.scene_token);
      for (const char* ch : {"LIDAR_TOP", kCams[0], kCams[1], kCams[2], kCams[3], kCams[4], kCams[5]})
        if (!s.data.count(ch))
          throw FileError(T.table("sample_data"), "no keyframe " + std::string(ch) + " record for sample " + s.token + " (" + sc.name + ")");
      sc.samples.push_back(k);
      on_chain[k] = 1;
      k = s.next.empty() ? -1 : T.sample_idx.at(s.next);
    }
  }
  // Scene::load finds a keyframe on its scene's chain: a sample off it (has() accepts its token)
  // would have no place in the scene and no checked sample_data.
  for (size_t k = 0; k < T.samples.size(); ++k)
    if (!on_chain[k])
      throw FileError(T.table("sample"), "record " + T.samples[k].token + ": not on the sample.next chain of its scene " +
                                             T.scenes[T.samples[k].scene].name + " (from first_sample_token)");
}
}  // namespace

void NuscenesSource::open(const NuscenesTableBytes* tables) {
  auto t0 = std::chrono::steady_clock::now();
  NuscTables& T = *t_;
  T.dir = root_ + "/" + version_;
  T.mem = tables;
  read_sensor_tables(T);
  read_scene_tables(T);
  read_annotations(T);
  link_scene_chains(T);
  open_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

NuscenesSource::~NuscenesSource() = default;

std::string NuscenesSource::name() const { return "nuscenes:" + root_ + ",version=" + version_; }

std::vector<std::string> NuscenesSource::splits() const {
  if (version_ == "v1.0-test") return {"test"};
  return {"train", "val", "mini_train", "mini_val"};
}

std::vector<std::string> NuscenesSource::tokens(const std::string& split) const {
  const auto& names = nuscenes_split_scenes(split);
  std::unordered_map<std::string, int> by_name;
  for (size_t i = 0; i < t_->scenes.size(); ++i) by_name[t_->scenes[i].name] = (int)i;
  std::vector<std::string> out;
  for (auto& n : names) {
    auto it = by_name.find(n);
    if (it == by_name.end()) continue;
    for (int k : t_->scenes[it->second].samples) out.push_back(t_->samples[k].token);
  }
  return out;
}

bool NuscenesSource::has(const std::string& token) const { return t_->sample_idx.count(token) > 0; }

std::vector<std::string> NuscenesSource::scene_names() const {
  std::vector<std::string> v;
  for (auto& s : t_->scenes) v.push_back(s.name);
  return v;
}

std::string NuscenesSource::scene_name_of(const std::string& token) const {
  auto it = t_->sample_idx.find(token);
  if (it == t_->sample_idx.end()) throw Error(name() + ": no sample '" + token + "'");
  return t_->scenes[t_->samples[it->second].scene].name;
}

// ---- CAN bus -------------------------------------------------------------------------------
struct NuscenesSource::CanData {
  bool present = false;
  std::string pose_file, steer_file;
  std::vector<int64_t> pose_utime, steer_utime;
  std::vector<std::array<double, 9>> pose;  // accel, rotation_rate, vel
  std::vector<double> steer;
};

namespace {
size_t nearest(const std::vector<int64_t>& u, int64_t t) {
  auto it = std::lower_bound(u.begin(), u.end(), t);
  if (it == u.end()) return u.size() - 1;
  size_t i = it - u.begin();
  if (i > 0 && t - u[i - 1] <= u[i] - t) return i - 1;  // ties go to the earlier message
  return i;
}
std::vector<json> read_can_list(const std::string& path) {
  json j;
  try {
    j = json::parse(read_file(path));
  } catch (const prix::Error&) {
    throw;
  } catch (const std::exception& e) {
    throw FileError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_array() || j.empty()) throw FileError(path, "expected a non-empty JSON array of CAN messages");
  return j.get<std::vector<json>>();
}
}  // namespace

const NuscenesSource::CanData& NuscenesSource::can_of(const std::string& scene_name) const {
  std::lock_guard<std::mutex> lock(can_mu_);
  auto it = can_.find(scene_name);
  if (it != can_.end()) return *it->second;
  auto d = std::make_shared<CanData>();
  check_plain_name(scene_name, t_->table("scene"), "scene name");  // names the CAN bus files
  d->pose_file = root_ + "/can_bus/" + scene_name + "_pose.json";
  d->steer_file = root_ + "/can_bus/" + scene_name + "_steeranglefeedback.json";
  if (file_exists(d->pose_file)) {
    d->present = true;
    std::vector<std::pair<int64_t, std::array<double, 9>>> p;
    for (auto& m : read_can_list(d->pose_file)) {
      try {
        std::array<double, 9> v{};
        auto a = m.at("accel").get<std::vector<double>>(), rr = m.at("rotation_rate").get<std::vector<double>>(),
             ve = m.at("vel").get<std::vector<double>>();
        if (a.size() != 3 || rr.size() != 3 || ve.size() != 3) throw Error("accel, rotation_rate and vel must hold 3 numbers");
        check_bounded(a, "accel"), check_bounded(rr, "rotation_rate"), check_bounded(ve, "vel");
        for (int i = 0; i < 3; ++i) v[i] = a[i], v[3 + i] = rr[i], v[6 + i] = ve[i];
        p.push_back({utime(m, "utime"), v});
      } catch (const std::exception& e) {
        throw FileError(d->pose_file, std::string("bad pose message: ") + e.what());
      }
    }
    std::stable_sort(p.begin(), p.end(), [](auto& a, auto& b) { return a.first < b.first; });
    for (auto& [u, v] : p) d->pose_utime.push_back(u), d->pose.push_back(v);
    if (!file_exists(d->steer_file))
      throw FileError(d->steer_file, "missing (the CAN bus expansion has " + d->pose_file + " for this scene)");
    std::vector<std::pair<int64_t, double>> s;
    for (auto& m : read_can_list(d->steer_file)) {
      try {
        const double value = m.at("value").get<double>();
        check_bounded({value}, "value");
        s.push_back({utime(m, "utime"), value});
      } catch (const std::exception& e) {
        throw FileError(d->steer_file, std::string("bad steeranglefeedback message: ") + e.what());
      }
    }
    std::stable_sort(s.begin(), s.end(), [](auto& a, auto& b) { return a.first < b.first; });
    for (auto& [u, v] : s) d->steer_utime.push_back(u), d->steer.push_back(v);
  }
  can_[scene_name] = d;
  return *d;
}

namespace {
// The six cameras of keyframe `cur`: intrinsics, camera -> ego at the lidar time (`ego_lidar_inv`
// is that ego pose inverted), the image path inside the nuScenes root (symlinks included: a
// filename of ../../etc/hostname is refused) and, with_images, the checked image.
std::vector<Camera> nusc_cameras(const NuscTables& T, const std::string& root, const NuscTables::SampleRec& cur,
                                 const Rigid3& ego_lidar_inv, bool with_images, const std::string& token) {
  std::vector<Camera> cams;
  for (const char* ch : kCams) {
    const auto& d = T.sd[cur.data.at(ch)];
    const auto& c = T.cs.at(d.cs_token);
    if (c.K.size() != 9) throw FileError(T.table("calibrated_sensor"), "record " + d.cs_token + ": " + ch + " has no camera_intrinsic");
    Camera cam;
    cam.name = ch;
    cam.width = d.width, cam.height = d.height;
    cam.fx = c.K[0], cam.fy = c.K[4], cam.cx = c.K[2], cam.cy = c.K[5];
    const Rigid3 X = c.T.then(T.ego.at(d.ego_pose_token)).then(ego_lidar_inv);
    std::copy(X.rotation, X.rotation + 9, cam.rotation);
    std::copy(X.translation, X.translation + 3, cam.translation);
    // Inside the nuScenes root, symlinks included: a filename of ../../etc/hostname is refused.
    cam.image_path = resolve_under(root, d.filename, T.table("sample_data"), "record " + d.token + ": filename");
    if (with_images) {
      if (!file_exists(cam.image_path))
        throw FileError(cam.image_path, "missing image of " + std::string(ch) + " for sample " + token + " (sample_data " + d.token + ")");
      RgbImage img = read_image_rgb(cam.image_path);
      if (cam.width == 0 && cam.height == 0) cam.width = img.width, cam.height = img.height;
      if (img.width != cam.width || img.height != cam.height)
        throw FileError(cam.image_path, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                            ", sample_data " + d.token + " says " + std::to_string(cam.width) + "x" +
                                            std::to_string(cam.height));
      cam.image_rgb = std::move(img.rgb);
    }
    cams.push_back(std::move(cam));
  }

  return cams;
}

// The annotations of the keyframes t = -2 ... +6 s around keyframe i of scene `sc` (n keyframes),
// with the devkit's box velocities (0 where it gives NaN).
std::vector<AgentFrame> nusc_agent_frames(const NuscTables& T, const NuscTables::SceneRec& sc, int i, int n) {
  std::vector<AgentFrame> frames;
  auto velocity = [&](const NuscTables::AnnRec& a, double& vx, double& vy) {
    vx = vy = 0;  // the devkit's NaN
    const bool hp = !a.prev.empty(), hn = !a.next.empty();
    if (!hp && !hn) return;
    const auto& first = hp ? T.anns[T.ann_idx.at(a.prev)] : a;
    const auto& last = hn ? T.anns[T.ann_idx.at(a.next)] : a;
    const double dt = 1e-6 * (T.samples[last.sample].timestamp - T.samples[first.sample].timestamp);
    const double max_dt = (hp && hn) ? 3.0 : 1.5;
    if (dt > max_dt || dt == 0) return;
    vx = (last.t[0] - first.t[0]) / dt, vy = (last.t[1] - first.t[1]) / dt;
  };
  for (int k = std::max(0, i - kAgentPast); k <= std::min(n - 1, i + kMetricSteps); ++k) {
    AgentFrame f;
    f.t_s = 0.5 * (k - i);
    for (int ai : T.samples[sc.samples[k]].anns) {
      const auto& a = T.anns[ai];
      Agent g;
      g.token = a.instance_token;
      g.category = T.category_name.at(T.instance_category.at(a.instance_token));
      g.type = nuscenes_agent_type(g.category);
      double R[9];
      quaternion_to_matrix(a.q, R);
      g.box.center = {a.t[0], a.t[1], std::atan2(R[3], R[0])};
      g.box.width = a.size[0], g.box.length = a.size[1], g.height = a.size[2];
      g.z = a.t[2];
      velocity(a, g.vx, g.vy);
      g.num_lidar_pts = a.lidar, g.num_radar_pts = a.radar, g.visibility = a.visibility;
      f.agents.push_back(std::move(g));
    }
    frames.push_back(std::move(f));
  }
  return frames;
}
}  // namespace

// ---- one keyframe -> Scene -----------------------------------------------------------------
namespace {
// The ego states of keyframe i's scene window into `out` (history, current, future; padded past
// the scene's end with the last state, future_mask saying which are real): velocity and
// acceleration from the CAN bus (`can_at`, when the scene has it), else velocity by central
// differences of the keyframe poses.
void nusc_ego_states(const NuscTables& T, const NuscTables::SceneRec& sc, int i, int n,
                     const std::function<void(int64_t, std::array<double, 10>&)>& can_at, Scene& out) {
  const int h0 = std::max(0, i - kHistory);
  std::vector<Rigid3> ego3;
  std::vector<int64_t> times;
  for (int k = h0; k < std::min(n, i + kFuture + 1); ++k) {
    const auto& s = T.samples[sc.samples[k]];
    ego3.push_back(T.ego.at(T.sd[s.data.at("LIDAR_TOP")].ego_pose_token));
    times.push_back(s.timestamp);
  }
  const int real = (int)ego3.size();
  out.current_index = i - h0;
  for (int k = 0; k < real; ++k) {
    EgoState e;
    const Rigid3& E = ego3[k];
    e.rear_axle = {E.translation[0], E.translation[1], yaw_of(E)};
    e.time_us = times[k];
    if (can_at) {
      std::array<double, 10> v{};
      can_at(times[k], v);
      e.ax = v[0], e.ay = v[1], e.vx = v[6], e.vy = v[7];
    } else if (real > 1) {
      const int a = std::max(0, k - 1), b = std::min(real - 1, k + 1);
      const double dt = (times[b] - times[a]) * 1e-6;
      if (dt > 0) {
        const double gx = (ego3[b].translation[0] - ego3[a].translation[0]) / dt;
        const double gy = (ego3[b].translation[1] - ego3[a].translation[1]) / dt;
        const double c = std::cos(e.rear_axle.heading), sn = std::sin(e.rear_axle.heading);
        e.vx = c * gx + sn * gy, e.vy = -sn * gx + c * gy;
      }
    }
    out.ego.push_back(e);
  }
  const int fut_real = real - out.current_index - 1;
  for (int k = 0; k < kFuture; ++k) {
    out.future_mask.push_back(k < fut_real ? 1 : 0);
    if (k >= fut_real) out.ego.push_back(out.ego.back());
  }
}
}  // namespace

Scene NuscenesSource::load(const std::string& token, bool with_images) const {
  const NuscTables& T = *t_;
  auto sit = T.sample_idx.find(token);
  if (sit == T.sample_idx.end()) throw Error(name() + ": no sample (keyframe) '" + token + "'");
  // The sample token names the scene's folder in a converted dataset.
  check_plain_name(token, T.table("sample"), "sample token");
  const auto& cur = T.samples[sit->second];
  const auto& sc = T.scenes[cur.scene];
  const int n = (int)sc.samples.size();
  const int i = (int)(std::find(sc.samples.begin(), sc.samples.end(), sit->second) - sc.samples.begin());
  auto sample_at = [&](int k) -> const NuscTables::SampleRec& { return T.samples[sc.samples[k]]; };
  auto sd_of = [&](const NuscTables::SampleRec& s, const char* ch) -> const NuscTables::SdRec& { return T.sd[s.data.at(ch)]; };
  auto ego_of = [&](const NuscTables::SdRec& d) -> const Rigid3& { return T.ego.at(d.ego_pose_token); };
  auto lidar_global = [&](const NuscTables::SampleRec& s) {
    const auto& d = sd_of(s, "LIDAR_TOP");
    return T.cs.at(d.cs_token).T.then(ego_of(d));
  };

  Scene out;
  out.token = token;
  const auto& log = T.logs.at(sc.log_token);
  out.log_name = log.logfile;
  out.scenario = sc.name;
  out.map.name = log.location;
  out.frame_interval_s = 0.5;
  out.agent_rate_hz = 2.0;

  // CAN (validated against this scene's keyframe times: a file of another scene is refused).
  const CanData& can = can_of(sc.name);
  auto can_at = [&](int64_t t, std::array<double, 10>& v) {
    size_t p = nearest(can.pose_utime, t), q = nearest(can.steer_utime, t);
    auto check = [&](const std::vector<int64_t>& u, size_t k, const std::string& file) {
      if (std::llabs(u[k] - t) > 500000)
        throw FileError(file, "no message within 0.5 s of " + sc.name + "'s keyframe at utime " + std::to_string(t) +
                                  " (the file spans " + std::to_string(u.front()) + " ... " + std::to_string(u.back()) +
                                  "): CAN data of another scene?");
    };
    check(can.pose_utime, p, can.pose_file);
    check(can.steer_utime, q, can.steer_file);
    for (int j = 0; j < 9; ++j) v[j] = can.pose[p][j];
    v[9] = can.steer[q];
  };

  // Ego frames: history, current, future (padded past the scene end).
  nusc_ego_states(T, sc, i, n, can.present ? std::function<void(int64_t, std::array<double, 10>&)>(can_at) : nullptr, out);
  if (can.present) {
    can_at(cur.timestamp, out.can_status);
    out.has_can = true;
  }

  // Metric frame (spec §1.1 / §4.4).
  const auto& lsd = sd_of(cur, "LIDAR_TOP");
  out.has_lidar = true;
  out.lidar_to_ego = T.cs.at(lsd.cs_token).T;
  out.lidar_to_global = lidar_global(cur);
  const Rigid3 g2l = out.lidar_to_global.inverse();
  geom::Vec2 last{0, 0};
  for (int k = 1; k <= kMetricSteps; ++k) {
    if (i + k < n) {
      const Rigid3 L = lidar_global(sample_at(i + k));
      auto p = g2l.apply(L.translation[0], L.translation[1], L.translation[2]);
      last = {p[0], p[1]};
    }
    out.lidar_future.push_back(last);
  }
  out.command = nuscenes_command(out.lidar_future);

  // Cameras: camera -> ego at the lidar time.
  out.cameras = nusc_cameras(T, root_, cur, ego_of(lsd).inverse(), with_images, token);
  out.agent_frames = nusc_agent_frames(T, sc, i, n);
  return out;
}

std::shared_ptr<NuscenesSource> open_nuscenes(const std::string& rest) {
  std::string root = rest, version = "v1.0-trainval";
  const auto comma = rest.find(',');
  if (comma != std::string::npos) {
    root = rest.substr(0, comma);
    std::string opts = rest.substr(comma + 1);
    size_t p = 0;
    while (p <= opts.size()) {
      size_t e = opts.find(',', p);
      std::string kv = opts.substr(p, e == std::string::npos ? std::string::npos : e - p);
      if (kv.rfind("version=", 0) == 0)
        version = kv.substr(8);
      else
        throw Error("nuscenes:" + rest + ": unknown option '" + kv + "' (valid: version=v1.0-trainval|v1.0-mini|v1.0-test)");
      if (e == std::string::npos) break;
      p = e + 1;
    }
    if (version != "v1.0-trainval" && version != "v1.0-mini" && version != "v1.0-test")
      throw Error("nuscenes:" + rest + ": unknown version '" + version + "' (valid: v1.0-trainval, v1.0-mini, v1.0-test)");
  }
  if (root.empty()) throw Error("nuscenes: needs the dataset root (nuscenes:ROOT[,version=V])");
  return std::make_shared<NuscenesSource>(root, version);
}

}  // namespace prix::scene
