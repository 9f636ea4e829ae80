// `prix drive` machinery: a split driven route by route on threads (resumable: each finished
// route is one file), and the run folder it writes (docs/closed-loop.md):
//
//   R/summary.json              per agent: cls, driving_score, success_rate, efficiency, comfort,
//                               route_completion, infraction counts per kind, scene count
//   R/routes.csv                a row per scene (scores, first infraction, failure reason)
//   R/infractions.csv           every infraction: time, position, object, the plan in force
//   R/routes/<agent>/<token>.json  one finished route (what --resume reads back)
//
// The same routes give the same bytes of routes.csv and the same summary scores whatever the
// thread count. Torch-free.
#pragma once
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "prix/eval/closed_loop.h"

namespace prix::eval {

struct DriveRunOptions {
  DriveOptions drive;
  int threads = 1;
  bool progress = true;
  // Folder of finished routes (R/routes/<agent>): a route found there is read back instead of
  // driven again (--resume); every route driven is written there as it finishes.
  std::string routes_dir;
  bool resume = false;
};

// Drives every token (in order) with `agent`; results in token order.
std::vector<RouteResult> drive_split(const world::WorldConfig& cfg, const std::vector<std::string>& tokens, Agent& agent,
                                     const DriveRunOptions& o);

// One route as JSON (scores, infractions, the ego track and the plans) and back (what resume
// needs: the scores and infractions exactly, doubles round-trip).
std::string route_to_json(const RouteResult& r);
RouteResult route_from_json(const std::string& text, const std::string& source);

// A world dataset's generation config, from its manifest.json (drive needs the world itself).
world::WorldConfig world_config_of_dataset(const std::string& dir);

// The folder name of an agent's routes (R/routes/<folder>): its name with every character
// outside [A-Za-z0-9._-] as '_' and no leading dot ("checkpoint final.safetensors" ->
// "checkpoint_final.safetensors"), so no agent name becomes a path.
std::string drive_agent_folder(const std::string& agent_name);

// The run folder's files for one or more agents (name -> routes, in the split's token order).
struct DriveMeta {
  std::string data, split;
  DriveOptions drive;
};
void write_drive_outputs(const std::string& dir, const std::vector<std::pair<std::string, std::vector<RouteResult>>>& agents,
                         const DriveMeta& meta);
// The summary.json block of one agent (also the demo's "closed_loop" entries).
nlohmann::ordered_json drive_summary_json(const DriveSummary& s);

}  // namespace prix::eval
