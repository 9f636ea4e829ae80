// Distributed `prix train` that cannot silently diverge (issue 14, items 1-2): ranks started with
// different inputs refuse at start on every rank, naming what differs; a rank waiting for
// absent peers says so and gives up after --dist-timeout with exit 1. Two real processes each.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>

#include "../common/navsim_fixture.h"
#include "../common/run_command.h"

namespace {
namespace fs = std::filesystem;
using prix::test_support::navsim_fixture_dir;
using prix::test_support::run_command;

int free_port() { return 20000 + static_cast<int>(::getpid() % 20000); }

std::string source(const std::string& filter) {
  const std::string f = navsim_fixture_dir();
  return "navsim:" + f + ",split=mini,filter=" + f + "/filters/" + filter + ".yaml";
}

std::string train_cmd(int rank, int port, const std::string& filter, const std::string& out, const std::string& extra = "") {
  return "WORLD_SIZE=2 RANK=" + std::to_string(rank) + " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " " +
         PRIX_BINARY + " train --model prix-tiny --train " + PRIX_SOURCE_DIR + "/configs/train/tiny.yaml --data '" +
         source(filter) + "' --train-split " + filter + " --val-split " + filter + " --epochs 2 --threads 1 --dist-timeout 60" +
         " --out " + out + " " + extra;
}

// Runs two ranks at once; returns both outputs and exit codes.
struct Pair {
  int code0, code1;
  std::string out0, out1;
};
Pair run_pair(const std::string& cmd0, const std::string& cmd1, const std::string& dir) {
  fs::create_directories(dir);
  const std::string sh = "(" + cmd1 + " > " + dir + "/r1.log 2>&1; echo $? > " + dir + "/r1.rc) & " + cmd0 + " > " + dir +
                         "/r0.log 2>&1; echo $? > " + dir + "/r0.rc; wait";
  run_command(sh);
  auto rd = [](const std::string& p) {
    auto r = run_command("cat " + p);
    return r.out;
  };
  return {std::stoi(rd(dir + "/r0.rc")), std::stoi(rd(dir + "/r1.rc")), rd(dir + "/r0.log"), rd(dir + "/r1.log")};
}

TEST(DistributedCli, RanksWithDifferentInputsRefuseOnEveryRank) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-dist-cli/inputs";
  fs::remove_all(dir);
  {  // another split on rank 1
    auto p = run_pair(train_cmd(0, free_port(), "navmini_fixture", dir + "/a0"), train_cmd(1, free_port(), "all_interval1", dir + "/a1"),
                      dir + "/split");
    EXPECT_EQ(p.code0, 1) << p.out0;
    EXPECT_EQ(p.code1, 1) << p.out1;
    for (auto* o : {&p.out0, &p.out1}) {
      EXPECT_NE(o->find("ranks were started with different inputs: training split"), std::string::npos) << *o;
      EXPECT_EQ(o->find("Abort"), std::string::npos) << *o;
    }
    EXPECT_FALSE(fs::exists(dir + "/a0/checkpoints")) << "no checkpoint after a refused start";
  }
  {  // another recipe (seed) on rank 1
    auto p = run_pair(train_cmd(0, free_port() + 1, "navmini_fixture", dir + "/b0"),
                      train_cmd(1, free_port() + 1, "navmini_fixture", dir + "/b1", "--seed 7"), dir + "/recipe");
    EXPECT_EQ(p.code0, 1) << p.out0;
    EXPECT_EQ(p.code1, 1) << p.out1;
    EXPECT_NE(p.out0.find("different inputs: training recipe"), std::string::npos) << p.out0;
    EXPECT_NE(p.out1.find("different inputs: training recipe"), std::string::npos) << p.out1;
  }
}

TEST(DistributedCli, AloneRankGivesUpAfterTheTimeout) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-dist-cli/alone";
  fs::remove_all(dir);
  std::string cmd = train_cmd(0, free_port() + 2, "navmini_fixture", dir + "/run");
  cmd.replace(cmd.find("--dist-timeout 60"), 17, "--dist-timeout 3");
  const auto t0 = std::chrono::steady_clock::now();
  auto r = run_command(cmd);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_LT(s, 30.0) << r.out;
  EXPECT_NE(r.out.find("rank 0/2 waiting for 1 more rank(s) to join at 127.0.0.1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("gave up after 3 s"), std::string::npos) << r.out;
  EXPECT_NE(run_command(std::string(PRIX_BINARY) + " train --model prix-tiny --train x --data y --out z --dist-timeout 0").code, 0);
}

std::string procs_cmd(const std::string& out, const std::string& extra) {
  return std::string(PRIX_BINARY) + " train --model prix-tiny --train " + PRIX_SOURCE_DIR + "/configs/train/tiny.yaml --data '" +
         source("navmini_fixture") + "' --train-split navmini_fixture --val-split navmini_fixture --threads 1 --out " + out + " " +
         extra;
}

std::string file_bytes(const std::string& p) { return run_command("cat " + p).out; }

// `--procs 2` starts the second rank itself: the same weights, byte for byte, as two processes
// launched torchrun-style by hand.
TEST(DistributedCli, ProcsTrainsAsTwoLaunchedRanks) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-dist-cli/procs";
  fs::remove_all(dir);
  auto a = run_command(procs_cmd(dir + "/a", "--epochs 2 --procs 2"));
  ASSERT_EQ(a.code, 0) << a.out;
  EXPECT_NE(a.out.find("batch 8 x 2 process(es)"), std::string::npos) << a.out;
  EXPECT_TRUE(fs::exists(dir + "/a/rank1.log"));
  auto p = run_pair(train_cmd(0, free_port() + 3, "navmini_fixture", dir + "/b"),
                    train_cmd(1, free_port() + 3, "navmini_fixture", dir + "/b1"), dir + "/pair");
  ASSERT_EQ(p.code0, 0) << p.out0;
  ASSERT_EQ(p.code1, 0) << p.out1;
  const std::string wa = file_bytes(dir + "/a/checkpoints/final.safetensors"), wb = file_bytes(dir + "/b/checkpoints/final.safetensors");
  EXPECT_GT(wa.size(), 1000u);
  EXPECT_TRUE(wa == wb) << "--procs 2 and two launched ranks trained different weights";
}

// A child rank that dies ends the run at once with one line naming it (no wait for Gloo's
// timeout) and no final checkpoint; --procs inside a launched group is refused.
TEST(DistributedCli, ProcsStopsWhenAChildRankDies) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-dist-cli/procs-dies";
  fs::remove_all(dir);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = run_command("{ " + procs_cmd(dir, "--epochs 500 --procs 2") + " & p=$!; sleep 4; pkill -KILL -P $p; wait $p; } 2>&1");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_LT(s, 60.0) << r.out;
  EXPECT_NE(r.out.find("prix: error: train: rank 1 was killed by signal"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir + "/checkpoints/final.safetensors"));
  auto in_group = run_command("WORLD_SIZE=2 RANK=0 " + procs_cmd(dir + "-g", "--epochs 1 --procs 2"));
  EXPECT_EQ(in_group.code, 1) << in_group.out;
  EXPECT_NE(in_group.out.find("inside a launched group"), std::string::npos) << in_group.out;
  EXPECT_NE(run_command(procs_cmd(dir + "-z", "--epochs 1 --procs 0")).code, 0);
}

}  // namespace
