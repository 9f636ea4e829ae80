// The closed-loop report of `prix drive` and the demo (docs/closed-loop.md): R/report.html, one
// self-contained page with the summary per agent, a sortable table of every route, and for the
// replayed routes a time slider over the rollout (BEV with the driven track, the other agents,
// each step's plan and the infractions, and the camera images the agent saw at that step); and
// R/videos/<agent>_<token>.gif, an animated BEV + camera view of each replayed route (giflib).
// Torch-free.
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "prix/eval/closed_loop.h"

namespace prix::report {

struct DriveReplay {
  std::string agent;
  eval::RouteResult route;  // driven with keep_frames (its PlanStep cameras are shown)
  scene::Map map;           // the scene's map (global), what the BEV draws
};

struct DriveReportInput {
  std::string title = "prix drive";
  std::vector<std::pair<std::string, std::string>> meta;                          // shown under the title
  std::vector<std::pair<std::string, const std::vector<eval::RouteResult>*>> agents;  // every route, per agent
  std::vector<DriveReplay> replays;
};

struct DriveReportStats {
  size_t html_bytes = 0;
  std::vector<std::string> videos;  // relative paths
};

// Writes dir/report.html and dir/videos/*.gif (temp file + rename each).
DriveReportStats write_drive_report(const std::string& dir, const DriveReportInput& in);

// One agent's run for report_drive_run: its name, the agent (to drive the replays again) and its routes.
struct DrivenAgent {
  std::string name;
  eval::Agent* agent = nullptr;
  const std::vector<eval::RouteResult>* routes = nullptr;
};
// Drives the `replays` worst routes of each agent again with `opt` plus keep_frames (the same
// drive gives the same rollout), rebuilds each scene's map, and writes the report.
DriveReportStats report_drive_run(const std::string& dir, const world::WorldConfig& cfg, const std::vector<DrivenAgent>& agents,
                                  const eval::DriveOptions& opt, int replays,
                                  std::vector<std::pair<std::string, std::string>> meta, const std::string& title = "prix drive");

// The routes to replay: the `n` lowest (CLS, then Driving Score, then token) of each agent.
std::vector<size_t> worst_routes(const std::vector<eval::RouteResult>& routes, int n);

// An animated GIF of a replayed route (every `stride`-th step): bytes of the file.
std::string route_gif(const DriveReplay& r, int stride = 2, int width = 480);

}  // namespace prix::report
