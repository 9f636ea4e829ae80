// The prix dataset folder (docs/dataset-format.md) read back into Scenes: what `prix world
// generate` writes, and what converters of other datasets write. Torch-free.
//
//   DIR/manifest.json                 format, seed, scene count, split sizes, effective config
//   DIR/splits/<split>.txt            one scene token per line
//   DIR/scenes/<token>/scene.json     the Scene (scene_json format), written last
//   DIR/scenes/<token>/cam_{l0,f0,r0}.jpg
//   DIR/scenes/<token>/two_stage.json  worlds generated with two_stage: {"previous": token,
//                                      "followups": [[now, prev], ...]} (the synthetic scenes)
// A world with two_stage also offers the split <split>_two_stage: each scene of <split>, then its
// previous frame and follow-ups, in that order (what NAVSIM's two-stage run scores).
#pragma once
#include <string>
#include <vector>

#include "prix/scene/scene.h"
#include "prix/scene/source.h"

namespace prix::scene {

// Throw prix::FileError naming the file for missing/corrupt data (a corrupt JPEG included).
std::vector<std::string> list_split(const std::string& dir, const std::string& split);
Scene load_scene(const std::string& dir, const std::string& token, bool load_images = true);
std::string scene_dir(const std::string& dir, const std::string& token);

// A dataset folder as a SceneSource: `--data world:DIR` (or a bare DIR).
class FolderSource : public SceneSource {
 public:
  explicit FolderSource(std::string dir);  // throws FileError if DIR is not such a folder
  std::string name() const override { return "world:" + dir_; }
  std::vector<std::string> splits() const override;
  std::vector<std::string> tokens(const std::string& split) const override;
  Scene load(const std::string& token, bool with_images) const override { return load_scene(dir_, token, with_images); }
  bool has(const std::string& token) const override;
  std::vector<TwoStageGroup> two_stage_groups(const std::string& split) const override;
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
};

}  // namespace prix::scene
