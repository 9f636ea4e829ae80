// A fresh synthetic world without cameras in a scratch folder, for tests that drive or score it
// through the command line (the default world config, `scenes` scenes from `seed`).
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>

#include "scratch.h"
#include "prix/world/dataset.h"

namespace prix::test_support {

inline std::string unrendered_world(const std::string& name, int scenes, uint64_t seed) {
  const std::string dir = scratch_path(name);
  std::filesystem::remove_all(dir);
  world::WorldConfig cfg;
  cfg.render = false;
  world::DatasetOptions d;
  d.out = dir, d.scenes = scenes, d.seed = seed, d.progress = false;
  world::generate_dataset(cfg, d);
  return dir;
}

}  // namespace prix::test_support
