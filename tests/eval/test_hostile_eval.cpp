// Issue 35's smaller findings on the scoring side, each with the one line expected: a token given
// twice in a trajectories file, a picture that could not be written (it was swallowed while
// summary.md linked to it), and the command line's unknown verbs and negative seeds.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <unistd.h>

#include "../common/run_command.h"
#include "../common/scratch.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/cases.h"
#include "prix/eval/runner.h"

using namespace prix;
namespace fs = std::filesystem;

namespace {
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}
const std::string kPose = "[[1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0], [5, 0, 0], [6, 0, 0], [7, 0, 0], [8, 0, 0]]";
}  // namespace

TEST(HostileEval, ATokenGivenTwiceInATrajectoriesFileIsAnError) {
  EXPECT_EQ(error_of([] { eval::parse_trajectories("{\"abc\": " + kPose + ", \"def\": " + kPose + ", \"abc\": " + kPose + "}", "t.json"); }),
            "t.json: token 'abc' appears twice (which trajectory is meant?)");
  EXPECT_EQ(error_of([] { eval::parse_trajectories("{\"trajectories\": {\"x\\u0007\": " + kPose + ", \"x\\u0007\": " + kPose + "}}", "t.json"); }),
            "t.json: token 'x\\x07' appears twice (which trajectory is meant?)");
  // The same key in two different objects is not a repeat.
  auto m = eval::parse_trajectories("{\"a\": {\"poses\": " + kPose + "}, \"b\": {\"poses\": " + kPose + "}}", "t.json");
  EXPECT_EQ(m.size(), 2u);
  EXPECT_EQ(m.at("b").size(), 8u);
}

TEST(HostileEval, APictureThatCannotBeWrittenIsSaidNotLinked) {
  const std::string dir = std::string(PRIX_FIXTURES_DIR) + "/golden/navsim-v1.1";
  std::vector<eval::NavsimCase> cases;
  for (auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".json" && eval::case_file_format(e.path().string()) == "navsim-case/1")
      for (auto& c : eval::read_navsim_cases(e.path().string())) cases.push_back(std::move(c));
  std::sort(cases.begin(), cases.end(), [](auto& a, auto& b) { return a.scene.token < b.scene.token; });
  ASSERT_GE(cases.size(), 2u);
  cases.resize(2);
  eval::RunOptions opt;
  opt.progress = false, opt.worst_pngs = 2;
  auto res = eval::score_scenes(
      cases.size(), [&](size_t i) { return cases[i].scene; },
      [](const scene::Scene& s, const eval::SceneScorer&) { return s.trajectory; }, opt);
  const fs::path out = test_support::scratch_path("pictures");
  fs::remove_all(out);
  fs::create_directories(out / "worst_1.png");  // a folder where the picture goes: its write fails
  testing::internal::CaptureStderr();
  eval::write_navsim_report(out.string(), res, opt, {{"agent", "case"}}, 1.0);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("prix eval: " + out.string() + "/worst_1.png not written: "), std::string::npos) << err;
  const std::string md = read_file((out / "summary.md").string());
  EXPECT_EQ(md.find("![](worst_1.png)"), std::string::npos) << md;
  EXPECT_NE(md.find("(no picture: "), std::string::npos) << md;
  EXPECT_NE(md.find("![](worst_2.png)"), std::string::npos) << md;  // the other one was written and is linked
  EXPECT_TRUE(fs::is_regular_file(out / "worst_2.png"));
  fs::remove_all(out);
}

TEST(HostileCli, AnUnknownVerbIsNamedWhateverFollowsIt) {
  const std::string prix = PRIX_BINARY;
  for (const std::string& tail : {"--version", "--help", "", "x --out /tmp/nowhere"}) {
    auto r = test_support::run_command(prix + " frobnicate " + tail);
    EXPECT_EQ(r.code, 2) << tail << ": " << r.out;
    EXPECT_EQ(r.out.rfind("prix: error: unknown verb 'frobnicate' (verbs: ", 0), 0u) << r.out;
    EXPECT_EQ(r.out.find("prix 0.1.0"), std::string::npos) << r.out;  // not the version
  }
  auto r = test_support::run_command(prix + " \"$(printf 'fr\\033[2Job')\"");
  EXPECT_EQ(r.out.rfind("prix: error: unknown verb 'fr?[2Job'", 0), 0u) << r.out;  // no raw terminal escape
  r = test_support::run_command(prix + " --version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("prix 0.1.0", 0), 0u) << r.out;
}

TEST(HostileCli, ANegativeSeedIsRefused) {
  const fs::path out = test_support::scratch_path("seed");
  for (const std::string& seed : {"-1", "18446744073709551616", "1e3", "0x10"}) {
    auto r = test_support::run_command(std::string(PRIX_BINARY) + " world generate --config " + PRIX_SOURCE_DIR +
                                       "/configs/world/default.yaml --scenes 1 --seed " + seed + " --out " + out.string());
    EXPECT_NE(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("--seed: '" + seed + "' is not a seed: a whole number from 0 to 18446744073709551615"), std::string::npos)
        << r.out;
    EXPECT_FALSE(fs::exists(out));
  }
}

TEST(HostileCli, WorldGenerateTakesTheRunLock) {
  const fs::path out = test_support::scratch_path("world_lock");
  fs::remove_all(out);
  fs::create_directories(out);
  write_file_atomic((out / ".lock").string(), std::to_string(::getpid()) + "\n");  // held by this live process
  const std::string gen = std::string(PRIX_BINARY) + " world generate --config " + PRIX_SOURCE_DIR +
                          "/configs/world/default.yaml --scenes 1 --seed 3 --no-progress --out " + out.string();
  auto r = test_support::run_command(gen);
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("prix: error: " + out.string() + ": the run folder is in use by process " + std::to_string(::getpid())),
            std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  // The shards of one generation share the folder by design: each takes its own lock.
  write_file_atomic((out / ".lock.shard-1-of-2").string(), std::to_string(::getpid()) + "\n");
  r = test_support::run_command(gen + " --shards 2 --shard 0");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(out / ".lock.shard-0-of-2"));  // released
  r = test_support::run_command(gen + " --shards 2 --shard 1");
  EXPECT_NE(r.out.find("the run folder is in use by process"), std::string::npos) << r.out;
  fs::remove_all(out);
}
