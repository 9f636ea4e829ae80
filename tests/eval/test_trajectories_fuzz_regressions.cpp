// The trajectories-file reader of `prix eval --agent FILE` under the inputs of its libFuzzer
// target (fuzz/fuzz_trajectories.cpp): every input the fuzzer found a bug with is kept in
// tests/fixtures/fuzz/trajectories/ and replayed here through the same steps as the target, with
// the seed corpus (fuzz/corpus/trajectories/, written by fuzz/trajectories_seeds.py); each must
// end in success or a prix::Error, and what the reader accepts is non-empty and finite (run under
// PRIX_SANITIZE=address for the full check). The seeds are also checked to decode as written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/runner.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;
using namespace prix::eval;

using Trajectories = std::map<std::string, std::vector<geom::Pose2>>;

// fuzz/fuzz_trajectories.cpp's steps on one input: both formats, the reader's promises checked,
// the first 8-pose trajectory scored under v1.1 and v2.2. Returns the trajectories read.
size_t trajectories_steps(const std::string& bytes, const SceneScorer& v11, const SceneScorer& v22) {
  size_t read = 0;
  for (const char* name : {"fuzz/trajectories.json", "fuzz/trajectories.safetensors"}) {
    Trajectories trajs;
    try {
      trajs = parse_trajectories(bytes, name);
    } catch (const Error&) {
      continue;
    }
    bool scored = false;
    for (const auto& [token, poses] : trajs) {
      ++read;
      EXPECT_FALSE(poses.empty()) << name << ": " << token;
      for (const auto& p : poses)
        EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.heading)) << name << ": " << token;
      if (scored || poses.size() != 8) continue;
      scored = true;
      for (const SceneScorer* sc : {&v11, &v22}) {
        try {
          (void)sc->score(poses, 0.5).row.score;
        } catch (const Error&) {
        }
      }
    }
  }
  return read;
}

std::string corpus(const std::string& name) { return PRIX_SOURCE_DIR + std::string("/fuzz/corpus/trajectories/") + name; }
}  // namespace

TEST(TrajectoriesFuzzRegressions, KeptInputsAndSeedsEndInSuccessOrError) {
  const auto cases = read_navsim_cases(std::string(PRIX_FIXTURES_DIR) + "/golden/navsim-v1.1/01_straight_good.json");
  const SceneScorer v11(cases.at(0).scene, ScorerVersion::V1_1), v22(cases.at(0).scene, ScorerVersion::V2_2);
  size_t n = 0;
  for (const char* base : {"/tests/fixtures/fuzz/trajectories", "/fuzz/corpus/trajectories"}) {
    const fs::path dir = PRIX_SOURCE_DIR + std::string(base);
    if (!fs::exists(dir)) continue;
    for (auto& e : fs::directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      SCOPED_TRACE(e.path().string());
      (void)trajectories_steps(read_file(e.path().string()), v11, v22);
      ++n;
    }
  }
  EXPECT_GE(n, 4u);
}

// fuzz/trajectories_seeds.py: what each seed holds, so the fuzzer starts from files the reader
// takes (poses of the second scene of plain.json: 5 m/s turning at 0.15 rad/s).
TEST(TrajectoriesFuzzRegressions, SeedsDecodeAsWritten) {
  const Trajectories plain = read_trajectories_file(corpus("plain.json"));
  ASSERT_EQ(plain.size(), 2u);
  ASSERT_EQ(plain.at("a1b2c3d4e5f60718").size(), 8u);
  EXPECT_DOUBLE_EQ(plain.at("a1b2c3d4e5f60718")[7].x, 32.0);
  EXPECT_NEAR(plain.at("f0e1d2c3b4a59687")[7].heading, 8 * 0.5 * 0.15, 1e-6);

  const Trajectories wrapped = read_trajectories_file(corpus("wrapped_poses.json"));
  ASSERT_EQ(wrapped.size(), 2u);
  EXPECT_EQ(wrapped.at("0123456789abcdef").size(), 8u);
  EXPECT_DOUBLE_EQ(wrapped.at("fedcba9876543210")[7].x, 0.0);

  const Trajectories f32 = read_trajectories_file(corpus("f32.safetensors"));
  ASSERT_EQ(f32.size(), 2u);
  EXPECT_FLOAT_EQ(static_cast<float>(f32.at("a1b2c3d4e5f60718")[0].x), 4.0f);
  EXPECT_EQ(f32.at("f0e1d2c3b4a59687").size(), 8u);

  const Trajectories f64 = read_trajectories_file(corpus("f64_meta.safetensors"));
  ASSERT_EQ(f64.size(), 2u);
  EXPECT_EQ(f64.at("0123456789abcdef").size(), 8u);
  EXPECT_EQ(f64.at("short").size(), 6u);  // read; eval then refuses the scene for its pose count
  // The same bytes through parse_trajectories, as the fuzzer feeds them.
  EXPECT_EQ(parse_trajectories(read_file(corpus("f64_meta.safetensors")), "x.safetensors").at("short").size(), 6u);
}
