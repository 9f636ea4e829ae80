// Any bytes as a navsim-case/1 file (src/eval/cases.cpp, with the v2.2 fields) and, when it
// parses, through the whole scorer: metric cache, PDM-Closed, the case's trajectory under v1.1
// and v2.2 (with its previous frame for EC) and reactive traffic. Only prix::Error may escape
// into the catch; anything else (a crash, a sanitizer report, an uncaught exception) is a bug.
#include <cstdint>
#include <string>

#include "prix/core/error.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace prix::eval;
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<NavsimCase> cases;
  try {
    cases = navsim_cases_from_text(text, "fuzz/case.json");
  } catch (const prix::Error&) {
    return 0;
  }
  for (const auto& c : cases) {
    if (c.scene.trajectory.size() != 8) continue;
    for (auto v : {ScorerVersion::V1_1, ScorerVersion::V2_2})
      for (auto tr : {Traffic::NonReactive, Traffic::Reactive}) {
        if (v == ScorerVersion::V1_1 && tr == Traffic::Reactive) continue;
        try {
          SceneScorer sc(c.scene, v, tr);
          auto r = sc.score(c.scene.trajectory, c.scene.trajectory_interval_s);
          (void)r.row.score;
          if (c.scene.previous_frame && c.scene.previous_frame->trajectory.size() == 8) {
            SceneScorer ps(*c.scene.previous_frame, v, tr);
            auto p = ps.score(c.scene.previous_frame->trajectory, 0.5);
            if (v == ScorerVersion::V2_2 && r.simulated.size() == p.simulated.size()) (void)extended_comfort(r.simulated, p.simulated, 0.5);
          }
        } catch (const prix::Error&) {
        }
      }
  }
  return 0;
}
