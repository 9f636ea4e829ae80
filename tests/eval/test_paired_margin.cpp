// paired_margin against values worked out by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "prix/eval/paired_margin.h"

using namespace prix::eval;

namespace {
SceneResult r(const std::string& token, double score, bool valid = true) {
  SceneResult x;
  x.token = token;
  x.valid = valid;
  x.row.score = score;
  return x;
}
}  // namespace

TEST(PairedMargin, MeanAndStandardErrorByHand) {
  // differences a - b: 1, 0, 0 -> mean 1/3; deviations 2/3, -1/3, -1/3: sum of squares 6/9,
  // sample variance 6/9 / 2 = 1/3, std 0.57735, SE = 0.57735 / sqrt(3) = 1/3.
  auto m = paired_margin({r("s1", 1), r("s2", 0), r("s3", 0.9)}, {r("s1", 0), r("s2", 0), r("s3", 0.9)});
  EXPECT_EQ(m.scenes, 3u);
  EXPECT_NEAR(m.mean, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.se, 1.0 / 3.0, 1e-12);
}

TEST(PairedMargin, PairsByTokenNotOrderAndSkipsInvalidOrUnpaired) {
  // b in another order; s2 invalid for b, s4 only in a: pairs s1 (0.9 - 0.5 = 0.4) and s3 (0 - 0.8 = -0.8).
  // mean -0.2; deviations 0.6, -0.6: variance 0.72, std 0.848528, SE 0.848528 / sqrt(2) = 0.6.
  auto m = paired_margin({r("s1", 0.9), r("s2", 1), r("s3", 0), r("s4", 1)},
                         {r("s3", 0.8), r("s2", 0, false), r("s1", 0.5)});
  EXPECT_EQ(m.scenes, 2u);
  EXPECT_NEAR(m.mean, -0.2, 1e-12);
  EXPECT_NEAR(m.se, 0.6, 1e-12);
}

TEST(PairedMargin, IdenticalAgentsHaveZeroMarginAndTooFewScenesNoError) {
  auto same = paired_margin({r("a", 0.3), r("b", 0.7)}, {r("a", 0.3), r("b", 0.7)});
  EXPECT_EQ(same.mean, 0.0);
  EXPECT_EQ(same.se, 0.0);
  auto one = paired_margin({r("a", 1)}, {r("a", 0)});
  EXPECT_EQ(one.mean, 1.0);
  EXPECT_TRUE(std::isnan(one.se));
  auto none = paired_margin({r("a", 1)}, {r("b", 0)});
  EXPECT_EQ(none.scenes, 0u);
  EXPECT_TRUE(std::isnan(none.mean));
}
