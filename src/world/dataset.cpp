#include "prix/scene/front_rig.h"
#include "prix/world/dataset.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <map>
#include <mutex>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/progress.h"
#include "prix/scene/scene_json.h"
#include "prix/scene/dataset_folder.h"
#include "prix/world/network.h"

namespace prix::world {

namespace fs = std::filesystem;

namespace {
// Scene (or curation candidate) i of a dataset with seed S.
PlannedScene planned_scene(const WorldConfig& cfg, uint64_t seed, int64_t i) {
  PlannedScene p;
  p.index = (int)i;
  p.seed = mix_seed(seed, (uint64_t)i);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", (unsigned long long)p.seed);
  p.token = hex;
  const double u = (mix_seed(seed ^ 0x5EED5EED5EEDull, (uint64_t)i) >> 11) * (1.0 / 9007199254740992.0);
  p.split = u < cfg.val_fraction ? "val" : (u < cfg.val_fraction + cfg.test_fraction ? "test" : "train");
  return p;
}
}  // namespace

std::vector<PlannedScene> plan_dataset(const WorldConfig& cfg, int scenes, uint64_t seed) {
  std::vector<PlannedScene> out;
  for (int i = 0; i < scenes; ++i) out.push_back(planned_scene(cfg, seed, i));
  return out;
}

std::vector<PlannedScene> plan_curated_dataset(const WorldConfig& cfg, int scenes, uint64_t seed,
                                               const CurationFilter& filter, int threads, bool progress,
                                               CurationCounts* counts) {
  if (!filter) throw Error("world generate: curation is enabled but no scorer was given to judge the scenes");
  std::vector<PlannedScene> kept;
  CurationCounts cc;
  const int64_t max_candidates = (int64_t)cfg.curation.max_candidates_per_scene * std::max(scenes, 1);
  Progress bar("world curate", scenes, progress);
  GenerateOptions go;
  go.render = false;  // judging needs the map, agents and ego only; kept scenes are rendered later
  const int nt = std::max(1, threads);
  const int batch = 16 * nt;
  int64_t next_index = 0;
  while ((int)kept.size() < scenes) {
    if (next_index >= max_candidates)
      throw Error("world generate: curation kept only " + std::to_string(kept.size()) + " of " + std::to_string(scenes) +
                  " scenes after " + std::to_string(next_index) +
                  " candidates; loosen curation thresholds or raise curation.max_candidates_per_scene");
    // A batch of candidates judged in parallel, then taken in index order (deterministic).
    std::vector<PlannedScene> cand;
    for (int64_t i = next_index; i < std::min<int64_t>(next_index + batch, max_candidates); ++i) cand.push_back(planned_scene(cfg, seed, i));
    std::vector<CurationVerdict> verdict(cand.size());
    std::vector<std::string> kind(verdict.size()), weather(verdict.size());
    std::atomic<size_t> next{0};
    std::string first_error;
    std::mutex mu;
    auto worker = [&] {
      for (size_t j; (j = next++) < verdict.size();) {
        try {
          const scene::Scene s = generate_scene(cfg, cand[j].seed, go);
          kind[j] = s.scenario, weather[j] = s.weather;
          verdict[j] = filter(s);
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> lk(mu);
          if (first_error.empty()) first_error = e.what();
        }
      }
    };
    std::vector<std::thread> th;
    for (int t = 1; t < nt; ++t) th.emplace_back(worker);
    worker();
    for (auto& t : th) t.join();
    if (!first_error.empty()) throw Error("world generate (curation): " + first_error);
    for (size_t j = 0; j < verdict.size() && (int)kept.size() < scenes; ++j) {
      ++cc.candidates;
      cc.by_kind[kind[j]].first++;
      cc.by_weather[weather[j]].first++;
      if (!verdict[j].keep) continue;
      cc.by_kind[kind[j]].second++;
      cc.by_weather[weather[j]].second++;
      kept.push_back(cand[j]);
      bar.tick();
    }
    next_index += (int64_t)verdict.size();
  }
  bar.done();
  for (size_t i = 0; i < kept.size(); ++i) kept[i].index = (int)i;
  cc.kept = (int)kept.size();
  if (counts) *counts = cc;
  return kept;
}


namespace {
std::string manifest_text(const WorldConfig& cfg, const std::vector<PlannedScene>& plan, uint64_t seed,
                          const CurationCounts* cur, bool hide_hazards) {
  nlohmann::ordered_json j;
  j["format"] = "prix-world-dataset";
  j["format_version"] = 1;
  j["scene_format_version"] = scene::kSceneFormatVersion;
  j["seed"] = seed;
  j["scenes"] = plan.size();
  std::map<std::string, int> n;
  for (auto& p : plan) n[p.split]++;
  j["splits"] = {{"train", n["train"]}, {"val", n["val"]}, {"test", n["test"]}};
  j["camera"] = {{"names", {scene::front_rig::kMounts[0].name, scene::front_rig::kMounts[1].name, scene::front_rig::kMounts[2].name}}, {"width", cfg.camera_width}, {"height", cfg.camera_height},
                 {"format", "jpeg"}, {"jpeg_quality", cfg.jpeg_quality}};
  j["frames"] = {{"history", 4}, {"future", 10}, {"interval_s", 0.5}, {"current_index", 3}};
  j["config_yaml"] = world_config_yaml(cfg);
  if (cfg.two_stage.enabled)
    j["two_stage"] = {{"followup_offsets_m", cfg.two_stage.followup_offsets_m},
                      {"splits", "<split>_two_stage: each scene, its previous frame and its synthetic follow-ups"},
                      {"mapping", "scenes/<token>/two_stage.json"}};
  if (hide_hazards) j["probe"] = "hide_hazards: images rendered without the scenario's hazard";
  if (cur) {
    auto& c = j["curation"];
    char rule[256];
    std::snprintf(rule, sizeof rule,
                  "keep a scene when constant velocity scores PDMS < %g and the logged expert scores PDMS >= %g "
                  "(NAVSIM v1.1 rules; NAVSIM's navtrain/navtest curation)",
                  cfg.curation.constant_velocity_below, cfg.curation.expert_at_least);
    c["rule"] = rule;
    c["candidates"] = cur->candidates;
    c["kept"] = cur->kept;
    for (auto& [k, n] : cur->by_kind) c["by_kind"][k] = {{"candidates", n.first}, {"kept", n.second}};
    for (auto& [k, n] : cur->by_weather) c["by_weather"][k] = {{"candidates", n.first}, {"kept", n.second}};
  }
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

// The candidate pass costs ~40 ms of scoring per candidate; a rerun into the same folder (resume,
// or `prix demo` again) reads its outcome from DIR/curation.json when seed, size and config match.
std::vector<PlannedScene> cached_curated_plan(const WorldConfig& cfg, const DatasetOptions& opt, CurationCounts* cc) {
  const std::string path = opt.out + "/curation.json";
  const std::string cfg_yaml = world_config_yaml(cfg);
  if (file_exists(path)) {
    try {
      const auto j = nlohmann::json::parse(read_file(path));
      if (j.at("config_yaml") == cfg_yaml && j.at("seed").get<uint64_t>() == opt.seed && j.at("scenes").get<int>() == opt.scenes) {
        std::vector<PlannedScene> plan;
        for (auto& k : j.at("kept")) {
          PlannedScene p;
          p.index = (int)plan.size();
          p.seed = std::stoull(k.at("token").get<std::string>(), nullptr, 16);
          p.token = k.at("token").get<std::string>();
          p.split = k.at("split").get<std::string>();
          plan.push_back(p);
        }
        cc->candidates = j.at("candidates").get<int>();
        cc->kept = (int)plan.size();
        for (auto& [k, v] : j.at("by_kind").items()) cc->by_kind[k] = {v.at(0).get<int>(), v.at(1).get<int>()};
        for (auto& [k, v] : j.at("by_weather").items()) cc->by_weather[k] = {v.at(0).get<int>(), v.at(1).get<int>()};
        if ((int)plan.size() == opt.scenes) return plan;
      }
    } catch (const std::exception&) {
      // unreadable or from another version: judge again and overwrite
    }
  }
  auto plan = plan_curated_dataset(cfg, opt.scenes, opt.seed, opt.filter, opt.threads, opt.progress, cc);
  nlohmann::ordered_json j;
  j["config_yaml"] = cfg_yaml;
  j["seed"] = opt.seed;
  j["scenes"] = opt.scenes;
  j["candidates"] = cc->candidates;
  for (auto& [k, n] : cc->by_kind) j["by_kind"][k] = {n.first, n.second};
  for (auto& [k, n] : cc->by_weather) j["by_weather"][k] = {n.first, n.second};
  for (auto& p : plan) j["kept"].push_back({{"token", p.token}, {"split", p.split}});
  write_file_atomic(path, j.dump(1) + "\n");
  return plan;
}

// One scene folder: the cameras, then scene.json.
void write_scene_dir(const WorldConfig& cfg, const std::string& dir, scene::Scene& s) {
  const std::string sd = scene::scene_dir(dir, s.token);
  make_dirs(sd);
  for (auto& c : s.cameras) {
    c.image_path = c.name + ".jpg";
    if (c.image_rgb.empty()) continue;
    cv::Mat rgb(c.height, c.width, CV_8UC3, c.image_rgb.data()), bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    // Byte for byte what cv::imencode(".jpg") writes (core/image_io.h).
    write_file_atomic(sd + "/" + c.image_path,
                      encode_jpeg(bgr.data, bgr.cols, bgr.rows, 3, bgr.step[0], cfg.jpeg_quality, sd + "/" + c.image_path));
  }
  if (!cfg.render)
    for (auto& c : s.cameras) c.image_path.clear();
  write_file_atomic(sd + "/scene.json", scene::scene_to_json(s) + "\n");
}

// A planned scene and, with two_stage, its previous frame, follow-ups and DIR/scenes/<token>/
// two_stage.json (scene/dataset_folder.h); the scene's own scene.json comes last, so its presence
// means the whole episode is on disk (resume).
void write_scene(const WorldConfig& cfg, const std::string& dir, const PlannedScene& p, bool hide_hazards) {
  GenerateOptions go;
  go.hide_hazards = hide_hazards;
  Episode ep = generate_episode(cfg, p.seed, go);
  if (cfg.two_stage.enabled) {
    nlohmann::ordered_json j;
    j["previous"] = ep.previous->token;
    j["followups"] = nlohmann::json::array();
    write_scene_dir(cfg, dir, *ep.previous);
    for (auto& [now, prev] : ep.followups) {
      write_scene_dir(cfg, dir, now);
      write_scene_dir(cfg, dir, prev);
      j["followups"].push_back({now.token, prev.token});
    }
    make_dirs(scene::scene_dir(dir, p.token));
    write_file_atomic(scene::scene_dir(dir, p.token) + "/two_stage.json", j.dump(1) + "\n");
  }
  if (p.split == "train")
    for (auto& s : training_moments(cfg, p.seed, go)) write_scene_dir(cfg, dir, s);
  write_scene_dir(cfg, dir, ep.scene);  // last: its scene.json marks the episode complete (resume)
}
// The extra training moments' tokens of every train scene (cfg.later_frames, cfg.perturbed_starts),
// listed after the scene's own in the split file; on `threads` threads (each runs the episode).
std::map<std::string, std::vector<std::string>> moment_tokens_by_scene(const WorldConfig& cfg, const std::vector<PlannedScene>& plan,
                                                                       int threads) {
  std::map<std::string, std::vector<std::string>> later;
  if (!cfg.later_frames.enabled && !cfg.perturbed_starts.enabled) return later;
  std::vector<const PlannedScene*> train;
  for (auto& p : plan)
    if (p.split == "train") train.push_back(&p);
  std::vector<std::vector<std::string>> toks(train.size());
  std::atomic<size_t> nx{0};
  auto work = [&] {
    for (size_t i; (i = nx++) < train.size();) toks[i] = training_moment_tokens(cfg, train[i]->seed);
  };
  std::vector<std::thread> th;
  for (int t = 1; t < std::max(1, threads); ++t) th.emplace_back(work);
  work();
  for (auto& t : th) t.join();
  for (size_t i = 0; i < train.size(); ++i) later[train[i]->token] = toks[i];
  return later;
}
}  // namespace

DatasetStats generate_dataset(const WorldConfig& cfg, const DatasetOptions& opt) {
  if (opt.out.empty()) throw Error("world generate: --out is required");
  if (opt.scenes < 0) throw Error("world generate: --scenes must be >= 0");
  if (opt.shards < 1 || opt.shard < 0 || opt.shard >= opt.shards)
    throw Error("world generate: need 0 <= --shard < --shards (got shard " + std::to_string(opt.shard) + " of " +
                std::to_string(opt.shards) + ")");
  const auto t0 = std::chrono::steady_clock::now();
  DatasetStats st;
  make_dirs(opt.out + "/scenes");
  const auto plan = cfg.curation.enabled ? cached_curated_plan(cfg, opt, &st.curation) : plan_dataset(cfg, opt.scenes, opt.seed);
  const std::string man = manifest_text(cfg, plan, opt.seed, cfg.curation.enabled ? &st.curation : nullptr, opt.hide_hazards);
  const std::string man_path = opt.out + "/manifest.json";
  if (file_exists(man_path)) {
    if (read_file(man_path) != man)
      throw FileError(man_path, "exists with different settings (seed, scene count or config); use another --out");
  } else {
    write_file_atomic(man_path, man);
  }
  const auto later = moment_tokens_by_scene(cfg, plan, opt.threads);
  for (const char* sp : {"train", "val", "test"}) {
    std::string txt;
    for (auto& p : plan)
      if (p.split == sp) {
        txt += p.token + "\n";
        if (auto it = later.find(p.token); it != later.end())
          for (auto& t : it->second) txt += t + "\n";
      }
    const std::string path = opt.out + "/splits/" + sp + ".txt";
    if (!file_exists(path) || read_file(path) != txt) write_file_atomic(path, txt);
  }
  clean_stale_tmp(opt.out + "/scenes");
  std::vector<const PlannedScene*> todo;
  for (auto& p : plan) {
    if (p.index % opt.shards != opt.shard) continue;
    ++st.planned;
    if (file_exists(scene::scene_dir(opt.out, p.token) + "/scene.json")) {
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
        write_scene(cfg, opt.out, *todo[i], opt.hide_hazards);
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

}  // namespace prix::world
