// The world dataset on disk (docs/dataset-format.md): generation (sharded, resumable,
// deterministic) and the reader that turns it back into Scenes. Torch-free.
//
//   DIR/manifest.json                 format, seed, scene count, split sizes, effective config
//   DIR/splits/{train,val,test}.txt   one scene token per line
//   DIR/scenes/<token>/scene.json     the Scene (scene_json format), written last
//   DIR/scenes/<token>/cam_{l0,f0,r0}.jpg
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "prix/scene/scene.h"
#include "prix/world/world.h"

namespace prix::world {

struct PlannedScene {
  int index = 0;
  uint64_t seed = 0;
  std::string token;  // 16 hex digits of the seed
  std::string split;  // train | val | test
};
// The scenes of a dataset: scene i gets seed mix(S, i), so all seeds are distinct and the
// splits hold disjoint seeds; the split is drawn from an independent hash of (S, i).
std::vector<PlannedScene> plan_dataset(const WorldConfig& cfg, int scenes, uint64_t seed);

struct DatasetOptions {
  std::string out;
  int scenes = 0;
  uint64_t seed = 0;
  int shards = 1, shard = 0;  // this process writes scenes with index % shards == shard
  int threads = 1;
  bool progress = true;
};
struct DatasetStats {
  int planned = 0, written = 0, skipped = 0;
  double seconds = 0;
};
DatasetStats generate_dataset(const WorldConfig& cfg, const DatasetOptions& opt);

// Reader. Throws prix::FileError naming the file for missing/corrupt data.
std::vector<std::string> list_split(const std::string& dir, const std::string& split);
scene::Scene load_scene(const std::string& dir, const std::string& token, bool load_images = true);
std::string scene_dir(const std::string& dir, const std::string& token);

}  // namespace prix::world
