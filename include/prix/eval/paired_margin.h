#pragma once
// The margin between two agents scored on the same scenes, and how precise it is: the mean of the
// per-scene score differences with its paired standard error (std of the differences / sqrt(n)).
// A benchmark's headline "A beats B by X" means little without it: on a few hundred curated
// scenes, whose per-scene scores are mostly 0 or ~0.9, the error is one to two PDMS points
// (docs/training.md, "A test split that can tell the margin").
#include <cstddef>
#include <vector>

#include "prix/eval/runner.h"

namespace prix::eval {

struct PairedMargin {
  double mean = 0;  // mean over the paired scenes of score(a) - score(b), on the scores' scale
  double se = 0;    // its standard error (sample std with n - 1, / sqrt(n)); NaN below 2 scenes
  std::size_t scenes = 0;  // scenes valid for both agents, paired by token
};

// Pairs the results by token; scenes invalid for either agent, or present in only one, are left out.
PairedMargin paired_margin(const std::vector<SceneResult>& a, const std::vector<SceneResult>& b);
// The same statistics of given per-scene differences (closed-loop scores, paired by the caller).
PairedMargin paired_margin_of_differences(const std::vector<double>& differences);

}  // namespace prix::eval
