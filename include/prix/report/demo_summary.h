// The demo's tables (torch-free): summary.json's open-loop and closed-loop parts from the scored
// results (per agent, per scenario kind, prix-tiny's paired margins) and summary.md from
// summary.json, so what the page says and what the JSON holds cannot disagree.
#pragma once
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "prix/eval/closed_loop.h"
#include "prix/eval/runner.h"

namespace prix::report {

// One agent's PDMS summary (0-100): PDMS, the v1.1 metrics, scenes, invalid.
nlohmann::ordered_json agent_summary(const std::vector<eval::SceneResult>& res);

// summary.json's "agents" (in `order`), "by_kind" (SceneResult::name is the scenario kind) and
// "margins" (`of` - each of `baselines`, paired by scene, with the standard error).
nlohmann::ordered_json open_loop_summary(const std::map<std::string, std::vector<eval::SceneResult>>& scored,
                                         const std::vector<std::string>& order, const std::string& of,
                                         const std::vector<std::string>& baselines);

// summary.json's closed-loop parts: "agents" (the drive summary of each), "margins" (`of` - every
// other agent, CLS and Driving Score, paired by scene) and "by_kind".
nlohmann::ordered_json closed_loop_summary(const std::vector<std::pair<std::string, std::vector<eval::RouteResult>>>& driven,
                                           const std::string& of);

// summary.md from the demo's summary.json (its "agents", "margins", "by_kind", "closed_loop*",
// "scenes", "curation", "seed", "threads", "wall_s", "pictures").
std::string demo_markdown(const nlohmann::ordered_json& summary, const std::vector<std::string>& open_loop_agents,
                          const std::vector<std::string>& margin_baselines);

}  // namespace prix::report
