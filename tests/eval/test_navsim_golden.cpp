// Golden cases computed by NAVSIM v1.1's own Python code (copied from the project's shared/golden/navsim-v1.1 into tests/fixtures/golden/).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "golden_support.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"

namespace fs = std::filesystem;
using namespace prix::eval;
using nlohmann::json;

namespace {
std::string golden_dir() { return golden::dir_of("navsim-v1.1"); }

std::map<std::string, json> load_expected() { return golden::load_expected(golden_dir()); }
std::vector<std::string> case_files() { return golden::case_files(golden_dir()); }

double max_state_diff(const json& exp, const States& got, int fields) {
  double m = 0;
  for (size_t i = 0; i < exp.size() && i < got.size(); ++i) {
    const SimState& s = got[i];
    double v[11] = {s.x, s.y, s.heading, s.vx, s.vy, s.ax, s.ay, s.steering, s.steering_rate, s.yaw_rate, s.yaw_accel};
    for (int k = 0; k < fields; ++k) m = std::max(m, std::fabs(exp[i][k].get<double>() - v[k]));
  }
  return m;
}
}  // namespace

class NavsimGolden : public ::testing::TestWithParam<std::string> {};

TEST_P(NavsimGolden, MatchesNavsim) {
  static auto expected = load_expected();
  auto cases = read_navsim_cases(GetParam());
  ASSERT_EQ(cases.size(), 1u);
  const auto& c = cases[0];
  ASSERT_TRUE(expected.count(c.name)) << c.name;
  const json& e = expected[c.name];
  SceneScorer scorer(c.scene, ScorerVersion::V1_1);
  const auto& d = e["detail"];
  EXPECT_EQ(scorer.pdm_closed().corrected_route_roadblock_ids,
            d["corrected_route_roadblock_ids"].get<std::vector<std::string>>());
  EXPECT_EQ(scorer.cache().route_lane_ids, e["extra"]["route_lane_ids"].get<std::vector<std::string>>());
  ASSERT_EQ(scorer.pdm_closed().centerline.size(), d["centerline"].size());
  EXPECT_NEAR(scorer.cache().centerline.length(), e["extra"]["centerline_length_m"].get<double>(), 1e-9);
  // PDM-Closed 10 Hz states
  auto pdm_ref = reference_from_global(scorer.cache().ego, scorer.cache().pdm_closed);
  double pd = 0;
  for (int i = 0; i < kNumStates; ++i) {
    pd = std::max(pd, std::fabs(pdm_ref[i].x - d["pdm_closed_states_10hz"][i][0].get<double>()));
    pd = std::max(pd, std::fabs(pdm_ref[i].y - d["pdm_closed_states_10hz"][i][1].get<double>()));
  }
  EXPECT_LT(pd, 1e-6) << "PDM-Closed states differ";
  auto r = scorer.score(c.scene.trajectory, c.scene.trajectory_interval_s);
  double rd = 0;
  for (int i = 0; i < kNumStates; ++i) {
    rd = std::max(rd, std::fabs(r.reference[i].x - d["pred_states_10hz"][i][0].get<double>()));
    rd = std::max(rd, std::fabs(r.reference[i].y - d["pred_states_10hz"][i][1].get<double>()));
    rd = std::max(rd, std::fabs(r.reference[i].heading - d["pred_states_10hz"][i][2].get<double>()));
  }
  EXPECT_LT(rd, 1e-9) << "interpolated reference differs";
  EXPECT_LT(max_state_diff(d["simulated_states"][1], r.simulated, 11), 1e-6) << "agent simulation differs";
  EXPECT_LT(max_state_diff(d["simulated_states"][0], scorer.pdm_states(), 11), 1e-6) << "PDM-Closed simulation differs";
  EXPECT_NEAR(r.pdm_row.progress_raw, e["extra"]["pdm_closed_ep_raw_m"].get<double>(), 1e-6);
  EXPECT_NEAR(r.row.progress_raw, e["extra"]["ep_raw_m"].get<double>(), 1e-6);
  EXPECT_EQ(r.row.nc, e["NC"].get<double>());
  EXPECT_EQ(r.row.dac, e["DAC"].get<double>());
  EXPECT_EQ(r.row.ddc, e["DDC"].get<double>());
  EXPECT_EQ(r.row.ttc, e["TTC"].get<double>());
  EXPECT_EQ(r.row.c, e["C"].get<double>());
  EXPECT_NEAR(r.row.ep, e["EP"].get<double>(), 1e-6);
  EXPECT_NEAR(r.row.score, e["PDMS"].get<double>(), 1e-6);
  EXPECT_NEAR(r.pdm_row.score, e["extra"]["pdm_closed_pdms"].get<double>(), 1e-6);
  const auto& cc = e["extra"]["comfort_checks"];
  const char* names[6] = {"lon_accel", "lat_accel", "jerk_magnitude", "lon_jerk", "yaw_accel", "yaw_rate"};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(r.row.comfort_checks[i], cc[names[i]].get<bool>()) << names[i];
  if (!e["extra"]["collision_time_s"].is_null())
    EXPECT_NEAR(r.row.collision_step * 0.1, e["extra"]["collision_time_s"].get<double>(), 1e-9);
  else
    EXPECT_EQ(r.row.collision_step, -1);
  if (!e["extra"]["ttc_time_s"].is_null())
    EXPECT_NEAR(r.row.ttc_step * 0.1, e["extra"]["ttc_time_s"].get<double>(), 1e-9);
  else
    EXPECT_EQ(r.row.ttc_step, -1);
}

// Every case of expected.jsonl has its file, and there are cases at all.
TEST(NavsimGoldenFixtures, CasesArePresent) {
  auto expected = load_expected();
  auto files = case_files();
  ASSERT_GE(expected.size(), 9u) << "golden cases missing under " << golden_dir();
  EXPECT_EQ(files.size(), expected.size());
}

INSTANTIATE_TEST_SUITE_P(Cases, NavsimGolden, ::testing::ValuesIn(case_files()),
                         [](const auto& info) {
                           std::string s = fs::path(info.param).stem().string();
                           for (auto& ch : s)
                             if (!isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           return s;
                         });
