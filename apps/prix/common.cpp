#include "common.h"

#include <unistd.h>

#include <filesystem>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/model/weights.h"
#include "prix/torchutil/runtime.h"

namespace prix::app {

namespace fs = std::filesystem;

namespace {
// Where configs/ may be: the current directory, the repo of the binary (build/prix -> repo),
// the binary's folder, the source tree it was built from.
std::vector<fs::path> config_roots() {
  std::vector<fs::path> roots = {fs::current_path()};
  char buf[4096];
  ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) {
    buf[n] = 0;
    fs::path exe(buf);
    roots.push_back(exe.parent_path().parent_path());  // build/prix -> repo root
    roots.push_back(exe.parent_path());
  }
#ifdef PRIX_SOURCE_CONFIGS
  roots.push_back(fs::path(PRIX_SOURCE_CONFIGS).parent_path());
#endif
  return roots;
}
}  // namespace

std::string resolve_config(const std::string& rel) {
  for (auto& r : config_roots())
    if (fs::exists(r / rel)) return (r / rel).string();
  throw FileError(rel, "config not found (looked in the current directory and beside the prix binary)");
}

std::string resolve_model_config(const std::string& arg) {
  if (file_exists(arg)) return arg;
  for (auto& r : config_roots()) {
    for (auto cand : {r / "configs" / "model" / (arg + ".yaml"), r / "configs" / "model" / arg})
      if (fs::exists(cand)) return cand.string();
  }
  throw FileError(arg, "no such model config (give a YAML path or a preset name from configs/model/)");
}

model::DrivingModel make_model(const std::string& config_arg, const std::string& weights, model::ModelConfig* cfg_out) {
  auto cfg = model::load_model_config(resolve_model_config(config_arg));
  auto m = model::create_model(cfg);
  if (!weights.empty()) model::load_weights(weights, *m);
  m->eval();
  if (cfg_out) *cfg_out = cfg;
  return m;
}

int setup_threads(int threads) { return set_threads(threads); }

}  // namespace prix::app
