// The one Agent interface: each kind through parse_agent, against an independent oracle (the
// scene's logged future, the constant-velocity formula, PDM-Closed's own trajectory from the
// scorer, a file's bytes), the errors of unknown specs, and the pieces eval builds on it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../common/scratch.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/agent.h"
#include "prix/eval/compare.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/runner.h"
#include "prix/world/world.h"

namespace {
using namespace prix;
using namespace prix::eval;

scene::Scene world_scene(uint64_t seed) {
  world::WorldConfig cfg;
  cfg.render = false;
  return world::generate_scene(cfg, seed);
}

TEST(Agents, ExpertPlansTheLoggedFuture) {
  const auto s = world_scene(21);
  auto a = parse_agent("expert");
  EXPECT_EQ(a->name(), "expert");
  EXPECT_EQ(a->inputs(), AgentInputs::Privileged);
  const Plan p = a->plan({&s, nullptr});
  const auto want = s.future_trajectory(8);
  ASSERT_EQ(p.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(p[i].x, want[i].x);
    EXPECT_EQ(p[i].y, want[i].y);
    EXPECT_EQ(p[i].heading, want[i].heading);
  }
}

TEST(Agents, ConstantVelocityGoesStraightAtTheCurrentSpeed) {
  auto s = world_scene(22);
  s.ego[s.current_index].vx = 3.0, s.ego[s.current_index].vy = 4.0;  // |v| = 5
  const Plan p = parse_agent("constant-velocity")->plan({&s, nullptr});
  ASSERT_EQ(p.size(), 8u);
  for (int k = 0; k < 8; ++k) {
    EXPECT_DOUBLE_EQ(p[k].x, (k + 1) * 0.5 * 5.0);
    EXPECT_EQ(p[k].y, 0.0);
    EXPECT_EQ(p[k].heading, 0.0);
  }
}

TEST(Agents, PdmClosedIsTheScorersPdmClosedWithOrWithoutAScorer) {
  const auto s = world_scene(23);
  const SceneScorer sc(s, ScorerVersion::V1_1);
  const Plan want = pdm_closed_trajectory(sc);
  auto a = parse_agent("pdm-closed");
  const Plan with = a->plan({&s, &sc}), without = a->plan({&s, nullptr});
  ASSERT_EQ(with.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(with[i].x, want[i].x);
    EXPECT_EQ(without[i].x, want[i].x);
    EXPECT_EQ(without[i].y, want[i].y);
  }
}

TEST(Agents, FileAgentReadsTheTokensPlanAndThePlanVerbsJson) {
  const auto s = world_scene(24);
  const std::string f = test_support::scratch_path("agent_trajs.json");
  write_file_atomic(f, "{\"" + s.token + "\": [[1,0,0],[2,0,0],[3,0,0],[4,0,0],[5,0,0],[6,0,0],[7,0,0],[8,0.5,0.1]]}");
  auto a = parse_agent(f);
  EXPECT_EQ(a->name(), f);
  const Plan p = a->plan({&s, nullptr});
  ASSERT_EQ(p.size(), 8u);
  EXPECT_EQ(p[7].y, 0.5);
  EXPECT_EQ(p[7].heading, 0.1);
  scene::Scene other = s;
  other.token = "not_in_the_file";
  EXPECT_THROW(a->plan({&other, nullptr}), Error);
  // What `prix plan --data SPEC --scene TOKEN --out plan.json` writes.
  const std::string pf = test_support::scratch_path("plan_out.json");
  std::string poses;
  for (int i = 0; i < 8; ++i)
    poses += std::string(i ? "," : "") + "{\"t_s\": " + std::to_string(0.5 * (i + 1)) + ", \"x\": " + std::to_string(i + 1) +
             ", \"y\": 0.25, \"heading\": 0.0}";
  write_file_atomic(pf, "{\"frame\": \"ego\", \"model\": \"m\", \"scene\": \"" + s.token + "\", \"poses\": [" + poses + "]}");
  const Plan q = parse_agent(pf)->plan({&s, nullptr});
  ASSERT_EQ(q.size(), 8u);
  EXPECT_EQ(q[3].x, 4.0);
  EXPECT_EQ(q[3].y, 0.25);
  write_file_atomic(pf, "{\"frame\": \"ego\", \"poses\": [" + poses + "]}");  // from --images: no scene
  EXPECT_THROW(parse_agent(pf), Error);
  std::filesystem::remove(f), std::filesystem::remove(pf);
}

TEST(Agents, CheckpointNeedsTheFactoryAndAnExistingFile) {
  std::string w;
  EXPECT_TRUE(is_checkpoint_spec("checkpoint:a/b.safetensors", &w));
  EXPECT_EQ(w, "a/b.safetensors");
  EXPECT_FALSE(is_checkpoint_spec("expert"));
  try {
    parse_agent("checkpoint:/no/such/file.safetensors");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/file.safetensors"), std::string::npos);
  }
  // A factory installed: it gets the weights and the options.
  const std::string f = test_support::scratch_path("fake.safetensors");
  write_file_atomic(f, "x");
  std::string seen;
  int steps = 0;
  set_checkpoint_agent_factory([&](const std::string& weights, const AgentOptions& o) {
    seen = weights, steps = o.denoising_steps;
    return make_constant_velocity_agent();
  });
  AgentOptions o;
  o.denoising_steps = 4;
  EXPECT_NE(parse_agent("checkpoint:" + f, o), nullptr);
  EXPECT_EQ(seen, f);
  EXPECT_EQ(steps, 4);
  set_checkpoint_agent_factory(nullptr);
  EXPECT_THROW(parse_agent("checkpoint:" + f), Error);
  std::filesystem::remove(f);
}

TEST(Agents, AnUnknownSpecListsTheValidForms) {
  try {
    parse_agent("expret");
    FAIL();
  } catch (const Error& e) {
    const std::string m = e.what();
    for (const char* form : {"'expret'", "expert", "constant-velocity", "pdm-closed", "checkpoint:WEIGHTS", "FILE"})
      EXPECT_NE(m.find(form), std::string::npos) << m;
  }
}

TEST(Agents, CheckPlanRefusesWrongCountsAndNaN) {
  Plan p(8, {1, 0, 0});
  EXPECT_NO_THROW(check_plan(p, 8, "a", "t"));
  p[2].y = std::nan("");
  EXPECT_THROW(check_plan(p, 8, "a", "t"), Error);
  EXPECT_THROW(check_plan(Plan(7, {1, 0, 0}), 8, "a", "t"), Error);
}

TEST(Agents, ScoringThroughTheInterfaceEqualsTheScorerDirectly) {
  const auto s = world_scene(25);
  RunOptions ro;
  ro.progress = false;
  auto res = score_scenes(1, [&](size_t) { return s; }, scoring_function(parse_agent("constant-velocity")), ro);
  ASSERT_TRUE(res[0].valid);
  const SceneScorer sc(s, ScorerVersion::V1_1);
  EXPECT_EQ(res[0].row.score, sc.score(constant_velocity_trajectory(s), 0.5).row.score);
}

TEST(Compare, PairsRunsByTokenWithTheirStandardErrors) {
  const std::string a = test_support::scratch_path("cmp_a"), b = test_support::scratch_path("cmp_b");
  for (auto& d : {a, b}) make_dirs(d);
  write_file_atomic(a + "/summary.json", "{\"agent\": \"A\"}");
  write_file_atomic(b + "/summary.json", "{\"agent\": \"B\"}");
  // Differences 0.5, 0.1, -0.3 on the three shared valid scenes; "d" only in A; "e" invalid in B.
  write_file_atomic(a + "/scenes.csv", "token,name,valid,NC,PDMS,reasons\n\"a\",\"k\",1,1,0.9,\"\"\n\"b\",\"k\",1,1,0.6,\"x, y\"\n"
                                       "\"c\",\"k\",1,0,0.2,\"\"\n\"d\",\"k\",1,1,1,\"\"\n\"e\",\"k\",1,1,1,\"\"\n");
  write_file_atomic(b + "/scenes.csv", "token,name,valid,NC,PDMS,reasons\n\"a\",\"k\",1,1,0.4,\"\"\n\"b\",\"k\",1,1,0.5,\"\"\n"
                                       "\"c\",\"k\",1,1,0.5,\"\"\n\"e\",\"k\",0,,,\"missing\"\n");
  const RunComparison c = compare_runs(a, b);
  EXPECT_EQ(c.paired, 3u);
  ASSERT_GE(c.columns.size(), 2u);
  EXPECT_EQ(c.columns[0].name, "PDMS");
  EXPECT_NEAR(c.columns[0].margin.mean, 0.1, 1e-12);
  // sample std of (0.5, 0.1, -0.3) = 0.4; / sqrt(3)
  EXPECT_NEAR(c.columns[0].margin.se, 0.4 / std::sqrt(3.0), 1e-12);
  EXPECT_EQ(c.columns[1].name, "NC");
  EXPECT_NEAR(c.columns[1].margin.mean, -1.0 / 3, 1e-12);
  EXPECT_EQ(c.largest.front().first, "a");
  EXPECT_EQ(split_csv_line("\"x, \"\"y\"\"\",2"), (std::vector<std::string>{"x, \"y\"", "2"}));
  std::filesystem::remove_all(a), std::filesystem::remove_all(b);
}

}  // namespace
