// The nuScenes table reader (src/scene/nuscenes.cpp) on the fixture's tables
// (tests/fixtures/nuscenes-mini/v1.0-mini) with one of them replaced by the input: the first byte
// picks which of the 11 tables the reader reads (byte % 11), the rest is its JSON text. Then the
// whole open runs (SAX parse, reverse indexes, token checks, sample.next chains) through the
// in-memory NuscenesSource constructor, and, when it opens, three keyframes (first, middle, last
// of the split scenes) are built into Scenes without images (the fixture's can_bus/ is read, so
// CAN times meet fuzzed keyframe times). Only prix::Error may escape into the catches; anything
// else (a crash, a sanitizer report, another exception, a hang) is a bug.
// tests/scene/test_nuscenes_fuzz_regressions.cpp replays the inputs through the same steps.
#include <cstdint>
#include <set>
#include <string>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/scene/nuscenes.h"

namespace {
const char* const kTables[11] = {"sensor", "calibrated_sensor", "sample_data", "ego_pose", "log", "category",
                                 "instance", "visibility", "scene", "sample", "sample_annotation"};

const prix::scene::NuscenesTableBytes& fixture() {
  static const prix::scene::NuscenesTableBytes t = [] {
    prix::scene::NuscenesTableBytes m;
    for (const char* name : kTables)
      m[name] = prix::read_file(std::string(PRIX_FUZZ_NUSCENES) + "/v1.0-mini/" + name + ".json");
    return m;
  }();
  return t;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace prix::scene;
  if (size == 0) return 0;
  NuscenesTableBytes tables = fixture();
  tables[kTables[data[0] % 11]] = std::string(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    NuscenesSource src(PRIX_FUZZ_NUSCENES, "v1.0-mini", tables);
    std::vector<std::string> tokens;
    for (const auto& split : src.splits())
      for (auto& t : src.tokens(split)) tokens.push_back(t);
    if (tokens.empty()) return 0;
    for (size_t k : std::set<size_t>{0, tokens.size() / 2, tokens.size() - 1}) {
      try {
        (void)src.scene_name_of(tokens[k]);
        Scene s = src.load(tokens[k], false);
        (void)s.current();
      } catch (const prix::Error&) {
      }
    }
  } catch (const prix::Error&) {
  }
  return 0;
}
