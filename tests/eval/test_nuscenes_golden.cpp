// Golden nuScenes cases: values of the released SparseDrive evaluator (shared/golden/nuscenes).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "prix/eval/nuscenes.h"

namespace fs = std::filesystem;
using namespace prix::eval;
using nlohmann::json;

namespace {
std::string dir() { return std::string(PRIX_SHARED_DIR) + "/golden/nuscenes"; }
json expected() {
  std::ifstream f(dir() + "/expected.json");
  return json::parse(f);
}
void expect_summary(const NuscSummary& s, const json& e, const std::string& what) {
  ASSERT_EQ(s.evaluated_samples, e["evaluated_samples"].get<int>()) << what;
  if (s.evaluated_samples == 0) return;
  EXPECT_NEAR(s.l2_1s, e["L2_m"]["1s"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.l2_2s, e["L2_m"]["2s"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.l2_3s, e["L2_m"]["3s"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.l2_avg, e["L2_m"]["avg"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.col_1s, e["col_pct"]["1s"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.col_2s, e["col_pct"]["2s"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.col_3s, e["col_pct"]["3s"].get<double>(), 1e-6) << what;
  EXPECT_NEAR(s.col_avg, e["col_pct"]["avg"].get<double>(), 1e-6) << what;
  if (e.contains("gt_col_pct")) EXPECT_NEAR(s.gt_col_avg, e["gt_col_pct"]["avg"].get<double>(), 1e-6) << what;
  for (int t = 0; t < 6; ++t) {
    if (e["L2_m"].contains("per_step")) EXPECT_NEAR(s.l2_per_step[t], e["L2_m"]["per_step"][t].get<double>(), 1e-6) << what;
    if (e["col_pct"].contains("per_step"))
      EXPECT_NEAR(s.col_per_step[t], e["col_pct"]["per_step"][t].get<double>(), 1e-6) << what;
  }
}
}  // namespace

TEST(NuscenesGolden, SparseDrivePerCaseAndAggregate) {
  json e = expected();
  std::vector<NuscSample> all;
  for (auto& name : e["aggregate"]["case_names"]) {
    auto cases = read_nuscenes_cases(dir() + "/" + name.get<std::string>() + ".json");
    ASSERT_EQ(cases.size(), 1u);
    NuscSample s = sparsedrive_sample(cases[0]);
    all.push_back(s);
    expect_summary(summarize({s}), e["cases"][name.get<std::string>()]["sparsedrive"], name.get<std::string>());
  }
  expect_summary(summarize(all), e["aggregate"]["sparsedrive"], "aggregate");
}
