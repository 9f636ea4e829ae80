// `prix eval` machinery: agents without a model, trajectory files, parallel scoring of scenes and
// the report folder (summary.json, scenes.csv, summary.md, PNGs of the worst scenes). Torch-free.
#pragma once
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "prix/eval/agent.h"
#include "prix/eval/cases.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/nuscenes.h"
#include "prix/scene/source.h"

namespace prix::eval {

// Built-in agents. `expert` = logged future (needs 8 future frames); `constant-velocity` =
// ((k+1) * 0.5 * |v|, 0, 0); `pdm-closed` = PDM-Closed's own trajectory at 0.5 s. Ego frame.
std::vector<geom::Pose2> expert_trajectory(const scene::Scene& s);
std::vector<geom::Pose2> constant_velocity_trajectory(const scene::Scene& s);
std::vector<geom::Pose2> pdm_closed_trajectory(const SceneScorer& scorer);

// Trajectories file: safetensors (one tensor per scene token, shape [8, 3] or [N, 3], float32 or
// float64) or JSON ({"token": [[x, y, h], ...]} or {"trajectories": {...}}). Throws prix::Error
// naming the file and the scene for wrong shapes or non-finite values.
std::map<std::string, std::vector<geom::Pose2>> read_trajectories_file(const std::string& path);
// The same from the file's bytes (what read_trajectories_file parses): `source` names the file in
// errors and its extension picks the format (".safetensors", anything else JSON).
std::map<std::string, std::vector<geom::Pose2>> parse_trajectories(const std::string& bytes, const std::string& source);

struct SceneResult {
  std::string token, name, log_name;
  double start_time_s = 0;
  bool synthetic = false;
  bool valid = false;
  std::string error;
  MetricRow row, pdm_row;
  States simulated;
  geom::Vec2 start_position;    // current rear axle, global (two-stage weights)
  geom::Vec2 planned_endpoint;  // the agent's last planned pose (4 s), global
  double seconds = 0;
  double build_seconds = 0;   // metric cache + PDM-Closed (+ human row) for the scene
  double score_seconds = 0;   // scoring the agent trajectory (simulation + metrics)
  int bench_count = 0;        // extra trajectories scored for --bench
  double bench_seconds = 0;
  std::shared_ptr<const SceneScorer> scorer;  // kept only for the worst scenes' pictures
};

// Returns the trajectory to score for a scene (throws to mark the scene invalid with a reason).
using AgentFn = std::function<std::vector<geom::Pose2>(const scene::Scene&, const SceneScorer&)>;

// The scorer's view of an agent: it plans the scene it is given, with that scene's SceneScorer.
AgentFn scoring_function(AgentPtr agent);
// Plans made beforehand (Agent::plan_split), looked up by the scene's token; a scene without one
// is invalid with a reason naming the agent.
AgentFn planned_function(std::shared_ptr<const std::map<std::string, Plan>> plans, const std::string& agent_name);
// What `prix eval`, the demo and validation score: the agent's plans of the split's scenes, made
// up front in batches for an agent that prefers_split, else scene by scene while scoring.
AgentFn split_scoring_function(const AgentPtr& agent, const scene::SceneSourcePtr& source, const std::string& split);

struct RunOptions {
  ScorerVersion version = ScorerVersion::V1_1;
  Traffic traffic = Traffic::NonReactive;  // EPDMS only
  int threads = 1;
  bool progress = true;
  int worst_pngs = 5;
  int bench_repeats = 0;  // score this many perturbed copies of each trajectory and time them
};

// Scores scenes in parallel (one SceneScorer per scene). Scenes are given by a loader so that
// only `threads` scenes are in memory at a time. `token_of(i)` (optional) names scene i before it
// is loaded, so a scene that fails to load keeps its token in the results. A trajectory whose
// pose count is not horizon / interval (8 poses of 0.5 s for NAVSIM's 4 s) makes its scene
// invalid with the reason.
std::vector<SceneResult> score_scenes(size_t count, const std::function<scene::Scene(size_t)>& load,
                                      const AgentFn& agent, const RunOptions& opt,
                                      const std::function<std::string(size_t)>& token_of = nullptr);

// EPDMS one-stage EC (spec §2.6): original scenes of one log sorted by start time, each paired
// with its predecessor when 0 < dt <= 0.55 s; EC goes on the later scene and its score is
// recomputed (/16); scenes without a predecessor keep EC = NaN (/14).
void apply_one_stage_ec(std::vector<SceneResult>& results);

// EPDMS two-stage aggregation (spec §2.7) over scored scenes.
// One mapping entry: stage-1 tokens (t, t - 0.5 s) and the synthetic (now, prev) pairs; the same
// value a SceneSource gives (scene/source.h).
using TwoStageEntry = scene::TwoStageGroup;
struct TwoStageInputs {
  std::map<std::string, double> score;                // final per-scene score
  std::map<std::string, geom::Vec2> planned_endpoint;  // stage-1 scenes: agent's 4 s pose, global
  std::map<std::string, geom::Vec2> start_position;    // synthetic scenes: start rear axle, global
};
// Mean over entries (NaN entries skipped) of (g1 + g2) / 2 with Gaussian-weighted follow-ups
// (sigma^2 = 0.1 m^2, uniform if the weights sum to ~0).
double two_stage_epdms(const std::vector<TwoStageEntry>& entries, const TwoStageInputs& in);

// The whole second-stage step over scored scenes (spec 2.7, run_pdm_score.py v2.2): EC of every
// (orig, prev) and (now, prev) pair written to both rows, whose scores are then recomputed over all
// five weights (/16); then two_stage_epdms from the rows' scores, planned endpoints and start
// positions. A scene that is invalid, or whose pair partner is, is left out of the score table
// (NAVSIM aborts on a missing EC; we skip, and count it). Stage means: of (orig + prev) / 2 and of
// the two weighted follow-up means, over the entries where each is defined.
struct TwoStageSummary {
  double epdms = std::numeric_limits<double>::quiet_NaN();
  double stage1 = std::numeric_limits<double>::quiet_NaN(), stage2 = std::numeric_limits<double>::quiet_NaN();
  int entries = 0, used = 0, left_out_scenes = 0;
};
TwoStageSummary aggregate_two_stage(std::vector<SceneResult>& results, const std::vector<TwoStageEntry>& entries);

// Means over the valid scenes: the score and every sub-metric of `version` (NaN values, e.g.
// EC without a follow-up plan, are skipped per metric). The one aggregation behind the report,
// validation PDMS and the demo table.
struct ScoreSummary {
  int valid = 0, invalid = 0;
  double score = std::numeric_limits<double>::quiet_NaN();  // 0..1
  std::vector<std::pair<std::string, double>> metrics;      // NC, DAC, DDC, TTC, EP, C (v1) / v2 set
  double scene_cpu_s = 0;
  double metric(const std::string& name) const;             // NaN if absent
};
ScoreSummary summarize(const std::vector<SceneResult>& results, ScorerVersion version);

// Writes the NAVSIM report; `extra` goes into summary.json (agent, data, split, timing...).
void write_navsim_report(const std::string& dir, const std::vector<SceneResult>& results, const RunOptions& opt,
                         const std::map<std::string, std::string>& extra, double wall_s);

// nuScenes: per-case and aggregate values of every implemented convention -> summary.json etc.
void write_nuscenes_report(const std::string& dir, const std::vector<NuscCase>& cases);

// BEV picture of one scored scene (map, agents, simulated footprints, infraction) as PNG.
void draw_scene_png(const std::string& path, const SceneScorer& scorer, const SceneResult& r);

}  // namespace prix::eval
