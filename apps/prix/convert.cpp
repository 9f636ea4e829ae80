// `prix convert nuscenes|navsim`: a nuScenes release or NAVSIM / OpenScene logs -> a prix dataset
// folder (docs/dataset-format.md, docs/datasets.md), so that a slow network file system is read
// once. nuscenes: one scenes/<sample_token>/scene.json per keyframe with its 6 camera JPEGs
// copied beside it, splits/<train|val|mini_train|mini_val>.txt. navsim: one scene.json per NAVSIM
// scene (named by its initial token), the split named after the filter file's stem, images
// referenced where they are unless --copy-images. Both write manifest.json last.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/progress.h"
#include "prix/scene/navsim.h"
#include "prix/scene/nuscenes.h"
#include "prix/scene/scene_json.h"
#include "verb.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;

struct Opts {
  std::string root, version = "v1.0-trainval", out;
  bool no_images = false, no_progress = false;
  // navsim
  std::string logs, blobs, maps, filter;
  bool copy_images = false, skip_bad = false;
};

int convert_nuscenes(const Opts& o) {
  auto src = scene::open_nuscenes(o.root + ",version=" + o.version);
  std::printf("read %s in %.1f s\n", src->name().c_str(), src->open_seconds());
  fs::create_directories(o.out + "/splits");
  fs::create_directories(o.out + "/scenes");
  nlohmann::json splits = nlohmann::json::object();
  std::vector<std::string> all;
  std::set<std::string> seen;
  for (auto& sp : src->splits()) {
    auto toks = src->tokens(sp);
    std::string text;
    for (auto& t : toks) text += t + "\n";
    write_file_atomic(o.out + "/splits/" + sp + ".txt", text);
    splits[sp] = toks.size();
    for (auto& t : toks)
      if (seen.insert(t).second) all.push_back(t);
  }
  Progress bar("convert", (int64_t)all.size(), !o.no_progress);
  for (auto& tok : all) {
    scene::Scene s = src->load(tok, false);
    const std::string dir = o.out + "/scenes/" + tok;
    fs::create_directories(dir);
    for (auto& c : s.cameras) {
      if (o.no_images) {
        c.image_path.clear();
        continue;
      }
      if (!file_exists(c.image_path))
        throw FileError(c.image_path, "missing image of " + c.name + " for sample " + tok);
      const std::string name = c.name + ".jpg";
      fs::copy_file(c.image_path, dir + "/" + name, fs::copy_options::overwrite_existing);
      c.image_path = name;
    }
    write_file_atomic(dir + "/scene.json", scene::scene_to_json(s));  // last: marks a finished scene
    bar.tick();
  }
  bar.done();
  nlohmann::json m;
  m["format"] = "prix-dataset";
  m["format_version"] = 1;
  m["scene_format_version"] = scene::kSceneFormatVersion;
  m["source"] = {{"kind", "nuscenes"}, {"root", o.root}, {"version", o.version}, {"scenes", src->scene_names()}};
  m["scenes"] = all.size();
  m["splits"] = splits;
  m["camera"] = {{"names", {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"}},
                 {"width", 1600}, {"height", 900}, {"format", "jpeg"}, {"images", !o.no_images}};
  m["frames"] = {{"history", "up to 3"}, {"future", 8}, {"interval_s", 0.5}, {"metric_steps", 6}};
  write_file_atomic(o.out + "/manifest.json", m.dump(1) + "\n");
  std::printf("wrote %zu keyframes of %zu scenes to %s\n", all.size(), src->scene_names().size(), o.out.c_str());
  return 0;
}

int convert_navsim(const Opts& o) {
  scene::NavsimSpec spec;
  spec.logs = o.logs;
  spec.blobs = o.blobs;
  spec.maps = o.maps;
  spec.filter = o.filter;
  spec.split = fs::path(o.logs).filename().string();
  spec.root = fs::path(o.logs).parent_path().parent_path().string();
  scene::NavsimSource src(spec);
  const std::string split = src.filter().name;
  auto toks = src.tokens(split);
  std::printf("indexed %zu scenes of %zu logs in %.1f s (filter %s)\n", toks.size(), src.log_count(), src.open_seconds(),
              o.filter.empty() ? "NAVSIM's default" : o.filter.c_str());
  fs::create_directories(o.out + "/splits");
  fs::create_directories(o.out + "/scenes");
  Progress bar("convert", (int64_t)toks.size(), !o.no_progress);
  std::vector<std::string> written, bad;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto& tok : toks) {
    scene::Scene s;
    try {
      s = src.load(tok, false);
      for (auto& c : s.cameras)
        if (!file_exists(c.image_path)) throw FileError(c.image_path, "missing " + c.name + " image of scene " + tok);
    } catch (const Error& e) {
      if (!o.skip_bad) throw;
      std::fprintf(stderr, "skipped scene %s: %s\n", tok.c_str(), e.what());
      bad.push_back(tok);
      bar.tick();
      continue;
    }
    const std::string dir = o.out + "/scenes/" + tok;
    fs::create_directories(dir);
    for (auto& c : s.cameras) {
      if (o.copy_images) {
        const std::string name = c.name + ".jpg";
        fs::copy_file(c.image_path, dir + "/" + name, fs::copy_options::overwrite_existing);
        c.image_path = name;
      } else {
        c.image_path = fs::absolute(c.image_path).lexically_normal().string();
      }
    }
    write_file_atomic(dir + "/scene.json", scene::scene_to_json(s));  // last: marks a finished scene
    written.push_back(tok);
    bar.tick();
  }
  bar.done();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::string text;
  for (auto& t : written) text += t + "\n";
  write_file_atomic(o.out + "/splits/" + split + ".txt", text);
  nlohmann::json m;
  m["format"] = "prix-dataset";
  m["format_version"] = 1;
  m["scene_format_version"] = scene::kSceneFormatVersion;
  m["source"] = {{"kind", "navsim"}, {"logs", o.logs}, {"blobs", o.blobs}, {"maps", o.maps},
                 {"filter", o.filter}, {"spec", src.name()}, {"logs_read", src.log_count()}};
  m["scenes"] = written.size();
  m["skipped"] = bad;
  m["splits"] = {{split, written.size()}};
  m["camera"] = {{"names", {"cam_l0", "cam_f0", "cam_r0"}}, {"width", 1920}, {"height", 1080}, {"format", "jpeg"},
                 {"images", o.copy_images ? "copied" : "referenced"}};
  m["frames"] = {{"history", src.filter().num_history_frames}, {"future", src.filter().num_future_frames},
                 {"interval_s", 0.5}, {"current_index", src.filter().num_history_frames - 1}};
  write_file_atomic(o.out + "/manifest.json", m.dump(1) + "\n");
  std::printf("wrote %zu scenes (split %s) to %s in %.1f s (%.1f scenes/s)%s\n", written.size(), split.c_str(),
              o.out.c_str(), secs, secs > 0 ? written.size() / secs : 0.0,
              bad.empty() ? "" : (", skipped " + std::to_string(bad.size()) + " (--skip-bad)").c_str());
  return 0;
}

prix::app::Verb v("convert", "convert a dataset into a prix dataset folder (nuscenes, navsim)", [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.require_subcommand(1);
  CLI::App* n = sub.add_subcommand("nuscenes", "nuScenes tables + keyframe images -> prix dataset folder");
  n->add_option("--root", o->root, "nuScenes root (holds v1.0-*/, samples/, can_bus/)")->required();
  n->add_option("--version", o->version, "v1.0-trainval | v1.0-mini | v1.0-test")->capture_default_str();
  n->add_option("--out", o->out, "output folder")->required();
  n->add_flag("--no-images", o->no_images, "write scene.json only (no camera JPEGs; the metrics do not need them)");
  n->add_flag("--no-progress", o->no_progress, "no progress bar");
  CLI::App* ns = sub.add_subcommand("navsim", "NAVSIM / OpenScene logs + sensor blobs + nuPlan maps -> prix dataset folder");
  ns->add_option("--logs", o->logs, "log pickles of one split (e.g. $OPENSCENE_DATA_ROOT/navsim_logs/test)")->required();
  ns->add_option("--blobs", o->blobs, "camera blobs of that split (e.g. $OPENSCENE_DATA_ROOT/sensor_blobs/test)")->required();
  ns->add_option("--maps", o->maps, "nuPlan maps root (holds nuplan-maps-v1.0.json; e.g. $NUPLAN_MAPS_ROOT)")->required();
  ns->add_option("--filter", o->filter, "NAVSIM scene filter YAML (e.g. navtest.yaml); the split is named after its stem");
  ns->add_option("--out", o->out, "output folder")->required();
  ns->add_flag("--copy-images", o->copy_images, "copy the three front JPEGs beside each scene.json (default: reference them)");
  ns->add_flag("--skip-bad", o->skip_bad, "skip a scene that cannot be built (reported, counted in manifest.json) instead of stopping");
  ns->add_flag("--no-progress", o->no_progress, "no progress bar");
  return std::function<int()>([o, n, ns]() -> int {
    if (n->parsed()) return convert_nuscenes(*o);
    if (ns->parsed()) return convert_navsim(*o);
    return 1;
  });
});
}  // namespace
