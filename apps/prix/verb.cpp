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

CLI::Validator seed_value() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        const bool digits = !s.empty() && s.size() <= 20 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
        if (!digits || (s.size() == 20 && s > "18446744073709551615"))
          return "'" + s + "' is not a seed: a whole number from 0 to 18446744073709551615";
        return "";
      },
      "SEED");
}

std::string unknown_verb_message(int argc, char** argv, const std::vector<VerbInfo>& known) {
  if (argc < 2 || argv[1][0] == '-' || argv[1][0] == 0) return "";
  const std::string name = argv[1];
  std::string list;
  for (auto& v : known) {
    if (v.name == name) return "";
    list += (list.empty() ? "" : ", ") + v.name;
  }
  std::string shown;
  for (unsigned char c : name.substr(0, 60)) shown += c < 0x20 || c == 0x7f ? '?' : (char)c;
  return "unknown verb '" + shown + "' (verbs: " + list + "; prix --help)";
}

std::string one_printable_line(std::string msg) {
  for (auto& ch : msg) {
    const unsigned char c = ch;
    if (c == '\n') ch = ' ';
    else if (c < 0x20 || c == 0x7f) ch = '?';
  }
  return msg;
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
