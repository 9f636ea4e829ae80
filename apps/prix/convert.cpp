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

#include "prix/scene/front_rig.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/progress.h"
#include "prix/core/run_lock.h"
#include "prix/core/safe_name.h"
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

// An image to copy into the dataset: read, decoded by the strict decoder (a truncated or corrupt
// JPEG, or a file that is not one at all such as /etc/passwd, is refused naming the file) and its
// size checked against what the scene says; the bytes are what gets written.
std::string verified_jpeg(const scene::Camera& c) {
  std::string bytes = read_file(c.image_path);
  RgbImage img = decode_jpeg_strict(bytes, c.image_path);
  if (c.width > 0 && (img.width != c.width || img.height != c.height))
    throw FileError(c.image_path, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) + ", the " +
                                      c.name + " camera says " + std::to_string(c.width) + "x" + std::to_string(c.height));
  return bytes;
}

// One scene to write: its folder (checked to stay under OUT/scenes) and the images to copy.
struct Staged {
  std::string dir;
  std::vector<std::pair<std::string, std::string>> images;  // file name -> bytes
};

// Writes a staged scene: images first, scene.json last (marks a finished scene), every file
// temp + rename, so a symlink planted at a destination is replaced, never written through.
void write_staged(const Staged& st, const scene::Scene& s) {
  make_dirs(st.dir);
  for (auto& [name, bytes] : st.images) write_file_atomic(st.dir + "/" + name, bytes);
  write_file_atomic(st.dir + "/scene.json", scene::scene_to_json(s));
}

void print_skipped(const std::vector<std::string>& bad) {
  if (!bad.empty()) std::printf("skipped %zu scene(s) (--skip-bad; listed in manifest.json)\n", bad.size());
}

int convert_nuscenes(const Opts& o) {
  make_dirs(o.out);
  RunLock lock(o.out);  // two conversions into one folder would mix their scenes
  auto src = scene::open_nuscenes(o.root + ",version=" + o.version);
  std::printf("read %s in %.1f s\n", src->name().c_str(), src->open_seconds());
  const std::string scenes_root = o.out + "/scenes";
  make_dirs(scenes_root);
  std::vector<std::pair<std::string, std::vector<std::string>>> split_tokens;
  std::vector<std::string> all;
  std::set<std::string> seen;
  for (auto& sp : src->splits()) {
    check_plain_name(sp, src->name(), "split");
    auto toks = src->tokens(sp);
    for (auto& t : toks)
      if (seen.insert(t).second) all.push_back(t);
    split_tokens.emplace_back(sp, std::move(toks));
  }
  Progress bar("convert", (int64_t)all.size(), !o.no_progress);
  std::set<std::string> written;
  std::vector<std::string> bad;
  for (auto& tok : all) {
    scene::Scene s;
    Staged st;
    try {
      s = src->load(tok, false);
      st.dir = join_under(scenes_root, tok, src->name(), "sample token");
      for (auto& c : s.cameras) {
        if (o.no_images) {
          c.image_path.clear();
          continue;
        }
        if (!file_exists(c.image_path))
          throw FileError(c.image_path, "missing image of " + c.name + " for sample " + tok);
        const std::string name = check_plain_name(c.name + ".jpg", src->name(), "camera file");
        st.images.emplace_back(name, verified_jpeg(c));
        c.image_path = name;
      }
    } catch (const Error& e) {
      if (!o.skip_bad) throw;
      std::fprintf(stderr, "skipped sample %s: %s\n", quote_for_message(tok).c_str(), e.what());
      bad.push_back(tok);
      bar.tick();
      continue;
    }
    write_staged(st, s);
    written.insert(tok);
    bar.tick();
  }
  bar.done();
  make_dirs(o.out + "/splits");
  nlohmann::json splits = nlohmann::json::object();
  for (auto& [sp, toks] : split_tokens) {
    std::string text;
    size_t n = 0;
    for (auto& t : toks)
      if (written.count(t)) text += t + "\n", ++n;
    write_file_atomic(o.out + "/splits/" + sp + ".txt", text);
    splits[sp] = n;
  }
  nlohmann::json m;
  m["format"] = "prix-dataset";
  m["format_version"] = 1;
  m["scene_format_version"] = scene::kSceneFormatVersion;
  m["source"] = {{"kind", "nuscenes"}, {"root", o.root}, {"version", o.version}, {"scenes", src->scene_names()}};
  m["scenes"] = written.size();
  m["skipped"] = bad;
  m["splits"] = splits;
  m["camera"] = {{"names", {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"}},
                 {"width", 1600}, {"height", 900}, {"format", "jpeg"}, {"images", !o.no_images}};
  m["frames"] = {{"history", "up to 3"}, {"future", 8}, {"interval_s", 0.5}, {"metric_steps", 6}};
  write_file_atomic(o.out + "/manifest.json", m.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  std::printf("wrote %zu keyframes of %zu scenes to %s\n", written.size(), src->scene_names().size(), o.out.c_str());
  print_skipped(bad);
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
  make_dirs(o.out);
  RunLock lock(o.out);  // two conversions into one folder would mix their scenes
  scene::NavsimSource src(spec);
  const std::string split = check_plain_name(src.filter().name, o.filter.empty() ? src.name() : o.filter, "split (filter name)");
  auto toks = src.tokens(split);
  std::printf("indexed %zu scenes of %zu logs in %.1f s (filter %s)\n", toks.size(), src.log_count(), src.open_seconds(),
              o.filter.empty() ? "NAVSIM's default" : o.filter.c_str());
  const std::string scenes_root = o.out + "/scenes";
  make_dirs(scenes_root);
  Progress bar("convert", (int64_t)toks.size(), !o.no_progress);
  std::vector<std::string> written, bad;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto& tok : toks) {
    scene::Scene s;
    Staged st;
    try {
      s = src.load(tok, false);  // refuses a token that is not a plain name and a data_path outside --blobs
      st.dir = join_under(scenes_root, tok, src.name(), "scene token");
      for (auto& c : s.cameras) {
        if (!file_exists(c.image_path)) throw FileError(c.image_path, "missing " + c.name + " image of scene " + tok);
        if (o.copy_images) {
          const std::string name = check_plain_name(c.name + ".jpg", src.name(), "camera file");
          st.images.emplace_back(name, verified_jpeg(c));
          c.image_path = name;
        } else {
          // Referenced where it is (read once, strictly decoded, when a scene is loaded).
          c.image_path = fs::absolute(c.image_path).lexically_normal().string();
        }
      }
    } catch (const Error& e) {
      if (!o.skip_bad) throw;
      std::fprintf(stderr, "skipped scene %s: %s\n", quote_for_message(tok).c_str(), e.what());
      bad.push_back(tok);
      bar.tick();
      continue;
    }
    write_staged(st, s);
    written.push_back(tok);
    bar.tick();
  }
  bar.done();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::string text;
  for (auto& t : written) text += t + "\n";
  write_file_atomic(o.out + "/splits/" + split + ".txt", text);  // only the scenes written
  nlohmann::json m;
  m["format"] = "prix-dataset";
  m["format_version"] = 1;
  m["scene_format_version"] = scene::kSceneFormatVersion;
  m["source"] = {{"kind", "navsim"}, {"logs", o.logs}, {"blobs", o.blobs}, {"maps", o.maps},
                 {"filter", o.filter}, {"spec", src.name()}, {"logs_read", src.log_count()}};
  m["scenes"] = written.size();
  m["skipped"] = bad;
  m["splits"] = {{split, written.size()}};
  m["camera"] = {{"names", {scene::front_rig::kMounts[0].name, scene::front_rig::kMounts[1].name, scene::front_rig::kMounts[2].name}}, {"width", 1920}, {"height", 1080}, {"format", "jpeg"},
                 {"images", o.copy_images ? "copied" : "referenced"}};
  m["frames"] = {{"history", src.filter().num_history_frames}, {"future", src.filter().num_future_frames},
                 {"interval_s", 0.5}, {"current_index", src.filter().num_history_frames - 1}};
  write_file_atomic(o.out + "/manifest.json", m.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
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
  n->add_flag("--skip-bad", o->skip_bad,
              "skip a keyframe that cannot be converted (bad token, image outside --root, corrupt JPEG; reported, counted in "
              "manifest.json) instead of stopping");
  n->add_flag("--no-progress", o->no_progress, "no progress bar");
  CLI::App* ns = sub.add_subcommand("navsim", "NAVSIM / OpenScene logs + sensor blobs + nuPlan maps -> prix dataset folder");
  ns->add_option("--logs", o->logs, "log pickles of one split (e.g. $OPENSCENE_DATA_ROOT/navsim_logs/test)")->required();
  ns->add_option("--blobs", o->blobs, "camera blobs of that split (e.g. $OPENSCENE_DATA_ROOT/sensor_blobs/test)")->required();
  ns->add_option("--maps", o->maps, "nuPlan maps root (holds nuplan-maps-v1.0.json; e.g. $NUPLAN_MAPS_ROOT)")->required();
  ns->add_option("--filter", o->filter, "NAVSIM scene filter YAML (e.g. navtest.yaml); the split is named after its stem");
  ns->add_option("--out", o->out, "output folder")->required();
  ns->add_flag("--copy-images", o->copy_images, "copy the three front JPEGs beside each scene.json (default: reference them)");
  ns->add_flag("--skip-bad", o->skip_bad, "skip a scene that cannot be built (bad token, image outside --blobs, corrupt JPEG with --copy-images; "
              "reported, counted in manifest.json) instead of stopping");
  ns->add_flag("--no-progress", o->no_progress, "no progress bar");
  return std::function<int()>([o, n, ns]() -> int {
    if (n->parsed()) return convert_nuscenes(*o);
    if (ns->parsed()) return convert_navsim(*o);
    return 1;
  });
});
}  // namespace
