#include "prix/scene/navsim_log.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>

#include "prix/core/error.h"
#include "prix/core/atomic_file.h"
#include "prix/io/pickle.h"

namespace prix::scene {
namespace {

using io::Value;
using K = io::Value::Kind;

// Where a value came from, for error messages: "LOG: frame 12 (token ab12...): key 'cams.CAM_F0.data_path'".
struct Where {
  const std::string& source;
  size_t frame;
  std::string token;
  // What the frames may hold in all, in bytes (numbers 8 each, strings their size): a pickle
  // can reference one memo'd list or string thousands of times for a few bytes each, so copies
  // are charged against a multiple of the input's size (io::unpickle charges its own copies alike).
  size_t* budget;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    std::string w = "frame " + std::to_string(frame);
    if (!token.empty()) w += " (token " + token + ")";
    throw FileError(source, w + ": key '" + key + "': " + what);
  }
  void charge(size_t bytes, const std::string& key) const {
    if (bytes > *budget) fail(key, "the log holds more than 16x its size (values shared by reference too often)");
    *budget -= bytes;
  }
};

const Value* need(const Value* dict, const char* key, const Where& w, const std::string& path = "") {
  const std::string full = path.empty() ? key : path + "." + key;
  if (!dict || !dict->is(K::Dict)) w.fail(path.empty() ? "(frame)" : path, "not a dict");
  const Value* v = dict->get(key);
  if (!v) w.fail(full, "missing");
  return v;
}

std::string as_str(const Value* v, const Where& w, const std::string& key) {
  if (v->is(K::Str) || v->is(K::Bytes)) {
    w.charge(v->s.size() + 16, key);
    return v->s;
  }
  w.fail(key, std::string("expected a string, got ") + io::kind_name(v->kind));
}

int64_t as_int(const Value* v, const Where& w, const std::string& key) {
  if (v->is(K::Int)) return v->i;
  if (v->is(K::Bool)) return v->b ? 1 : 0;
  if (v->is(K::Array) && v->array && v->array->shape.empty()) {  // NumPy integer scalar
    const auto& a = *v->array;
    const auto& d = a.descr;
    auto rd = [&](auto t) {
      decltype(t) x;
      std::memcpy(&x, a.bytes.data(), sizeof x);
      return static_cast<int64_t>(x);
    };
    if ((d == "<i8" || d == "<u8") && a.bytes.size() == 8) return rd(int64_t{});
    if ((d == "<i4") && a.bytes.size() == 4) return rd(int32_t{});
    if ((d == "<u4") && a.bytes.size() == 4) return rd(uint32_t{});
  }
  if (v->is(K::BigInt))  // a Python int past 64 bits (e.g. a timestamp of 10^30)
    w.fail(key, "integer out of range (" + std::to_string(v->s.size()) + " bytes; at most 64 bits)");
  w.fail(key, std::string("expected an integer, got ") + io::kind_name(v->kind));
}

bool as_bool(const Value* v, const Where& w, const std::string& key) {
  if (v->is(K::Bool)) return v->b;
  if (v->is(K::Int)) return v->i != 0;
  if (v->is(K::Array) && v->array && v->array->shape.empty() && v->array->bytes.size() == 1)
    return v->array->bytes[0] != 0;
  w.fail(key, std::string("expected a bool, got ") + io::kind_name(v->kind));
}

// Element `i` of a numeric NumPy array as double.
double array_elem(const io::NdArray& a, size_t i, const Where& w, const std::string& key) {
  const std::string& d = a.descr;
  auto rd = [&](auto t) {
    decltype(t) x;
    std::memcpy(&x, a.bytes.data() + i * sizeof x, sizeof x);
    return static_cast<double>(x);
  };
  if (d == "<f8") return rd(double{});
  if (d == "<f4") return rd(float{});
  if (d == "<i8") return rd(int64_t{});
  if (d == "<i4") return rd(int32_t{});
  if (d == "<u8") return rd(uint64_t{});
  if (d == "<u4") return rd(uint32_t{});
  if (d == "<i2") return rd(int16_t{});
  if (d == "|u1" || d == "<u1") return rd(uint8_t{});
  if (d == "|i1" || d == "<i1") return rd(int8_t{});
  if (d == "|b1" || d == "<b1") return rd(uint8_t{});
  w.fail(key, "unsupported array dtype " + d);
}

// Elements of an array; its shape is checked (io::unpickle checks numeric arrays' shapes against
// their bytes, not string or object arrays').
size_t array_size(const io::NdArray& a, const Where& w, const std::string& key) {
  size_t n = 1;
  for (auto s : a.shape) {
    if (s < 0) w.fail(key, "negative array dimension");
    if (s != 0 && n > std::numeric_limits<size_t>::max() / static_cast<size_t>(s)) w.fail(key, "array shape overflows");
    n *= static_cast<size_t>(s);
  }
  return n;
}

// A flat list of numbers from a NumPy array (any shape, C or Fortran order -> C order), a list /
// tuple of numbers or NumPy scalars, or nested lists. Row-major.
void flatten(const Value* v, std::vector<double>& out, const Where& w, const std::string& key, int depth = 0) {
  if (depth > 4) w.fail(key, "nested too deeply");
  switch (v->kind) {
    case K::Int: w.charge(8, key); out.push_back(static_cast<double>(v->i)); return;
    case K::Float: w.charge(8, key); out.push_back(v->f); return;
    case K::Bool: w.charge(8, key); out.push_back(v->b ? 1.0 : 0.0); return;
    case K::List:
    case K::Tuple:
      w.charge(v->items.size(), key);  // empty lists shared by reference cost time, not numbers
      for (auto* it : v->items) flatten(it, out, w, key, depth + 1);
      return;
    case K::Array: {
      if (!v->array) break;
      const auto& a = *v->array;
      if (!v->items.empty() || io::numpy_item_size(a.descr) == 0) {
        w.charge(v->items.size(), key);
        for (auto* it : v->items) flatten(it, out, w, key, depth + 1);
        if (v->items.empty() && array_size(a, w, key) != 0) w.fail(key, "non-numeric array (" + a.descr + ")");
        return;
      }
      // An array whose data was not bytes (a list, or none) has a shape but no bytes behind it.
      const size_t n = array_size(a, w, key), item = io::numpy_item_size(a.descr);
      if (n > a.bytes.size() / item || n * item != a.bytes.size())
        w.fail(key, "an array of " + std::to_string(n) + " x " + a.descr + " has " + std::to_string(a.bytes.size()) + " bytes");
      w.charge(8 * n, key);
      if (!a.fortran || a.shape.size() < 2) {
        for (size_t i = 0; i < n; ++i) out.push_back(array_elem(a, i, w, key));
      } else {  // Fortran order: element (r, c) of a 2-D array sits at c * rows + r
        if (a.shape.size() != 2) w.fail(key, "Fortran-ordered arrays above 2-D are not supported");
        const size_t rows = a.shape[0], cols = a.shape[1];
        for (size_t r = 0; r < rows; ++r)
          for (size_t c = 0; c < cols; ++c) out.push_back(array_elem(a, c * rows + r, w, key));
      }
      return;
    }
    default: break;
  }
  w.fail(key, std::string("expected numbers, got ") + io::kind_name(v->kind));
}

template <size_t N>
std::array<double, N> fixed(const Value* v, const Where& w, const std::string& key) {
  std::vector<double> f;
  flatten(v, f, w, key);
  if (f.size() != N) w.fail(key, "expected " + std::to_string(N) + " numbers, got " + std::to_string(f.size()));
  std::array<double, N> a{};
  for (size_t i = 0; i < N; ++i) a[i] = f[i];
  return a;
}

// A list of strings: a Python list/tuple of str, or a NumPy array of str (object or '<U').
std::vector<std::string> strings(const Value* v, const Where& w, const std::string& key) {
  std::vector<std::string> out;
  if (v->is(K::List) || v->is(K::Tuple)) {
    for (auto* it : v->items) out.push_back(as_str(it, w, key));
    return out;
  }
  if (v->is(K::Array) && v->array) {
    const auto& a = *v->array;
    if (!v->items.empty()) {
      for (auto* it : v->items) out.push_back(as_str(it, w, key));
      return out;
    }
    const size_t n = array_size(a, w, key);
    if (n == 0) return out;  // e.g. an empty float64 gt_names of a frame without boxes
    if (a.descr.size() > 2 && a.descr[1] == 'U') {
      // UCS-4 code points, NUL-padded to the item width.
      size_t width = 0;
      for (size_t c = 2; c < a.descr.size(); ++c) {
        if (a.descr[c] < '0' || a.descr[c] > '9' || width > (size_t(1) << 32)) w.fail(key, "bad string dtype " + a.descr);
        width = width * 10 + size_t(a.descr[c] - '0');
      }
      if (width == 0 || n > a.bytes.size() / 4 / width || a.bytes.size() != n * width * 4)
        w.fail(key, "string array of the wrong size");
      w.charge(n * 16 + a.bytes.size(), key);
      for (size_t i = 0; i < n; ++i) {
        std::string s;
        for (size_t c = 0; c < width; ++c) {
          uint32_t cp;
          std::memcpy(&cp, a.bytes.data() + (i * width + c) * 4, 4);
          if (cp == 0) break;
          if (cp < 0x80) s += static_cast<char>(cp);
          else if (cp < 0x800) s += static_cast<char>(0xC0 | (cp >> 6)), s += static_cast<char>(0x80 | (cp & 0x3F));
          else if (cp < 0x10000)
            s += static_cast<char>(0xE0 | (cp >> 12)), s += static_cast<char>(0x80 | ((cp >> 6) & 0x3F)),
                s += static_cast<char>(0x80 | (cp & 0x3F));
          else
            s += static_cast<char>(0xF0 | (cp >> 18)), s += static_cast<char>(0x80 | ((cp >> 12) & 0x3F)),
                s += static_cast<char>(0x80 | ((cp >> 6) & 0x3F)), s += static_cast<char>(0x80 | (cp & 0x3F));
        }
        out.push_back(s);
      }
      return out;
    }
    w.fail(key, "expected strings, got an array of " + a.descr);
  }
  w.fail(key, std::string("expected a list of strings, got ") + io::kind_name(v->kind));
}

std::optional<std::string> opt_str(const Value* dict, const char* key, const Where& w) {
  const Value* v = dict->get(key);
  if (!v || v->is(K::None)) return std::nullopt;
  return as_str(v, w, key);
}

// frame.traffic_lights: (lane_connector_id, is_red) pairs; ids may be strings or integers.
void read_traffic_lights(const Value* d, const Where& w, NavsimFrame& f) {
  const Value* tl = need(d, "traffic_lights", w);
  if (!tl->is(K::List) && !tl->is(K::Tuple)) w.fail("traffic_lights", "expected a list of (lane_connector_id, is_red)");
  for (auto* e : tl->items) {
    if ((!e->is(K::Tuple) && !e->is(K::List)) || e->items.size() != 2)
      w.fail("traffic_lights", "an entry is not a (lane_connector_id, is_red) pair");
    w.charge(sizeof(std::pair<std::string, bool>), "traffic_lights");
    const Value* id = e->items[0];
    std::string sid = id->is(K::Str) ? as_str(id, w, "traffic_lights[].lane_connector_id")
                                     : std::to_string(as_int(id, w, "traffic_lights[].lane_connector_id"));
    f.traffic_lights.emplace_back(sid, as_bool(e->items[1], w, "traffic_lights[].is_red"));
  }
}

// frame.cams: each camera's image path, sensor2lidar, intrinsics and distortion.
void read_cams(const Value* d, const Where& w, NavsimFrame& f) {
  const Value* cams = need(d, "cams", w);
  if (!cams->is(K::Dict)) w.fail("cams", "not a dict");
  for (auto& [k, v] : cams->entries) {
    NavsimCameraInfo c;
    c.channel = as_str(k, w, "cams");
    const std::string p = "cams." + c.channel;
    c.data_path = as_str(need(v, "data_path", w, p), w, p + ".data_path");
    c.sensor2lidar_rotation = fixed<9>(need(v, "sensor2lidar_rotation", w, p), w, p + ".sensor2lidar_rotation");
    c.sensor2lidar_translation = fixed<3>(need(v, "sensor2lidar_translation", w, p), w, p + ".sensor2lidar_translation");
    c.intrinsic = fixed<9>(need(v, "cam_intrinsic", w, p), w, p + ".cam_intrinsic");
    c.distortion = fixed<5>(need(v, "distortion", w, p), w, p + ".distortion");
    f.cams.push_back(std::move(c));
  }
}

// frame.anns: the boxes, velocities, names and tokens, of one length each (as NAVSIM asserts).
void read_anns(const Value* anns, const Where& w, NavsimFrame& f) {
  f.has_anns = true;
  std::vector<double> boxes, vel;
  flatten(need(anns, "gt_boxes", w, "anns"), boxes, w, "anns.gt_boxes");
  flatten(need(anns, "gt_velocity_3d", w, "anns"), vel, w, "anns.gt_velocity_3d");
  auto names = strings(need(anns, "gt_names", w, "anns"), w, "anns.gt_names");
  auto inst = strings(need(anns, "instance_tokens", w, "anns"), w, "anns.instance_tokens");
  auto track = strings(need(anns, "track_tokens", w, "anns"), w, "anns.track_tokens");
  const size_t n = names.size();
  // NAVSIM's Annotations.__post_init__ asserts equal lengths; so do we.
  if (boxes.size() != 7 * n || vel.size() != 3 * n || inst.size() != n || track.size() != n)
    w.fail("anns", "gt_boxes (" + std::to_string(boxes.size() / 7) + "), gt_velocity_3d (" +
                       std::to_string(vel.size() / 3) + "), gt_names (" + std::to_string(n) + "), instance_tokens (" +
                       std::to_string(inst.size()) + ") and track_tokens (" + std::to_string(track.size()) +
                       ") differ in length");
  f.anns.resize(n);
  for (size_t i = 0; i < n; ++i) {
    auto& a = f.anns[i];
    for (int j = 0; j < 7; ++j) a.box[j] = boxes[7 * i + j];
    for (int j = 0; j < 3; ++j) a.velocity[j] = vel[3 * i + j];
    a.name = names[i];
    a.instance_token = inst[i];
    a.track_token = track[i];
    for (int j = 0; j < 7; ++j)
      if (!std::isfinite(a.box[j])) w.fail("anns.gt_boxes", "box " + std::to_string(i) + " is not finite");
  }
}

NavsimFrame read_frame(const Value* d, size_t index, const std::string& source, size_t* budget) {
  Where w{source, index, "", budget};
  if (!d->is(K::Dict)) w.fail("(frame)", std::string("a frame must be a dict, got ") + io::kind_name(d->kind));
  NavsimFrame f;
  f.token = as_str(need(d, "token", w), w, "token");
  w.token = f.token;
  auto str = [&](const char* k) { return as_str(need(d, k, w), w, k); };
  f.log_name = str("log_name");
  f.log_token = str("log_token");
  f.scene_name = str("scene_name");
  f.scene_token = str("scene_token");
  f.map_location = str("map_location");
  f.vehicle_name = str("vehicle_name");
  f.timestamp_us = as_int(need(d, "timestamp", w), w, "timestamp");
  f.frame_idx = as_int(need(d, "frame_idx", w), w, "frame_idx");
  f.roadblock_ids = strings(need(d, "roadblock_ids", w), w, "roadblock_ids");
  f.ego_translation = fixed<3>(need(d, "ego2global_translation", w), w, "ego2global_translation");
  f.ego_rotation = fixed<4>(need(d, "ego2global_rotation", w), w, "ego2global_rotation");
  f.lidar2ego_translation = fixed<3>(need(d, "lidar2ego_translation", w), w, "lidar2ego_translation");
  f.lidar2ego_rotation = fixed<4>(need(d, "lidar2ego_rotation", w), w, "lidar2ego_rotation");
  f.ego_dynamic_state = fixed<4>(need(d, "ego_dynamic_state", w), w, "ego_dynamic_state");
  {
    auto c = fixed<4>(need(d, "driving_command", w), w, "driving_command");
    for (int i = 0; i < 4; ++i) {
      if (!(std::fabs(c[i]) < 9.2e18)) w.fail("driving_command", "not an integer: " + std::to_string(c[i]));
      f.driving_command[i] = static_cast<int64_t>(c[i]);
    }
  }
  for (double x : f.ego_translation)
    if (!std::isfinite(x)) w.fail("ego2global_translation", "not finite");
  for (double x : f.ego_rotation)
    if (!std::isfinite(x)) w.fail("ego2global_rotation", "not finite");
  for (double x : f.ego_dynamic_state)
    if (!std::isfinite(x)) w.fail("ego_dynamic_state", "not finite");
  read_traffic_lights(d, w, f);
  read_cams(d, w, f);
  {
    const Value* lp = d->get("lidar_path");
    if (lp && !lp->is(K::None)) f.lidar_path = as_str(lp, w, "lidar_path");
  }
  f.sample_prev = opt_str(d, "sample_prev", w);
  f.sample_next = opt_str(d, "sample_next", w);
  if (const Value* anns = d->get("anns")) read_anns(anns, w, f);
  return f;
}

}  // namespace

std::vector<NavsimFrame> read_navsim_log_bytes(const std::string& bytes, const std::string& source) {
  auto p = io::unpickle(bytes, source);
  const Value* root = p->root();
  if (!root || (!root->is(K::List) && !root->is(K::Tuple)))
    throw FileError(source, "not a NAVSIM log: the pickle holds " + std::string(root ? io::kind_name(root->kind) : "nothing") +
                                ", expected a list of frame dicts");
  std::vector<NavsimFrame> frames;
  frames.reserve(root->items.size());
  size_t budget = 16 * bytes.size() + (size_t(1) << 20);
  for (size_t i = 0; i < root->items.size(); ++i) {
    Where w{source, i, "", &budget};
    w.charge(sizeof(NavsimFrame), "(frame)");  // the same frame dict referenced over and over
    frames.push_back(read_frame(root->items[i], i, source, &budget));
  }
  return frames;
}

std::vector<NavsimFrame> read_navsim_log(const std::string& path) {
  return read_navsim_log_bytes(read_file(path), path);
}

namespace {
std::array<double, 4> normalised(std::array<double, 4> q) {
  // pyquaternion normalises only when the squared norm is off by >= 1e-14 (is_unit tolerance).
  const double ss = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  if (!(std::fabs(1.0 - ss) < 1e-14)) {
    const double n = std::sqrt(ss);
    if (n > 0)
      for (auto& c : q) c /= n;
  }
  return q;
}
}  // namespace

double navsim_quaternion_yaw(const std::array<double, 4>& wxyz) {
  const auto q = normalised(wxyz);
  return std::atan2(2.0 * (q[0] * q[3] - q[1] * q[2]), 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
}

std::array<double, 9> navsim_quaternion_matrix(const std::array<double, 4>& wxyz) {
  const auto q = normalised(wxyz);
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
          2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
          2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
}

NavsimSceneFilter parse_navsim_scene_filter(const std::string& text, const std::string& source) {
  NavsimSceneFilter f;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw FileError(source, std::string("not valid YAML: ") + e.what());
  }
  if (!root.IsMap()) throw FileError(source, "a scene filter must be a YAML mapping (NAVSIM's SceneFilter)");
  std::set<std::string> seen;
  auto bad = [&](const std::string& k, const std::string& what) -> void { throw ConfigError(source, k, what); };
  auto as_int = [&](const YAML::Node& n, const std::string& k) -> int64_t {
    try {
      return n.as<int64_t>();
    } catch (const YAML::Exception&) {
      bad(k, "expected an integer, got '" + n.as<std::string>("?") + "'");
    }
    return 0;
  };
  auto str_list = [&](const YAML::Node& n, const std::string& k) {
    if (!n.IsSequence()) bad(k, "expected a list of strings");
    std::vector<std::string> out;
    for (auto e : n) {
      if (!e.IsScalar()) bad(k, "expected a list of strings");
      out.push_back(e.as<std::string>());
    }
    return out;
  };
  for (auto it : root) {
    const std::string k = it.first.as<std::string>();
    if (!seen.insert(k).second) bad(k, "duplicate key");
    const YAML::Node& v = it.second;
    const bool null = v.IsNull();
    if (k == "_target_" || k == "_convert_" || k == "all_mapping" || k == "synthetic_scene_tokens" ||
        k == "reactive_synthetic_initial_tokens" || k == "non_reactive_synthetic_initial_tokens") {
      continue;  // Hydra plumbing and synthetic-scene lists: only relevant with synthetic scenes
    } else if (k == "num_history_frames") {
      f.num_history_frames = static_cast<int>(as_int(v, k));
    } else if (k == "num_future_frames") {
      f.num_future_frames = static_cast<int>(as_int(v, k));
    } else if (k == "frame_interval") {
      if (!null) f.frame_interval = static_cast<int>(as_int(v, k));
    } else if (k == "has_route") {
      try {
        f.has_route = v.as<bool>();
      } catch (const YAML::Exception&) {
        bad(k, "expected true or false");
      }
    } else if (k == "max_scenes") {
      if (!null) f.max_scenes = as_int(v, k);
    } else if (k == "log_names") {
      if (!null) f.log_names = str_list(v, k);
    } else if (k == "tokens") {
      if (!null) f.tokens = str_list(v, k);
    } else if (k == "include_synthetic_scenes") {
      bool inc = false;
      try {
        inc = v.as<bool>();
      } catch (const YAML::Exception&) {
        bad(k, "expected true or false");
      }
      if (inc) bad(k, "synthetic (two-stage) scenes are not supported by prix's navsim: source yet");
    } else {
      bad(k, "unknown key (NAVSIM SceneFilter keys: num_history_frames, num_future_frames, frame_interval, "
             "has_route, max_scenes, log_names, tokens, include_synthetic_scenes, ...)");
    }
  }
  // NAVSIM's __post_init__ assertions.
  if (f.num_history_frames < 1) bad("num_history_frames", "must be >= 1");
  if (f.num_future_frames < 0) bad("num_future_frames", "must be >= 0");
  if (f.frame_interval && *f.frame_interval < 1) bad("frame_interval", "must be >= 1");
  if (f.max_scenes && *f.max_scenes < 0) bad("max_scenes", "must be >= 0");
  return f;
}

NavsimSceneFilter load_navsim_scene_filter(const std::string& path) {
  std::string text;
  try {
    text = read_file(path);
  } catch (const Error&) {
    throw FileError(path, "cannot read the scene filter");
  }
  NavsimSceneFilter f = parse_navsim_scene_filter(text, path);
  f.name = std::filesystem::path(path).stem().string();
  return f;
}

std::vector<NavsimWindow> navsim_windows(const std::vector<NavsimFrame>& frames, const NavsimSceneFilter& f) {
  std::vector<NavsimWindow> out;
  std::set<std::string> wanted;
  if (f.tokens) wanted.insert(f.tokens->begin(), f.tokens->end());
  const int n = f.num_frames(), h = f.num_history_frames - 1;
  for (size_t i = 0; i < frames.size(); i += static_cast<size_t>(f.interval())) {
    if (i + static_cast<size_t>(n) > frames.size()) continue;  // too short
    const NavsimFrame& cur = frames[i + h];
    if (f.has_route && cur.roadblock_ids.empty()) continue;
    if (f.tokens && !wanted.count(cur.token)) continue;
    out.push_back({cur.token, static_cast<int>(i)});
  }
  return out;
}

}  // namespace prix::scene
