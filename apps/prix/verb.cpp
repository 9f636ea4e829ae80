// The verb registry and the rules every verb shares. Compiled into both halves of `prix` (the
// executable and libprix_tensor.so, tensor_module.h): each registers its own verbs here.
#include "verb.h"

#include <unistd.h>

#include <algorithm>
#include <stdexcept>

namespace prix::app {

std::vector<VerbInfo>& verbs() {
  static std::vector<VerbInfo> v;
  return v;
}

CLI::Validator threads_range() {
  const long cores = std::max(1L, ::sysconf(_SC_NPROCESSORS_ONLN));
  return CLI::Validator(
      [cores](std::string& s) -> std::string {
        long n = 0;
        try {
          size_t used = 0;
          n = std::stol(s, &used);
          if (used != s.size()) return "--threads: '" + s + "' is not a whole number";
        } catch (const std::exception&) {
          return "--threads: '" + s + "' is not a whole number";
        }
        if (n < 0 || n > 4 * cores)
          return "--threads " + s + " is outside 0 ... " + std::to_string(4 * cores) + " (0 = default, at most 4 x the " +
                 std::to_string(cores) + " cores)";
        return "";
      },
      "0.." + std::to_string(4 * cores));
}

const std::vector<std::pair<std::string, std::string>>& tensor_verb_table() {
  // The tensor module's verbs (tensor_module.h). Their files take the help text from here, so
  // `prix --help` (which lists this table without loading the module) cannot drift from them.
  static const std::vector<std::pair<std::string, std::string>> t = {
      {"anchors", "make trajectory anchors (k-means of training trajectories)"},
      {"bench", "benchmark the planner runtime (latency, FPS, GFLOPs, peak)"},
      {"demo", "the whole story on the built-in synthetic world: generate, train, score, report"},
      {"forward", "eval-mode forward pass on tensors from a safetensors file"},
      {"plan", "plan one frame: three camera images + ego status (or a scene of any source) -> trajectory"},
      {"train", "train a model on a dataset (checkpoints, metrics, validation PDMS, resume)"},
      {"weights", "create, inspect, import and export weights (init | info | import | export)"},
  };
  return t;
}

std::string tensor_verb_help(const std::string& name) {
  for (auto& [n, h] : tensor_verb_table())
    if (n == name) return h;
  return "";  // the module's loader reports a verb missing from the table
}

}  // namespace prix::app
