#include "prix/data/source_spec.h"

#include <filesystem>

#include "prix/core/error.h"
#include "prix/scene/dataset_folder.h"
#include "prix/scene/navsim.h"
#include "prix/scene/nuscenes.h"

namespace prix::data {

const std::vector<std::string>& scene_source_kinds() {
  static const std::vector<std::string> k = {"world", "navsim", "nuscenes"};
  return k;
}

scene::SceneSourcePtr open_scene_source(const std::string& spec) {
  if (spec.empty()) throw Error("--data: empty data spec (use world:DIR or DIR)");
  const auto colon = spec.find(':');
  std::string kind, rest = spec;
  if (colon != std::string::npos && colon > 0) {
    kind = spec.substr(0, colon);
    rest = spec.substr(colon + 1);
    bool known = false;
    for (auto& k : scene_source_kinds()) known |= k == kind;
    if (!known) {
      // A folder whose name holds a colon is still a folder.
      if (std::filesystem::exists(spec)) return std::make_shared<scene::FolderSource>(spec);
      std::string list;
      for (auto& k : scene_source_kinds()) list += (list.empty() ? "" : ", ") + k + ":";
      throw Error("--data " + spec + ": unknown source kind '" + kind + "' (valid: " + list + " or a dataset folder)");
    }
  } else {
    kind = "world";
  }
  if (kind == "world") {
    if (rest.empty()) throw Error("--data " + spec + ": world: needs a folder (world:DIR)");
    return std::make_shared<scene::FolderSource>(rest);
  }
  if (kind == "nuscenes") return scene::open_nuscenes(rest);
  if (kind == "navsim") return std::make_shared<scene::NavsimSource>(scene::parse_navsim_spec(rest));
  throw Error("--data " + spec + ": unknown source kind " + kind);
}

}  // namespace prix::data
