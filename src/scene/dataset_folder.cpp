#include "prix/scene/dataset_folder.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/scene/scene_json.h"

namespace prix::scene {

namespace fs = std::filesystem;

std::string scene_dir(const std::string& dir, const std::string& token) { return dir + "/scenes/" + token; }

std::vector<std::string> list_split(const std::string& dir, const std::string& split) {
  const std::string path = dir + "/splits/" + split + ".txt";
  if (!file_exists(path)) {
    if (!file_exists(dir + "/manifest.json")) throw FileError(dir, "not a prix dataset folder (no manifest.json)");
    throw FileError(path, "no such split (expected train, val or test)");
  }
  std::istringstream in(read_file(path));
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(line);
  return out;
}

Scene load_scene(const std::string& dir, const std::string& token, bool load_images) {
  const std::string sd = scene_dir(dir, token);
  const std::string path = sd + "/scene.json";
  if (!file_exists(path)) throw FileError(path, "scene '" + token + "' not found (not generated yet?)");
  Scene s = scene_from_json(read_file(path), path);
  for (auto& c : s.cameras) {
    if (c.image_path.empty()) continue;
    // Relative to the scene folder, or absolute (`prix convert navsim` references the sensor
    // blobs where they are instead of copying them).
    if (c.image_path[0] != '/') c.image_path = sd + "/" + c.image_path;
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

bool FolderSource::has(const std::string& token) const { return file_exists(scene_dir(dir_, token) + "/scene.json"); }

std::vector<std::string> FolderSource::splits() const {
  std::vector<std::string> out;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(dir_ + "/splits", ec))
    if (e.path().extension() == ".txt") out.push_back(e.path().stem().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace prix::scene
