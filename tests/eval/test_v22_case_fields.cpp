// The v2.2 fields of navsim-case/1 that no golden case exercises (shared/golden/navsim-v2.2/
// FORMAT.md): a carried previous frame (EC), the human trajectory (human-penalty filter), the
// default ego history and its refusal, red_by_frame checks. Oracles are hand-derived.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "prix/core/error.h"
#include "prix/eval/cases.h"
#include "prix/eval/runner.h"
#include "../common/scratch.h"

using namespace prix;
using namespace prix::eval;
using nlohmann::json;

namespace {
json golden(const char* file) {
  std::ifstream f(std::string(PRIX_FIXTURES_DIR) + "/golden/navsim-v2.2/" + file);
  return json::parse(f);
}

std::vector<NavsimCase> parse(const json& j) {
  std::string path = prix::test_support::scratch_path("v22_case.json");
  std::ofstream(path) << j.dump();
  return read_navsim_cases(path);
}

SceneResult score_case(const NavsimCase& c) {
  RunOptions opt;
  opt.progress = false;
  opt.version = ScorerVersion::V2_2;
  auto res = score_scenes(1, [&](size_t) { return c.scene; },
                          [](const scene::Scene& s, const SceneScorer&) { return s.trajectory; }, opt);
  return res.at(0);
}

json poses(const std::vector<double>& xs) {
  json p = json::array();
  for (double x : xs) p.push_back({x, 0.0, 0.0});
  return {{"interval_s", 0.5}, {"poses", p}};
}
}  // namespace

// The previous frame planned the same 10 m/s cruise: the overlapping 3.5 s agree, EC = 1, and
// the score divides by all five weights: (5 + 5 + 2 + 2 + 2) / 16 = 1.
TEST(V22CaseFields, ConsistentPreviousPlanPassesEc) {
  json j = golden("01_straight_good.json");
  j["previous_frame"] = {{"trajectory", poses({5, 10, 15, 20, 25, 30, 35, 40})}};
  auto cases = parse(j);
  ASSERT_TRUE(cases[0].scene.previous_frame);
  EXPECT_EQ(cases[0].scene.previous_frame->current().time_us, cases[0].scene.current().time_us - 500000);
  auto r = score_case(cases[0]);
  ASSERT_TRUE(r.valid) << r.error;
  EXPECT_EQ(r.row.ec, 1.0);
  EXPECT_DOUBLE_EQ(r.row.score, 1.0);
}

// The previous frame planned a stop at 5 m/s^2 (x = 10 t - 2.5 t^2 up to 2 s) while the current
// plan cruises: the accelerations differ by ~5 m/s^2 over the overlap (RMS >> 0.7), EC = 0, and
// every other term is 1: EPDMS = (5 + 5 + 2 + 2 + 0) / 16 = 0.875.
TEST(V22CaseFields, InconsistentPreviousPlanFailsEc) {
  json j = golden("01_straight_good.json");
  std::vector<double> xs;
  for (int k = 1; k <= 8; ++k) {
    double t = std::min(0.5 * k, 2.0);
    xs.push_back(10 * t - 2.5 * t * t);
  }
  j["previous_frame"] = {{"trajectory", poses(xs)}};
  auto r = score_case(parse(j)[0]);
  ASSERT_TRUE(r.valid) << r.error;
  EXPECT_EQ(r.row.ec, 0.0);
  EXPECT_NEAR(r.row.score, 14.0 / 16.0, 1e-12);
}

// Without a previous frame EC is NaN and leaves the denominator (the golden cases' setting).
TEST(V22CaseFields, NoPreviousFrameDropsEcWeight) {
  auto r = score_case(parse(golden("01_straight_good.json"))[0]);
  EXPECT_TRUE(std::isnan(r.row.ec));
  EXPECT_DOUBLE_EQ(r.row.score, 1.0);
}

// A human who leaves the road the same way excuses DAC, DDC and LK (human value exactly 0), so
// only EP < 1 remains: EPDMS = (5 EP + 5 + 2 + 2) / 14 with EP from the unfiltered golden run.
TEST(V22CaseFields, HumanPenaltyFilterExcusesWhatTheHumanFails) {
  json j = golden("02_leave_road_right.json");
  auto plain = score_case(parse(j)[0]);
  ASSERT_EQ(plain.row.dac, 0.0);
  ASSERT_EQ(plain.row.lk, 0.0);
  j["human_trajectory"] = j["trajectory"];
  auto c = parse(j)[0];
  EXPECT_EQ(c.scene.ego.size(), 4u + 8u);  // 3 history + current + 8 human future frames
  auto r = score_case(c);
  ASSERT_TRUE(r.valid) << r.error;
  EXPECT_EQ(r.row.dac, 1.0);
  EXPECT_EQ(r.row.ddc, 1.0);
  EXPECT_EQ(r.row.lk, 1.0);
  EXPECT_EQ(r.row.multiplicative, 1.0);
  EXPECT_NEAR(r.row.score, (5 * plain.row.ep + 5 + 2 + 2) / 14.0, 1e-12);
}

// Default history: straight back along the heading at the state's own velocity/acceleration.
TEST(V22CaseFields, DefaultHistoryExtrapolatesBackwards) {
  json j = golden("01_straight_good.json");
  j["ego"]["ax"] = 2.0;  // vx 10: at -0.5 s vx = 9, x = -(10 * 0.5 - 0.5 * 2 * 0.25) = -4.75
  auto c = parse(j)[0];
  const auto& s = c.scene;
  ASSERT_EQ(s.current_index, 3);
  EXPECT_NEAR(s.ego[2].vx, 9.0, 1e-12);
  EXPECT_NEAR(s.ego[2].rear_axle.x, -4.75, 1e-12);
  EXPECT_NEAR(s.ego[2].rear_axle.y, -5.55, 1e-12);
  // -1.0 s from the -0.5 s state: vx 8, x = -4.75 - (9 * 0.5 - 0.25) = -9.0
  EXPECT_NEAR(s.ego[1].vx, 8.0, 1e-12);
  EXPECT_NEAR(s.ego[1].rear_axle.x, -9.0, 1e-12);
  EXPECT_EQ(s.ego[0].time_us, s.current().time_us - 1500000);
}

TEST(V22CaseFields, DefaultHistoryThatDrivesBackwardsIsRefused) {
  json j = golden("01_straight_good.json");
  j["ego"]["vx"] = 0.5;
  j["ego"]["ax"] = 2.0;  // at -0.5 s: 0.5 - 1.0 < 0
  try {
    parse(j);
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("backwards"), std::string::npos) << e.what();
  }
}

TEST(V22CaseFields, RedByFrameMustStartWithRed) {
  json j = golden("19_tlc_enter_before_green.json");
  j["traffic_lights"][0]["red_by_frame"][0] = false;
  EXPECT_THROW(parse(j), Error);
  j["traffic_lights"][0]["red_by_frame"] = json::array();
  EXPECT_THROW(parse(j), Error);
}

// red_by_frame [red, red, green]: frames 0 and 1 (steps 0-9) red, green from step 10 on and
// held past the list's end; PDM-Closed (and history frames) see entry 0.
TEST(V22CaseFields, RedByFrameGivesOneStatusPerFrame) {
  auto c = parse(golden("19_tlc_enter_before_green.json"))[0];
  const auto& tl = c.scene.traffic_lights;
  ASSERT_EQ(tl.size(), 3u + 3u);
  EXPECT_TRUE(tl[0][0].red);
  EXPECT_TRUE(tl[3][0].red);
  EXPECT_TRUE(tl[4][0].red);
  EXPECT_FALSE(tl[5][0].red);
}
