// `prix demo --quick`, the pipeline a new user runs first, end to end: world, anchors, prix-tiny on
// two data-parallel processes, the blind MLP, scores, report. Oracles: the curation rule itself
// (every kept scene has expert PDMS >= 0.8 and constant-velocity PDMS < 0.8, so the means fall on
// either side of 80), the per-kind table adding up to the split, the recipe's batch split over the
// processes.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "../common/run_command.h"

namespace {
namespace fs = std::filesystem;
using prix::test_support::run_command;

std::string slurp(const std::string& p) {
  std::ifstream f(p);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// A world too small for the anchors is refused before any work, naming the numbers (issue 35:
// `--quick --scenes 30` used to fail after generating the world, in k-means).
TEST(DemoCli, AWorldTooSmallForTheAnchorsIsRefusedUpFront) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-demo-small";
  fs::remove_all(dir);
  const auto r = run_command(std::string(PRIX_BINARY) + " demo --quick --scenes 30 --out " + dir + " 2>&1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("demo: --scenes 30 gives about"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fewer than the 20 anchors"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir)) << "nothing is written before the check";
}

TEST(DemoCli, QuickRunsTheWholeStoryFromAnyDirectory) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-demo-cli";
  fs::remove_all(dir);
  fs::create_directories(dir + "/cwd");
  // A file named like a model preset in the current directory once sent the demo looking for
  // configs/ in the wrong place.
  std::ofstream(dir + "/cwd/prix") << "not a config\n";
  const auto r = run_command("cd " + dir + "/cwd && " + PRIX_BINARY + " demo --quick --threads 2 --out " + dir + "/out 2>&1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("prix-tiny on 2 process(es)"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(slurp(dir + "/out/summary.json"));
  const int test = j["scenes"]["test"];
  ASSERT_GT(test, 0);
  // The closed-loop table: the open-loop agents' names plus pdm-closed, each with the drive
  // summary's keys, over the first test scenes (docs/closed-loop.md), and its run folder.
  ASSERT_TRUE(j.contains("closed_loop")) << j.dump();
  const int driven = j["closed_loop_scenes"];
  EXPECT_EQ(driven, std::min(test, 6));
  for (const char* a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "pdm-closed"}) {
    ASSERT_TRUE(j["closed_loop"].contains(a)) << a;
    const auto& c = j["closed_loop"][a];
    for (const char* k : {"cls", "driving_score", "success_rate", "efficiency", "comfort", "route_completion", "infractions"})
      EXPECT_TRUE(c.contains(k)) << a << " " << k;
    EXPECT_EQ(c["scenes"].get<int>(), driven);
    EXPECT_GE(c["cls"].get<double>(), 0.0);
    EXPECT_LE(c["cls"].get<double>(), 100.0);
  }
  EXPECT_TRUE(j["closed_loop_margins"].contains("prix-tiny - ego-status-mlp"));
  for (const char* f : {"drive/summary.json", "drive/routes.csv", "drive/infractions.csv", "drive/report.html"})
    EXPECT_TRUE(fs::exists(dir + "/out/" + f)) << f;
  // The demo's world holds out half of its scenes for the test (the world's default is 10%): on
  // ~300 test scenes the margin over the blind MLP had a standard error of ~2 points
  // (docs/training.md, "A test split that can tell the margin").
  const auto manifest = nlohmann::json::parse(slurp(dir + "/out/world/manifest.json"));
  EXPECT_NE(manifest["config_yaml"].get<std::string>().find("test_fraction: 0.5\n"), std::string::npos);
  EXPECT_GT(test, manifest["splits"]["val"].get<int>());
  EXPECT_EQ(manifest["splits"]["train"].get<int>() + manifest["splits"]["val"].get<int>() + test, 120);
  for (const char* a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "expert"}) {
    ASSERT_TRUE(j["agents"].contains(a)) << a;
    EXPECT_EQ(j["agents"][a]["scenes"].get<int>(), test) << a;
  }
  EXPECT_GE(j["agents"]["expert"]["PDMS"].get<double>(), 80.0);
  EXPECT_LT(j["agents"]["constant-velocity"]["PDMS"].get<double>(), 80.0);
  // Every scene is valid for every agent, so the paired margin (mean of per-scene differences)
  // is the difference of the agents' means.
  for (const char* other : {"ego-status-mlp", "constant-velocity"}) {
    const auto& m = j["margins"][std::string("prix-tiny - ") + other];
    EXPECT_EQ(m["scenes"].get<int>(), test) << other;
    EXPECT_NEAR(m["PDMS"].get<double>(), j["agents"]["prix-tiny"]["PDMS"].get<double>() - j["agents"][other]["PDMS"].get<double>(),
                1e-6)
        << other;
    EXPECT_GE(m["se"].get<double>(), 0.0) << other;
  }
  int by_kind = 0;
  for (auto& [kind, agents] : j["by_kind"].items()) by_kind += agents["expert"]["scenes"].get<int>();
  EXPECT_EQ(by_kind, test);
  EXPECT_EQ(j["training"]["prix-tiny"]["processes"].get<int>(), 2);
  EXPECT_EQ(j["training"]["ego-status-mlp"]["processes"].get<int>(), 1);
  // tiny.yaml's batch of 8 is the global batch: 4 per process.
  EXPECT_NE(slurp(dir + "/out/prix-tiny.train.yaml").find("batch_size: 4\n"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir + "/out/runs/prix-tiny/rank1.log"));
  EXPECT_TRUE(fs::exists(dir + "/out/report.html"));
  EXPECT_NE(slurp(dir + "/out/summary.md").find("### PDMS per scenario kind"), std::string::npos);
  EXPECT_NE(slurp(dir + "/out/summary.md").find("prix-tiny's margin (mean of the per-scene differences"), std::string::npos);
}

TEST(DemoCli, ProcsBeyondTheThreadsIsOneClearError) {
  const auto r = run_command(std::string(PRIX_BINARY) + " demo --quick --threads 2 --procs 3 --out " + PRIX_BUILD_DIR +
                             "/test-demo-cli-bad 2>&1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("prix: error: demo: --procs 3 must be in [1, 2]"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(std::string(PRIX_BUILD_DIR) + "/test-demo-cli-bad/world"));
}

}  // namespace
