// nuScenes metrics on toy trajectories, values by hand, in the box (SparseDrive) and grid
// (VAD, ST-P3) conventions.
#include <gtest/gtest.h>

#include "prix/eval/nuscenes.h"

using namespace prix::eval;

namespace {
NuscCase straight(double step) {
  NuscCase c;
  c.name = "toy";
  for (int t = 1; t <= 6; ++t) {
    c.pred.push_back({0.0, step * t});
    c.gt.push_back({0.0, step * t});
  }
  c.gt_mask.assign(6, 1);
  return c;
}
// A parked car (3 m long along y, 2 m wide) centred at (0, 10), annotated in every keyframe.
void add_parked(NuscCase& c) {
  NuscAgent a;
  a.id = "parked";
  a.category = "vehicle.car";
  a.length = 3.0;
  a.width = 2.0;
  for (int t = -2; t <= 6; ++t) a.boxes.push_back({t, 0.0, 10.0, M_PI / 2, 3.0, 2.0, 10, 0, 4});
  c.agents.push_back(a);
}
}  // namespace

TEST(NuscenesToy, PerfectPredictionHasZeroErrors) {
  auto c = straight(2.0);
  auto s = summarize({sparsedrive_sample(c)});
  EXPECT_EQ(s.evaluated_samples, 1);
  EXPECT_NEAR(s.l2_avg, 0.0, 1e-12);
  EXPECT_NEAR(s.col_avg, 0.0, 1e-12);
}

TEST(NuscenesToy, ConstantOffsetL2) {
  // Prediction shifted by (3, 4): 5 m at every step, so every cumulative value and avg are 5.
  auto c = straight(2.0);
  for (auto& p : c.pred) p.x += 3, p.y += 4;
  auto s = summarize({sparsedrive_sample(c)});
  EXPECT_NEAR(s.l2_1s, 5.0, 1e-6);
  EXPECT_NEAR(s.l2_3s, 5.0, 1e-6);
  EXPECT_NEAR(s.l2_avg, 5.0, 1e-6);
  auto g = summarize_grid({vad_sample(c)});
  EXPECT_NEAR(g.l2_avg, 5.0, 1e-6);
}

TEST(NuscenesToy, CollisionAtOneStepBothConventions) {
  // Prediction at 5 m per step: the ego box (centre 0.5 m ahead of the waypoint, 4.084 m long)
  // covers y in [8.46, 12.54] at step 2 and overlaps the car (y in [8.5, 11.5]); at step 1
  // ([3.46, 7.54]) and step 3 ([13.46, 17.54]) it is clear. The GT stays at 0.1 m per step (clear).
  auto c = straight(5.0);
  for (int t = 0; t < 6; ++t) c.gt[t] = {0.0, 0.1 * (t + 1)};
  add_parked(c);
  // per step 0, 100, 0, 0, 0, 0 % -> 1 s: 50 %, 2 s: 25 %, 3 s: 16.67 %, avg 30.56 %
  auto s = summarize({sparsedrive_sample(c)});
  EXPECT_NEAR(s.col_per_step[1], 100.0, 1e-9);
  EXPECT_NEAR(s.col_1s, 50.0, 1e-9);
  EXPECT_NEAR(s.col_2s, 25.0, 1e-9);
  EXPECT_NEAR(s.col_3s, 100.0 / 6.0, 1e-9);
  EXPECT_NEAR(s.col_avg, (50.0 + 25.0 + 100.0 / 6.0) / 3.0, 1e-9);
  EXPECT_NEAR(s.gt_col_avg, 0.0, 1e-12);
  for (auto fn : {vad_sample, stp3_sample}) {
    auto g = summarize_grid({fn(c)});
    EXPECT_NEAR(g.col_1s, 50.0, 1e-9);
    EXPECT_NEAR(g.col_2s, 25.0, 1e-9);
    EXPECT_NEAR(g.col_3s, 100.0 / 6.0, 1e-9);
  }
  // If the GT itself collides at that step, the step is not counted.
  c.gt[1] = {0.0, 10.0};
  EXPECT_NEAR(summarize({sparsedrive_sample(c)}).col_avg, 0.0, 1e-12);
}

TEST(NuscenesToy, IncompleteFutureIsSkipped) {
  auto c = straight(2.0);
  c.gt_mask[5] = 0;
  EXPECT_FALSE(sparsedrive_sample(c).evaluated);
  EXPECT_FALSE(vad_sample(c).evaluated);
  EXPECT_EQ(summarize({sparsedrive_sample(c)}).evaluated_samples, 0);
}
