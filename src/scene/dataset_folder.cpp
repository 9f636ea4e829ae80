#include "prix/scene/dataset_folder.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/safe_name.h"
#include "prix/scene/scene_json.h"

namespace prix::scene {

namespace fs = std::filesystem;

std::string scene_dir(const std::string& dir, const std::string& token) {
  return join_under(dir + "/scenes", token, dir, "scene token");
}

std::vector<std::string> list_split(const std::string& dir, const std::string& split) {
  check_plain_name(split, dir, "split");
  const std::string path = dir + "/splits/" + split + ".txt";
  if (!file_exists(path)) {
    if (!file_exists(dir + "/manifest.json")) throw FileError(dir, "not a prix dataset folder (no manifest.json)");
    throw FileError(path, "no such split (expected train, val or test)");
  }
  if (!path_is_under(dir, path)) throw FileError(path, "split file leads outside " + dir + " (a symlink?)");
  std::istringstream in(read_file(path));
  std::vector<std::string> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();  // a split file written on Windows (CRLF)
    if (line.empty()) continue;
    check_plain_name(line, path, "line " + std::to_string(n) + ": scene token");
    out.push_back(line);
  }
  return out;
}

Scene load_scene(const std::string& dir, const std::string& token, bool load_images) {
  const std::string sd = scene_dir(dir, token);
  const std::string path = sd + "/scene.json";
  if (!file_exists(path)) throw FileError(path, "scene '" + token + "' not found (not generated yet?)");
  Scene s = scene_from_json(read_file(path), path);
  for (auto& c : s.cameras) {
    if (c.image_path.empty()) continue;
    // A plain file name in the scene folder, or absolute (`prix convert navsim` references the
    // sensor blobs where they are instead of copying them; docs/security.md).
    if (c.image_path[0] != '/') c.image_path = join_under(sd, c.image_path, path, "cameras." + c.name + ".image_path");
    if (!load_images) continue;
    RgbImage img = read_image_rgb(c.image_path);  // strict: a corrupt JPEG is an error, never half-grey
    if (img.width != c.width || img.height != c.height)
      throw FileError(c.image_path, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                        ", scene.json says " + std::to_string(c.width) + "x" + std::to_string(c.height));
    c.image_rgb = std::move(img.rgb);
  }
  return s;
}

FolderSource::FolderSource(std::string dir) : dir_(std::move(dir)) {
  while (dir_.size() > 1 && dir_.back() == '/') dir_.pop_back();
  if (!file_exists(dir_ + "/manifest.json"))
    throw FileError(dir_, fs::exists(dir_) ? "not a prix dataset (no manifest.json)" : "no such dataset folder");
}

bool FolderSource::has(const std::string& token) const {
  return is_plain_name(token) && file_exists(scene_dir(dir_, token) + "/scene.json");
}

namespace {
const std::string kTwoStageSuffix = "_two_stage";

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() > tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// The manifest of a world written with two_stage has a "two_stage" entry (world/dataset.cpp).
bool is_two_stage_world(const std::string& dir) {
  const std::string path = dir + "/manifest.json";
  try {
    return nlohmann::json::parse(read_file(path)).contains("two_stage");
  } catch (const nlohmann::json::exception& e) {
    throw FileError(path, std::string("not valid JSON: ") + e.what());
  }
}

TwoStageGroup read_group(const std::string& dir, const std::string& token) {
  const std::string path = scene_dir(dir, token) + "/two_stage.json";
  if (!file_exists(path))
    throw FileError(path, "missing: scene '" + token + "' has no follow-up scenes (generate the world with two_stage.enabled: true)");
  TwoStageGroup g;
  g.orig = token;
  try {
    const auto j = nlohmann::json::parse(read_file(path));
    g.prev = j.at("previous").get<std::string>();
    for (auto& f : j.at("followups")) {
      if (!f.is_array() || f.size() != 2) throw Error("each follow-up must be [now token, previous token]");
      g.followups.emplace_back(f.at(0).get<std::string>(), f.at(1).get<std::string>());
    }
  } catch (const FileError&) {
    throw;
  } catch (const std::exception& e) {
    throw FileError(path, std::string("not a two-stage mapping: ") + e.what());
  }
  auto valid = [&](const std::string& t, size_t len, const char* what) {
    check_plain_name(t, path, std::string(what) + " token");
    if (t.size() != len)
      throw FileError(path, std::string(what) + " token '" + t + "' must have " + std::to_string(len) + " characters");
  };
  valid(g.prev, token.size(), "previous-frame");
  for (auto& [now, prev] : g.followups) valid(now, 17, "follow-up"), valid(prev, 17, "follow-up");
  return g;
}
}  // namespace

std::vector<std::string> FolderSource::tokens(const std::string& split) const {
  check_plain_name(split, dir_, "split");
  if (ends_with(split, kTwoStageSuffix) && !file_exists(dir_ + "/splits/" + split + ".txt")) {
    std::vector<std::string> out;
    for (auto& g : two_stage_groups(split.substr(0, split.size() - kTwoStageSuffix.size()))) {
      out.push_back(g.orig);
      out.push_back(g.prev);
      for (auto& [now, prev] : g.followups) out.push_back(now), out.push_back(prev);
    }
    return out;
  }
  return list_split(dir_, split);
}

std::vector<TwoStageGroup> FolderSource::two_stage_groups(const std::string& split) const {
  if (!is_two_stage_world(dir_))
    throw FileError(dir_, "not a two-stage world: it has no follow-up scenes (generate it with `prix world generate --two-stage` "
                          "or two_stage.enabled: true in the world config)");
  std::vector<TwoStageGroup> out;
  for (auto& t : list_split(dir_, split)) out.push_back(read_group(dir_, t));
  return out;
}

std::vector<std::string> FolderSource::splits() const {
  std::vector<std::string> out;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(dir_ + "/splits", ec))
    if (e.path().extension() == ".txt") out.push_back(e.path().stem().string());
  // A two-stage world offers <split>_two_stage beside each split (scene/dataset_folder.h).
  if (is_two_stage_world(dir_)) {
    const size_t n = out.size();
    for (size_t i = 0; i < n; ++i) out.push_back(out[i] + kTwoStageSuffix);
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace prix::scene
