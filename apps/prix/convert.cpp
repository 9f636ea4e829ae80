// `prix convert nuscenes`: a nuScenes release -> a prix dataset folder (docs/dataset-format.md,
// docs/datasets.md): one scenes/<sample_token>/scene.json per keyframe with its 6 camera JPEGs
// copied beside it, splits/<train|val|mini_train|mini_val>.txt, manifest.json.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/progress.h"
#include "prix/scene/nuscenes.h"
#include "prix/scene/scene_json.h"
#include "verb.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;

struct Opts {
  std::string root, version = "v1.0-trainval", out;
  bool no_images = false, no_progress = false;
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

prix::app::Verb v("convert", "convert a dataset into a prix dataset folder (nuscenes)", [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.require_subcommand(1);
  CLI::App* n = sub.add_subcommand("nuscenes", "nuScenes tables + keyframe images -> prix dataset folder");
  n->add_option("--root", o->root, "nuScenes root (holds v1.0-*/, samples/, can_bus/)")->required();
  n->add_option("--version", o->version, "v1.0-trainval | v1.0-mini | v1.0-test")->capture_default_str();
  n->add_option("--out", o->out, "output folder")->required();
  n->add_flag("--no-images", o->no_images, "write scene.json only (no camera JPEGs; the metrics do not need them)");
  n->add_flag("--no-progress", o->no_progress, "no progress bar");
  return std::function<int()>([o, n]() -> int {
    if (n->parsed()) return convert_nuscenes(*o);
    return 1;
  });
});
}  // namespace
