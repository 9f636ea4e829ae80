// prix eval's run rules, through the command: one run per --out (the run lock), no mean printed
// for a split with no valid scene, and a checkpoint agent's errors name what --agent can do.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "../common/run_command.h"
#include "../common/scratch.h"
#include "../common/small_world.h"
#include "prix/core/atomic_file.h"
#include "prix/core/safetensors.h"
#include "prix/world/dataset.h"

namespace {
using namespace prix;
using test_support::run_command;
namespace fs = std::filesystem;

std::string world(const std::string& name) { return test_support::unrendered_world(name, 6, 5); }

TEST(EvalCliRules, ASecondRunIntoAFolderInUseIsRefused) {
  const std::string w = world("rules_world"), out = test_support::scratch_path("rules_out");
  fs::remove_all(out);
  fs::create_directories(out);
  // A live holder: this test process.
  write_file_atomic(out + "/.lock", std::to_string(::getpid()) + " " + [] {
    char h[256] = {0};
    gethostname(h, sizeof h - 1);
    return std::string(h);
  }() + "\n");
  const auto before = std::distance(fs::directory_iterator(out), fs::directory_iterator{});
  const auto r = run_command(std::string(PRIX_BINARY) + " eval --data " + w + " --split train --agent constant-velocity --no-progress --out " + out);
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("in use by process " + std::to_string(::getpid())), std::string::npos) << r.out;
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator{}), before);  // nothing written
  fs::remove(out + "/.lock");
  const auto ok = run_command(std::string(PRIX_BINARY) + " eval --data " + w + " --split train --agent constant-velocity --no-progress --out " + out);
  EXPECT_EQ(ok.code, 0) << ok.out;
  EXPECT_FALSE(fs::exists(out + "/.lock"));  // released at the end
  fs::remove_all(out), fs::remove_all(w);
}

TEST(EvalCliRules, NoValidSceneHasNoMean) {
  const std::string w = world("rules_world2"), out = test_support::scratch_path("rules_out2");
  fs::remove_all(out);
  const std::string f = test_support::scratch_path("rules_trajs.json");
  write_file_atomic(f, "{\"none_of_these\": [[1,0,0]]}");
  const auto r = run_command(std::string(PRIX_BINARY) + " eval --data " + w + " --split train --agent " + f +
                             " --no-progress --no-report --out " + out);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("mean score n/a (no valid scene)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("mean score 0.0000"), std::string::npos) << r.out;
  fs::remove_all(out), fs::remove_all(w), fs::remove(f);
}

TEST(EvalCliRules, ACheckpointWithoutItsModelSaysWhatToDo) {
  const std::string w = world("rules_world3"), out = test_support::scratch_path("rules_out3");
  const std::string f = test_support::scratch_path("bare.safetensors");
  SafeTensors st;
  StTensor t;
  t.dtype = DType::F32, t.shape = {1}, t.bytes.assign(4, '\0');
  st.add("x", t);
  write_safetensors(f, st);
  const auto r = run_command(std::string(PRIX_BINARY) + " eval --data " + w + " --split train --agent checkpoint:" + f +
                             " --no-progress --out " + out);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("no model_config"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("prix weights import"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("(--model)"), std::string::npos) << r.out;  // eval has no --model
  fs::remove_all(out), fs::remove_all(w), fs::remove(f);
}

}  // namespace

namespace {
TEST(EvalCliRules, TrajectoriesForScenesOutsideTheSplitAreSaid) {
  using namespace prix;
  const std::string w = world("rules_world4"), out = test_support::scratch_path("rules_out4");
  fs::remove_all(out);
  std::string json = "{";
  std::ifstream split(w + "/splits/train.txt");
  std::string tok;
  int n = 0;
  const std::string pose = "[[1,0,0],[2,0,0],[3,0,0],[4,0,0],[5,0,0],[6,0,0],[7,0,0],[8,0,0]]";
  while (std::getline(split, tok))
    if (!tok.empty()) json += std::string(n++ ? "," : "") + "\"" + tok + "\": " + pose;
  json += ", \"zz_not_a_scene\": " + pose + ", \"zz_other\": " + pose + "}";
  const std::string f = test_support::scratch_path("rules_trajs4.json");
  write_file_atomic(f, json);
  const auto r = run_command(std::string(PRIX_BINARY) + " eval --data " + w + " --split train --agent " + f +
                             " --no-progress --no-report --out " + out);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("2 of " + std::to_string(n + 2) + " trajectories are for scenes not in split 'train' (not scored); first: zz_not_a_scene"),
            std::string::npos)
      << r.out;
  fs::remove_all(out), fs::remove_all(w), fs::remove(f);
}
}  // namespace
