// The HTML report of a scored run: one self-contained `report.html` plus `report_files/` (camera
// images), written by `prix eval --out DIR` and `prix demo`. The page needs no server and no
// network (it works from file:// and when the folder is copied elsewhere): the scene data are
// embedded as JSON and rendered by plain JS/CSS compiled into the binary (src/report/assets/).
//
// What the page holds: the summary (mean score and every sub-score per agent, metric, scorer
// version, dataset, split, seed, prix version, date), a sortable, filterable, virtualised per-scene
// table with the first failing reason in words, a scene view (camera images with the plans and the
// expert projected, a BEV of map, agents and their futures, every agent's plan, PDM-Closed and the
// failure), score histograms, a per-scenario-kind table and, for the demo, training curves.
// Only the worst N scenes and a seeded sample carry pictures, so a 12,000-scene split stays a
// page of a few MB (docs/eval.md). Torch-free.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "prix/eval/runner.h"

namespace prix::report {

// One agent's results, index-aligned with every other agent's (scene i is the same scene).
struct AgentRun {
  std::string name;
  const std::vector<eval::SceneResult>* results = nullptr;
  // Optional: the agent's planned poses for a picture scene (ego frame, 0.5 s). Without it (or
  // when it throws) the plan shown is the simulated trajectory sampled at 0.5 s.
  eval::AgentFn plan;
};

struct SceneInfo {
  std::string kind;     // scenario kind ("" -> SceneResult::name)
  std::string weather;  // "" when the source has none
};

struct ChartSeries {
  std::string name;
  std::vector<std::pair<double, double>> points;  // (x, y); non-finite y are dropped
};
struct Chart {
  std::string title, x_label, y_label;
  bool log_y = false;
  std::vector<ChartSeries> series;
};

struct ReportOptions {
  int worst_images = 25;   // picture scenes: the N lowest first-agent scores (invalid ones first)...
  int sample_images = 25;  // ...plus a seeded sample of the others
  uint64_t seed = 0;       // sample seed
  int jpeg_quality = 82;
  int max_image_width = 480;  // camera images are downscaled to at most this width
};

struct ReportInput {
  std::string title;                                        // page heading, e.g. "prix eval"
  eval::ScorerVersion version = eval::ScorerVersion::V1_1;
  std::vector<std::pair<std::string, std::string>> meta;    // shown in order: dataset, split, seed...
  std::vector<AgentRun> agents;                             // the first one picks the worst scenes
  std::vector<SceneInfo> scenes;                            // per index (may be empty)
  // Scene i with its camera images, for picture scenes. May be empty or throw: the BEV then
  // comes from what the results hold and the camera panel says why there are no images.
  std::function<scene::Scene(size_t)> load_scene;
  std::vector<Chart> charts;                                // demo: losses, validation PDMS
};

struct ReportStats {
  size_t html_bytes = 0;
  size_t scenes = 0;
  size_t picture_scenes = 0;
  size_t images = 0;       // camera JPEGs written
  std::vector<std::string> warnings;  // picture scenes that could not be drawn, with the reason
};

// Writes DIR/report.html and DIR/report_files/ (replacing an earlier report's files).
// Throws prix::Error for inconsistent input (agents with different scene counts).
ReportStats write_html_report(const std::string& dir, const ReportInput& in, const ReportOptions& opt = {});

// ---- pieces the page is made of (tested on their own) ----

// One failed sub-score of a scene: metric name, 10 Hz step (-1 when the scorer keeps none) and
// the reason in words ("at-fault collision with vehicle veh_7 at 2.3 s").
struct Failure {
  std::string metric;
  int step = -1;
  std::string text;
};
// Failed sub-scores in time order (unknown steps last, then metric order). Multipliers fail below
// 1, weighted sub-scores at 0. `scorer` (optional) names object types and recovers the TTC value;
// `simulated` is the scored trajectory's 41 states.
std::vector<Failure> failures(const eval::MetricRow& row, eval::ScorerVersion version, const eval::SceneScorer* scorer,
                              const eval::States* simulated);

// Sub-score names and values: eval::metric_names / eval::metric_value (scorer.h).
using eval::metric_names;
using eval::metric_value;

// JSON text made safe to sit inside <script type="application/json">: every '<', '>', '&' and
// U+2028 / U+2029 becomes its \uXXXX escape (the same value to JSON.parse), so no string in the
// data ("</script>", "<!--<script>") can end or re-mode the script element.
std::string json_for_script(const std::string& dumped);

// Training curves of a run folder (metrics.csv: losses against step; validation.csv: PDMS and
// sub-scores against epoch, 0-100). Missing files give no chart.
std::vector<Chart> training_charts(const std::string& run_dir, const std::string& run_name);

// "0.1.0 (git abc1234)": the version `prix --version` prints and the source revision.
std::string prix_version();

}  // namespace prix::report
