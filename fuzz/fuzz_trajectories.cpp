// Any bytes as the trajectories file of `prix eval --agent FILE` (src/eval/runner.cpp,
// parse_trajectories: the bytes read_trajectories_file reads), once as JSON and once as
// safetensors, with the reader's checks ([N, 3], finite values). A trajectory that passes is
// scored as eval scores it: when it has 8 poses (4 s at 0.5 s, eval's pose-count check) against
// one fixed golden case, under v1.1 and v2.2. Only prix::Error may escape into the catch; a
// crash, a sanitizer report, an uncaught exception or a non-finite pose that the reader let
// through is a bug.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "prix/core/error.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/runner.h"

namespace {
struct Scorers {
  std::unique_ptr<prix::eval::SceneScorer> v11, v22;
};
const Scorers& scorers() {
  static const Scorers s = [] {
    auto cases = prix::eval::read_navsim_cases(PRIX_FUZZ_SCENE);
    Scorers r;
    r.v11 = std::make_unique<prix::eval::SceneScorer>(cases.at(0).scene, prix::eval::ScorerVersion::V1_1);
    r.v22 = std::make_unique<prix::eval::SceneScorer>(cases.at(0).scene, prix::eval::ScorerVersion::V2_2);
    return r;
  }();
  return s;
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  (void)scorers();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  for (const char* name : {"fuzz/trajectories.json", "fuzz/trajectories.safetensors"}) {
    std::map<std::string, std::vector<prix::geom::Pose2>> trajs;
    try {
      trajs = prix::eval::parse_trajectories(bytes, name);
    } catch (const prix::Error&) {
      continue;
    }
    bool scored = false;
    for (const auto& [token, poses] : trajs) {
      if (poses.empty()) {
        std::fprintf(stderr, "%s: scene %s: empty trajectory accepted\n", name, token.c_str());
        __builtin_trap();
      }
      for (const auto& p : poses)
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.heading)) {
          std::fprintf(stderr, "%s: scene %s: non-finite pose accepted\n", name, token.c_str());
          __builtin_trap();
        }
      if (scored || poses.size() != 8) continue;  // score_scenes refuses other counts
      scored = true;
      for (const auto* sc : {scorers().v11.get(), scorers().v22.get()}) {
        try {
          (void)sc->score(poses, 0.5).row.score;
        } catch (const prix::Error&) {
        }
      }
    }
  }
  return 0;
}
