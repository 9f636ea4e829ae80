#include "prix/world/dataset.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/progress.h"
#include "prix/scene/scene_json.h"
#include "prix/world/network.h"

namespace prix::world {

namespace fs = std::filesystem;

std::vector<PlannedScene> plan_dataset(const WorldConfig& cfg, int scenes, uint64_t seed) {
  std::vector<PlannedScene> out;
  for (int i = 0; i < scenes; ++i) {
    PlannedScene p;
    p.index = i;
    p.seed = mix_seed(seed, (uint64_t)i);
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", (unsigned long long)p.seed);
    p.token = hex;
    const double u = (mix_seed(seed ^ 0x5EED5EED5EEDull, (uint64_t)i) >> 11) * (1.0 / 9007199254740992.0);
    p.split = u < cfg.val_fraction ? "val" : (u < cfg.val_fraction + cfg.test_fraction ? "test" : "train");
    out.push_back(p);
  }
  return out;
}

std::string scene_dir(const std::string& dir, const std::string& token) { return dir + "/scenes/" + token; }

namespace {
std::string manifest_text(const WorldConfig& cfg, const std::vector<PlannedScene>& plan, uint64_t seed) {
  nlohmann::ordered_json j;
  j["format"] = "prix-world-dataset";
  j["format_version"] = 1;
  j["scene_format_version"] = scene::kSceneFormatVersion;
  j["seed"] = seed;
  j["scenes"] = plan.size();
  std::map<std::string, int> n;
  for (auto& p : plan) n[p.split]++;
  j["splits"] = {{"train", n["train"]}, {"val", n["val"]}, {"test", n["test"]}};
  j["camera"] = {{"names", {"cam_l0", "cam_f0", "cam_r0"}}, {"width", cfg.camera_width}, {"height", cfg.camera_height},
                 {"format", "jpeg"}, {"jpeg_quality", cfg.jpeg_quality}};
  j["frames"] = {{"history", 4}, {"future", 10}, {"interval_s", 0.5}, {"current_index", 3}};
  j["config_yaml"] = world_config_yaml(cfg);
  return j.dump(2) + "\n";
}

// Removes temp files left by killed writers (pid in the suffix no longer alive).
void clean_stale_tmp(const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return;
  for (auto it = fs::recursive_directory_iterator(dir, ec); it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (ec) break;
    const std::string name = it->path().filename().string();
    const auto pos = name.rfind(".tmp.");
    if (pos == std::string::npos) continue;
    const std::string pid_s = name.substr(pos + 5);
    if (pid_s.empty() || pid_s.find_first_not_of("0123456789") != std::string::npos) continue;
    const int pid = std::stoi(pid_s);
    if (pid == ::getpid() || ::kill(pid, 0) == 0) continue;
    fs::remove(it->path(), ec);
  }
}

void write_scene(const WorldConfig& cfg, const std::string& dir, const PlannedScene& p) {
  scene::Scene s = generate_scene(cfg, p.seed);
  const std::string sd = scene_dir(dir, p.token);
  make_dirs(sd);
  for (auto& c : s.cameras) {
    c.image_path = c.name + ".jpg";
    if (c.image_rgb.empty()) continue;
    cv::Mat rgb(c.height, c.width, CV_8UC3, c.image_rgb.data()), bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    std::vector<uchar> buf;
    if (!cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, cfg.jpeg_quality}))
      throw FileError(sd + "/" + c.image_path, "JPEG encoding failed");
    write_file_atomic(sd + "/" + c.image_path, std::string(buf.begin(), buf.end()));
  }
  if (!cfg.render)
    for (auto& c : s.cameras) c.image_path.clear();
  write_file_atomic(sd + "/scene.json", scene::scene_to_json(s) + "\n");
}
}  // namespace

DatasetStats generate_dataset(const WorldConfig& cfg, const DatasetOptions& opt) {
  if (opt.out.empty()) throw Error("world generate: --out is required");
  if (opt.scenes < 0) throw Error("world generate: --scenes must be >= 0");
  if (opt.shards < 1 || opt.shard < 0 || opt.shard >= opt.shards)
    throw Error("world generate: need 0 <= --shard < --shards (got shard " + std::to_string(opt.shard) + " of " +
                std::to_string(opt.shards) + ")");
  const auto t0 = std::chrono::steady_clock::now();
  const auto plan = plan_dataset(cfg, opt.scenes, opt.seed);
  make_dirs(opt.out + "/scenes");
  const std::string man = manifest_text(cfg, plan, opt.seed);
  const std::string man_path = opt.out + "/manifest.json";
  if (file_exists(man_path)) {
    if (read_file(man_path) != man)
      throw FileError(man_path, "exists with different settings (seed, scene count or config); use another --out");
  } else {
    write_file_atomic(man_path, man);
  }
  for (const char* sp : {"train", "val", "test"}) {
    std::string txt;
    for (auto& p : plan)
      if (p.split == sp) txt += p.token + "\n";
    const std::string path = opt.out + "/splits/" + sp + ".txt";
    if (!file_exists(path) || read_file(path) != txt) write_file_atomic(path, txt);
  }
  clean_stale_tmp(opt.out + "/scenes");
  std::vector<const PlannedScene*> todo;
  DatasetStats st;
  for (auto& p : plan) {
    if (p.index % opt.shards != opt.shard) continue;
    ++st.planned;
    if (file_exists(scene_dir(opt.out, p.token) + "/scene.json")) {
      ++st.skipped;
      continue;
    }
    todo.push_back(&p);
  }
  Progress bar("world generate", (int64_t)todo.size(), opt.progress);
  std::atomic<size_t> next{0};
  std::atomic<int> written{0};
  std::string first_error;
  std::mutex err_mu;
  auto worker = [&] {
    for (;;) {
      const size_t i = next++;
      if (i >= todo.size()) return;
      {
        std::lock_guard<std::mutex> lk(err_mu);
        if (!first_error.empty()) return;
      }
      try {
        write_scene(cfg, opt.out, *todo[i]);
        ++written;
        bar.tick();
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lk(err_mu);
        if (first_error.empty()) first_error = e.what();
      }
    }
  };
  const int nt = std::max(1, opt.threads);
  if (nt == 1) {
    worker();
  } else {
    std::vector<std::thread> th;
    for (int t = 0; t < nt; ++t) th.emplace_back(worker);
    for (auto& t : th) t.join();
  }
  bar.done();
  if (!first_error.empty()) throw Error(first_error);
  st.written = written;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

std::vector<std::string> list_split(const std::string& dir, const std::string& split) {
  const std::string path = dir + "/splits/" + split + ".txt";
  if (!file_exists(path)) {
    if (!file_exists(dir + "/manifest.json")) throw FileError(dir, "not a prix world dataset (no manifest.json)");
    throw FileError(path, "no such split (expected train, val or test)");
  }
  std::istringstream in(read_file(path));
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(line);
  return out;
}

scene::Scene load_scene(const std::string& dir, const std::string& token, bool load_images) {
  const std::string sd = scene_dir(dir, token);
  const std::string path = sd + "/scene.json";
  if (!file_exists(path)) throw FileError(path, "scene '" + token + "' not found (not generated yet?)");
  scene::Scene s = scene::scene_from_json(read_file(path), path);
  for (auto& c : s.cameras) {
    if (c.image_path.empty()) continue;
    c.image_path = sd + "/" + c.image_path;
    if (!load_images) continue;
    cv::Mat bgr = cv::imread(c.image_path, cv::IMREAD_COLOR);
    if (bgr.empty()) throw FileError(c.image_path, "missing or unreadable image");
    if (bgr.cols != c.width || bgr.rows != c.height)
      throw FileError(c.image_path, "image is " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                                        ", scene.json says " + std::to_string(c.width) + "x" + std::to_string(c.height));
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    c.image_rgb.assign(rgb.data, rgb.data + rgb.total() * 3);
  }
  return s;
}

}  // namespace prix::world
