// NAVSIM v2.2's two-stage EPDMS on world scenes (spec navsim-scoring.md 2.7): the world's episodes
// (a scene, its frame 0.5 s earlier, synthetic follow-ups from perturbed runs), checked against the
// scene itself, and the aggregation checked against a recomputation from the scored rows and the
// scenes' own poses; then the CLI end to end.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "../common/run_command.h"
#include "prix/core/atomic_file.h"
#include "prix/core/config.h"
#include "prix/eval/runner.h"
#include "prix/geom/se2.h"
#include "prix/scene/scene_json.h"
#include "prix/world/world.h"

using namespace prix;
using namespace prix::eval;

namespace {
namespace fs = std::filesystem;

world::WorldConfig two_stage_config() {
  world::WorldConfig cfg;
  cfg.two_stage.enabled = true;
  cfg.two_stage.followup_offsets_m = {-2.0, 0.0, 2.0};
  return cfg;
}

world::Episode episode(uint64_t seed, const std::string& kind) {
  world::GenerateOptions opt;
  opt.render = false;
  opt.scenario = kind;
  return world::generate_episode(two_stage_config(), seed, opt);
}

bool same_pose(const geom::Pose2& a, const geom::Pose2& b) { return a.x == b.x && a.y == b.y && a.heading == b.heading; }

// EPDMS of one row with all five weights, from its fields (spec 2.4).
double epdms16(const MetricRow& r) {
  return r.nc * r.dac * r.ddc * r.tlc * (5 * r.ep + 5 * r.ttc + 2 * r.lk + 2 * r.hc + 2 * r.ec) / 16.0;
}
}  // namespace

// The episode's frames are the scene's own simulation seen at other moments: the previous frame is
// the scene shifted by one 2 Hz frame; the follow-up of offset 0 starts exactly where the scene's
// expert is at 4 s; the others start about their offset away; tokens say original / synthetic.
TEST(WorldTwoStage, EpisodeFramesAreTheScenesOwnRunAtOtherMoments) {
  int offset_checked = 0;
  for (const std::string kind : {"lane_follow", "car_following", "turn_left", "red_light", "pedestrian_crossing"}) {
    for (uint64_t seed : {11ull, 12ull}) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      const world::Episode ep = episode(seed, kind);
      world::GenerateOptions opt;
      opt.render = false;
      opt.scenario = kind;
      // Two-stage leaves the scene itself as it is without it.
      EXPECT_EQ(scene::scene_to_json(ep.scene), scene::scene_to_json(world::generate_scene(world::WorldConfig{}, seed, opt)));
      ASSERT_TRUE(ep.previous.has_value());
      const scene::Scene& s = ep.scene;
      const scene::Scene& p = *ep.previous;
      EXPECT_EQ(s.token.size(), 16u);
      EXPECT_EQ(p.token.size(), 16u);
      EXPECT_NE(p.token, s.token);
      EXPECT_EQ(p.log_name, s.log_name);
      EXPECT_EQ(s.current().time_us - p.current().time_us, 500000);
      // p's frame i + 1 is s's frame i (the extrapolated -2.0 s frame is p's frame 0 only).
      for (size_t i = 0; i + 1 < s.ego.size(); ++i) {
        EXPECT_TRUE(same_pose(p.ego[i + 1].rear_axle, s.ego[i].rear_axle)) << "frame " << i;
        EXPECT_EQ(p.ego[i + 1].vx, s.ego[i].vx);
        EXPECT_EQ(p.ego[i + 1].time_us, s.ego[i].time_us);
      }
      ASSERT_FALSE(ep.followups.empty());
      std::map<double, const scene::Scene*> by_offset;
      for (auto& [now, prev] : ep.followups) {
        EXPECT_EQ(now.token.size(), 17u);
        EXPECT_EQ(prev.token.size(), 17u);
        EXPECT_EQ(now.log_name, s.log_name);
        EXPECT_EQ(now.current().time_us - prev.current().time_us, 500000);
        EXPECT_EQ(now.current().time_us - s.current().time_us, 4000000);
        for (size_t i = 0; i + 1 < now.ego.size(); ++i) EXPECT_TRUE(same_pose(prev.ego[i + 1].rear_axle, now.ego[i].rear_axle));
      }
      // The offsets that survived, in config order: match by the start position along the heading.
      const geom::Pose2 at4 = s.ego.at(s.current_index + 8).rear_axle;
      bool zero = false;
      for (auto& [now, prev] : ep.followups) {
        const geom::Vec2 d = geom::to_local(at4, geom::Vec2{now.current().rear_axle.x, now.current().rear_axle.y});
        if (same_pose(now.current().rear_axle, at4)) zero = true;
        EXPECT_LT(std::fabs(d.x), 2.0 + 1.5) << "a follow-up starts further than its offset from the expert's 4 s pose";
        EXPECT_LT(std::fabs(d.y), 0.5);
        if (std::fabs(d.x) > 0.5) ++offset_checked;
      }
      EXPECT_TRUE(zero) << "the zero-offset follow-up must start at the expert's 4 s pose";
    }
  }
  EXPECT_GT(offset_checked, 5) << "the +-2 m offsets should usually leave the ego elsewhere at 4 s";
}

// score_scenes + aggregate_two_stage on episodes, against a recomputation: EC written to both
// scenes of every pair and the score over all five weights; then (g1 + g2) / 2 per entry with
// Gaussian weights from the agent's 4 s endpoint and each follow-up's start, both taken from the
// scenes here, not from the results.
TEST(WorldTwoStage, AggregationMatchesARecomputationFromRowsAndScenes) {
  std::vector<scene::Scene> scenes;
  std::vector<TwoStageEntry> entries;
  uint64_t seed = 21;  // one seed per episode: the token is the seed's hex
  for (const std::string kind : {"lane_follow", "car_following", "stopped_lead", "turn_right"}) {
    world::Episode ep = episode(seed++, kind);
    TwoStageEntry e{ep.scene.token, ep.previous->token, {}};
    scenes.push_back(ep.scene);
    scenes.push_back(*ep.previous);
    for (auto& [now, prev] : ep.followups) {
      e.followups.emplace_back(now.token, prev.token);
      scenes.push_back(now);
      scenes.push_back(prev);
    }
    entries.push_back(e);
  }
  for (const std::string agent : {"expert", "constant-velocity"}) {
    SCOPED_TRACE(agent);
    RunOptions opt;
    opt.version = ScorerVersion::V2_2;
    opt.traffic = Traffic::Reactive;
    opt.progress = false;
    AgentFn fn = [&](const scene::Scene& s, const SceneScorer&) {
      return agent == "expert" ? expert_trajectory(s) : constant_velocity_trajectory(s);
    };
    auto res = score_scenes(scenes.size(), [&](size_t i) { return scenes[i]; }, fn, opt);
    const TwoStageSummary ts = aggregate_two_stage(res, entries);
    std::map<std::string, const SceneResult*> by;
    for (auto& r : res) {
      ASSERT_TRUE(r.valid) << r.token << ": " << r.error;
      by[r.token] = &r;
    }
    auto pair_ok = [&](const std::string& a, const std::string& b) {
      EXPECT_FALSE(std::isnan(by[a]->row.ec)) << a;
      EXPECT_EQ(by[a]->row.ec, by[b]->row.ec) << "EC goes on both scenes of a pair";
      EXPECT_NEAR(by[a]->row.score, epdms16(by[a]->row), 1e-12);
      EXPECT_NEAR(by[b]->row.score, epdms16(by[b]->row), 1e-12);
    };
    double total = 0;
    if (std::getenv("PRIX_TEST_VERBOSE"))
      for (auto& r : res)
        std::fprintf(stderr, "%s %s score %.3f nc %.1f dac %.1f ddc %.1f tlc %.1f ep %.2f ttc %.1f lk %.1f hc %.1f ec %.1f\n", r.token.c_str(),
                     r.name.c_str(), r.row.score, r.row.nc, r.row.dac, r.row.ddc, r.row.tlc, r.row.ep, r.row.ttc, r.row.lk, r.row.hc, r.row.ec);
    for (auto& e : entries) {
      pair_ok(e.orig, e.prev);
      for (auto& [now, prev] : e.followups) pair_ok(now, prev);
      auto group = [&](const std::string& anchor, bool use_now) {
        const scene::Scene* a = nullptr;
        for (auto& s : scenes)
          if (s.token == anchor) a = &s;
        const auto traj = agent == "expert" ? expert_trajectory(*a) : constant_velocity_trajectory(*a);
        const geom::Vec2 end = geom::to_global(a->current().rear_axle, geom::Vec2{traj.back().x, traj.back().y});
        double ws = 0, wsum = 0, n = 0, plain = 0;
        for (auto& f : e.followups) {
          const std::string& t = use_now ? f.first : f.second;
          const scene::Scene* fs = nullptr;
          for (auto& s : scenes)
            if (s.token == t) fs = &s;
          const double dx = end.x - fs->current().rear_axle.x, dy = end.y - fs->current().rear_axle.y;
          const double w = std::exp(-(dx * dx + dy * dy) / 0.2);
          ws += w * by[t]->row.score, wsum += w, plain += by[t]->row.score, ++n;
        }
        const double mean = wsum > 1e-8 ? ws / wsum : plain / n;
        return by[anchor]->row.score * mean;
      };
      total += (group(e.orig, true) + group(e.prev, false)) / 2;
    }
    EXPECT_EQ(ts.entries, 4);
    EXPECT_EQ(ts.used, 4);
    EXPECT_EQ(ts.left_out_scenes, 0);
    EXPECT_NEAR(ts.epdms, total / entries.size(), 1e-9);
    if (agent == "expert") {
      EXPECT_GT(ts.epdms, 0.8) << "the world's expert passes its own follow-ups";
    }
  }
}

// A scene whose pair partner is missing is left out of the score table, and an entry whose
// follow-ups are all gone is skipped (not scored as zero).
TEST(WorldTwoStage, MissingPartnersAreLeftOutNotZero) {
  world::Episode ep = episode(31, "lane_follow");
  std::vector<scene::Scene> scenes{ep.scene, *ep.previous};
  TwoStageEntry e{ep.scene.token, ep.previous->token, {}};
  for (auto& [now, prev] : ep.followups) e.followups.emplace_back(now.token, prev.token);
  RunOptions opt;
  opt.version = ScorerVersion::V2_2;
  opt.progress = false;
  auto res = score_scenes(scenes.size(), [&](size_t i) { return scenes[i]; },
                          [](const scene::Scene& s, const SceneScorer&) { return expert_trajectory(s); }, opt);
  const TwoStageSummary ts = aggregate_two_stage(res, {e});
  EXPECT_TRUE(std::isnan(ts.epdms));
  EXPECT_EQ(ts.used, 0);
  EXPECT_EQ(ts.left_out_scenes, (int)(2 * ep.followups.size()));
  EXPECT_FALSE(std::isnan(res[0].row.ec)) << "the stage-1 pair is whole";
}

// The CLI: `prix world generate --two-stage`, then `prix eval --two-stage` reports the two-stage
// EPDMS (summary.json) and the split <split>_two_stage; without follow-ups it is one clear error.
TEST(WorldTwoStage, CliGenerateAndEval) {
  using prix::test_support::run_command;
  const std::string d = std::string(PRIX_BUILD_DIR) + "/test-world-two-stage";
  fs::remove_all(d);
  fs::create_directories(d);
  write_file_atomic(d + "/world.yaml", "camera:\n  width: 192\n  height: 108\n  render: false\nsplits:\n  test_fraction: 0.5\n");
  const std::string prix = PRIX_BINARY;
  auto g = run_command(prix + " world generate --config " + d + "/world.yaml --scenes 6 --seed 3 --out " + d + "/w --two-stage --no-progress");
  ASSERT_EQ(g.code, 0) << g.out;
  auto plain = run_command(prix + " world generate --config " + d + "/world.yaml --scenes 2 --seed 3 --out " + d + "/plain --no-progress");
  ASSERT_EQ(plain.code, 0) << plain.out;
  auto r = run_command(prix + " eval --data world:" + d + "/w --metric epdms --two-stage --agent expert --out " + d +
                       "/eval --no-progress --no-report --worst 0");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("two-stage EPDMS"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(read_file(d + "/eval/summary.json"));
  ASSERT_TRUE(j.contains("two_stage_epdms")) << j.dump();
  const double v = std::stod(j["two_stage_epdms"].get<std::string>());
  EXPECT_GT(v, 0.8);
  EXPECT_LE(v, 1.0);
  EXPECT_EQ(j["traffic"], "reactive") << "NAVSIM's two-stage default";
  auto bad = run_command(prix + " eval --data world:" + d + "/plain --metric epdms --two-stage --agent expert --out " + d +
                         "/bad --no-progress --no-report");
  EXPECT_EQ(bad.code, 1) << bad.out;
  EXPECT_NE(bad.out.find("not a two-stage world"), std::string::npos) << bad.out;
  auto pdms = run_command(prix + " eval --data world:" + d + "/w --two-stage --agent expert --out " + d + "/bad2 --no-progress");
  EXPECT_EQ(pdms.code, 1) << pdms.out;
  EXPECT_NE(pdms.out.find("--metric epdms"), std::string::npos) << pdms.out;
}

// The config keys: parsed, range-checked, and written back into the manifest's effective config.
TEST(WorldTwoStage, ConfigKeysParseRoundTripAndRefuseBadValues) {
  auto parse = [](const std::string& y) {
    ConfigReader r = ConfigReader::from_string(y, "w.yaml");
    return world::world_config_from(r);
  };
  const world::WorldConfig c = parse("two_stage:\n  enabled: true\n  followup_offsets_m: [-1.5, 0, 3]\n");
  EXPECT_TRUE(c.two_stage.enabled);
  EXPECT_EQ(c.two_stage.followup_offsets_m, (std::vector<double>{-1.5, 0.0, 3.0}));
  const world::WorldConfig back = parse(world::world_config_yaml(c));
  EXPECT_TRUE(back.two_stage.enabled);
  EXPECT_EQ(back.two_stage.followup_offsets_m, c.two_stage.followup_offsets_m);
  EXPECT_FALSE(parse("max_attempts: 30\n").two_stage.enabled);
  for (const char* bad : {"two_stage:\n  followup_offsets_m: [25]\n", "two_stage:\n  followup_offsets_m: []\n",
                          "two_stage:\n  enabled: true\n  offsets: [1]\n", "two_stage:\n  followup_offsets_m: [.nan]\n"}) {
    EXPECT_THROW(parse(bad), ConfigError) << bad;
  }
}
