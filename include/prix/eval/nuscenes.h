// nuScenes open-loop planning metrics (spec nuscenes.md): L2 and collision rate at 1/2/3 s and
// their average, "averaged up to t" (ST-P3/VAD/SparseDrive style) and "at time t" (UniAD style).
// Collision convention implemented: the released SparseDrive box-overlap test (GEOS, touching
// counts). Torch-free.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "prix/eval/cases.h"

namespace prix::eval {

// Per-sample values of one convention (6 steps); evaluated = false if the sample is skipped.
struct NuscSample {
  bool evaluated = false;
  std::array<double, 6> l2{};      // m
  std::array<int, 6> col{};        // predicted collision (and GT clear) at step t
  std::array<int, 6> gt_col{};     // GT trajectory collides at step t
};

struct NuscSummary {
  int evaluated_samples = 0;
  std::array<double, 6> l2_per_step{}, l2_cumulative{};
  std::array<double, 6> col_per_step{}, col_cumulative{};       // percent
  std::array<double, 6> gt_col_per_step{}, gt_col_cumulative{}; // percent
  double l2_1s = 0, l2_2s = 0, l2_3s = 0, l2_avg = 0;
  double col_1s = 0, col_2s = 0, col_3s = 0, col_avg = 0;
  double gt_col_1s = 0, gt_col_2s = 0, gt_col_3s = 0, gt_col_avg = 0;
};

// SparseDrive's released planning_eval.py on one case.
NuscSample sparsedrive_sample(const NuscCase& c);

// VAD's metric_stp3.py ("same as ST-P3"): 200x200 0.5 m occupancy grid of current-frame agents
// moved along their GT futures, axis-aligned ego footprint. Per-sample values at 1/2/3 s are the
// means over the first 2k steps (ADE for L2), then averaged over samples.
struct NuscGridSample {
  bool evaluated = false;
  std::array<double, 3> l2{}, col{}, center_col{};  // per-sample values at 1, 2, 3 s (fractions)
  int agents = 0;                                    // agents after VAD's filters
  std::array<int, 6> occupied{};                     // occupied cells per future step
};
NuscGridSample vad_sample(const NuscCase& c);
// ST-P3's stp3/metrics.py with its own rasterization (vehicle.* / human.* instances seen with
// visibility > 1 in the past frames, boxes of each future frame).
NuscGridSample stp3_sample(const NuscCase& c);
struct NuscGridSummary {
  int evaluated_samples = 0;
  double l2_1s = 0, l2_2s = 0, l2_3s = 0, l2_avg = 0;
  double col_1s = 0, col_2s = 0, col_3s = 0, col_avg = 0;  // percent
  double center_col_1s = 0, center_col_2s = 0, center_col_3s = 0, center_col_avg = 0;
};
NuscGridSummary summarize_grid(const std::vector<NuscGridSample>& s);
// Aggregates samples ("averaged up to t": value at k s = mean of per-step values 1..2k).
NuscSummary summarize(const std::vector<NuscSample>& samples);

}  // namespace prix::eval
