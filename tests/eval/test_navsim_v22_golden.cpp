// Golden cases scored by NAVSIM v2.2's own Python code (tag v2.2, one stage, non-reactive),
// copied from the project's shared/golden/navsim-v2.2 into tests/fixtures/golden/navsim-v2.2:
// every EPDMS sub-score and the intermediate values `extra` gives. The eight cases shared with
// v1.1 must keep their v1.1 numbers under the v1.1 scorer (read with the v2.2 fields present).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "golden_support.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/runner.h"

namespace fs = std::filesystem;
using namespace prix::eval;
using nlohmann::json;

namespace {
using golden::dir_of;
using golden::load_expected;
std::vector<std::string> case_files() { return golden::case_files(dir_of("navsim-v2.2")); }
}  // namespace

class NavsimV22Golden : public ::testing::TestWithParam<std::string> {};

TEST_P(NavsimV22Golden, MatchesNavsimV22) {
  static auto expected = load_expected(dir_of("navsim-v2.2"));
  auto cases = read_navsim_cases(GetParam());
  ASSERT_EQ(cases.size(), 1u);
  const auto& c = cases[0];
  ASSERT_TRUE(expected.count(c.name)) << c.name;
  const json& e = expected[c.name];
  const json& x = e["extra"];
  EXPECT_EQ(c.scene.token, x["token"].get<std::string>()) << "default token = SHA-1(name)[:16]";
  SceneScorer scorer(c.scene, ScorerVersion::V2_2);
  EXPECT_EQ(scorer.cache().route_lane_ids, x["route_lane_ids"].get<std::vector<std::string>>());
  EXPECT_NEAR(scorer.cache().centerline.length(), x["centerline_length_m"].get<double>(), 1e-9);
  EXPECT_EQ(scorer.has_human(), x["human_filter"]["ran"].get<bool>());
  auto r = scorer.score(c.scene.trajectory, c.scene.trajectory_interval_s);
  const MetricRow& m = r.row;
  EXPECT_EQ(m.nc, e["NC"].get<double>());
  EXPECT_EQ(m.dac, e["DAC"].get<double>());
  EXPECT_EQ(m.ddc, e["DDC"].get<double>());
  EXPECT_EQ(m.tlc, e["TLC"].get<double>());
  EXPECT_EQ(m.ttc, e["TTC"].get<double>());
  EXPECT_EQ(m.lk, e["LK"].get<double>());
  EXPECT_EQ(m.hc, e["HC"].get<double>());
  ASSERT_TRUE(e["EC"].is_null()) << "no golden case has a previous frame";
  EXPECT_TRUE(std::isnan(m.ec));
  EXPECT_NEAR(m.ep, e["EP"].get<double>(), 1e-6);
  EXPECT_NEAR(m.score, e["EPDMS"].get<double>(), 1e-6);
  EXPECT_NEAR(m.progress_raw, x["ep_raw_m"].get<double>(), 1e-6);
  EXPECT_NEAR(r.pdm_row.progress_raw, x["pdm_closed_ep_raw_m"].get<double>(), 1e-6);
  EXPECT_EQ(m.multiplicative, x["multiplicative"].get<double>());
  const char* names[6] = {"lon_accel", "lat_accel", "jerk_magnitude", "lon_jerk", "yaw_accel", "yaw_rate"};
  for (int i = 0; i < 6; ++i)
    EXPECT_EQ(m.comfort_checks[i], x["history_comfort_checks"][names[i]].get<bool>()) << "HC check " << names[i];
  // Red-light hits: every 10 Hz step whose footprint touches a red connector.
  std::vector<int> hits;
  for (auto& h : x["red_light_hits"]) hits.push_back(static_cast<int>(std::lround(h[0].get<double>() * 10)));
  EXPECT_EQ(m.tlc_hit_steps, hits);
  if (x["collision_time_s"].is_null())
    EXPECT_EQ(m.collision_step, -1);
  else
    EXPECT_NEAR(m.collision_step * 0.1, x["collision_time_s"].get<double>(), 1e-9);
  if (x["ttc_time_s"].is_null())
    EXPECT_EQ(m.ttc_step, -1);
  else
    EXPECT_NEAR(m.ttc_step * 0.1, x["ttc_time_s"].get<double>(), 1e-9);
  // PDM-Closed's row in the same batch (scored with the history, so its HC can fail).
  const json& p = x["pdm_closed_sub_scores"];
  EXPECT_EQ(r.pdm_row.nc, p["no_at_fault_collisions"].get<double>());
  EXPECT_EQ(r.pdm_row.dac, p["drivable_area_compliance"].get<double>());
  EXPECT_EQ(r.pdm_row.ddc, p["driving_direction_compliance"].get<double>());
  EXPECT_EQ(r.pdm_row.tlc, p["traffic_light_compliance"].get<double>());
  EXPECT_NEAR(r.pdm_row.ep, p["ego_progress"].get<double>(), 1e-6);
  EXPECT_EQ(r.pdm_row.ttc, p["time_to_collision_within_bound"].get<double>());
  EXPECT_EQ(r.pdm_row.lk, p["lane_keeping"].get<double>());
  EXPECT_EQ(r.pdm_row.hc, p["history_comfort"].get<double>());
  EXPECT_NEAR(r.pdm_row.pdm_score, x["pdm_closed_epdms_without_ec"].get<double>(), 1e-6);
}

// The same files under v1.1 give NAVSIM v1.1's numbers (v2.2 fields ignored).
TEST_P(NavsimV22Golden, SameCaseKeepsV11Numbers) {
  static auto v11 = load_expected(dir_of("navsim-v1.1"));
  auto cases = read_navsim_cases(GetParam());
  const auto& c = cases.at(0);
  if (!v11.count(c.name)) GTEST_SKIP() << c.name << " is a v2.2-only case";
  const json& e = v11[c.name];
  SceneScorer scorer(c.scene, ScorerVersion::V1_1);
  auto r = scorer.score(c.scene.trajectory, c.scene.trajectory_interval_s);
  EXPECT_EQ(r.row.nc, e["NC"].get<double>());
  EXPECT_EQ(r.row.dac, e["DAC"].get<double>());
  EXPECT_EQ(r.row.ttc, e["TTC"].get<double>());
  EXPECT_EQ(r.row.c, e["C"].get<double>());
  EXPECT_NEAR(r.row.ep, e["EP"].get<double>(), 1e-6);
  EXPECT_NEAR(r.row.score, e["PDMS"].get<double>(), 1e-6);
}

TEST(NavsimV22GoldenFixtures, CasesArePresent) {
  auto expected = load_expected(dir_of("navsim-v2.2"));
  ASSERT_EQ(expected.size(), 11u) << "golden cases missing under " << dir_of("navsim-v2.2");
  EXPECT_EQ(case_files().size(), expected.size());
}

INSTANTIATE_TEST_SUITE_P(Cases, NavsimV22Golden, ::testing::ValuesIn(case_files()), [](const auto& info) {
  std::string s = fs::path(info.param).stem().string();
  for (auto& ch : s)
    if (!isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return s;
});
