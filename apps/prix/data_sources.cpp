// Wires the synthetic world dataset reader into the torch-free scorer (`--data DIR --split S`)
// and into `prix anchors`, which cannot depend on the data area themselves.
#include "prix/data/builders.h"
#include "prix/data/world_dataset.h"
#include "prix/eval/runner.h"
#include "prix/train/anchors.h"

namespace {
struct Register {
  Register() {
    prix::eval::set_scene_source(
        [](const std::string& dir, const std::string& split) {
          std::vector<std::string> ids;
          for (auto& t : prix::data::list_split(dir, split)) ids.push_back(dir + "\n" + t);
          return ids;
        },
        [](const std::string& id) {
          const auto nl = id.find('\n');
          return prix::data::load_scene(id.substr(0, nl), id.substr(nl + 1), false);
        });
    prix::train::set_trajectory_source([](const std::string& dir, const std::string& split) {
      std::vector<torch::Tensor> t;
      for (auto& tok : prix::data::list_split(dir, split))
        t.push_back(prix::data::build_targets(prix::data::load_scene(dir, tok, false)).trajectory);
      if (t.empty()) throw prix::Error(dir + ": split '" + split + "' has no scenes");
      return torch::stack(t);
    });
  }
} reg;
}  // namespace
