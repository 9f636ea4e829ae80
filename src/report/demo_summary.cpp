#include "prix/report/demo_summary.h"

#include <cstdio>

#include "prix/eval/paired_margin.h"
#include "prix/eval/drive_runner.h"
#include "prix/eval/runner.h"

namespace prix::report {

nlohmann::ordered_json agent_summary(const std::vector<eval::SceneResult>& res) {
  const auto sum = eval::summarize(res, eval::ScorerVersion::V1_1);
  nlohmann::ordered_json j;
  j["PDMS"] = 100.0 * (sum.valid ? sum.score : 0.0);
  for (auto& [k, v] : sum.metrics) j[k] = 100.0 * (sum.valid ? v : 0.0);
  j["scenes"] = sum.valid;
  j["invalid"] = sum.invalid;
  return j;
}

nlohmann::ordered_json open_loop_summary(const std::map<std::string, std::vector<eval::SceneResult>>& scored,
                                         const std::vector<std::string>& order, const std::string& of,
                                         const std::vector<std::string>& baselines) {
  nlohmann::ordered_json j;
  j["agents"] = nlohmann::ordered_json::object();
  for (auto& a : order) j["agents"][a] = agent_summary(scored.at(a));
  // Per scenario kind: where the cameras help.
  std::map<std::string, std::map<std::string, std::vector<eval::SceneResult>>> by_kind;  // kind -> agent -> results
  for (auto& [agent, res] : scored)
    for (auto& r : res) by_kind[r.name][agent].push_back(r);
  for (auto& [kind, per_agent] : by_kind)
    for (auto& [agent, res] : per_agent) j["by_kind"][kind][agent] = agent_summary(res);
  // The margins the benchmark is about, with their paired standard errors (how far a rerun on
  // another test split of the same size could move them).
  for (const auto& other : baselines) {
    const auto m = eval::paired_margin(scored.at(of), scored.at(other));
    j["margins"][of + " - " + other] = {{"PDMS", 100.0 * m.mean}, {"se", 100.0 * m.se}, {"scenes", m.scenes}};
  }
  return j;
}

nlohmann::ordered_json closed_loop_summary(const std::vector<std::pair<std::string, std::vector<eval::RouteResult>>>& driven,
                                           const std::string& of) {
  nlohmann::ordered_json j;
  std::map<std::string, const std::vector<eval::RouteResult>*> by;
  for (auto& [a, routes] : driven) {
    by[a] = &routes;
    j["agents"][a] = eval::drive_summary_json(eval::summarize_routes(routes));
  }
  auto margin = [](const std::vector<eval::RouteResult>& x, const std::vector<eval::RouteResult>& y, bool cls) {
    std::vector<double> d;
    for (size_t i = 0; i < x.size() && i < y.size(); ++i)
      d.push_back(cls ? x[i].cls() - y[i].cls() : x[i].driving_score() - y[i].driving_score());
    return eval::paired_margin_of_differences(d);
  };
  for (auto& [a, routes] : driven) {
    if (a == of) continue;
    const auto c = margin(*by.at(of), routes, true), d = margin(*by.at(of), routes, false);
    j["margins"][of + " - " + a] = {{"cls", c.mean}, {"cls_se", c.se}, {"driving_score", d.mean}, {"driving_score_se", d.se},
                                    {"scenes", c.scenes}};
  }
  std::map<std::string, std::map<std::string, std::vector<eval::RouteResult>>> kinds;
  for (auto& [a, routes] : driven)
    for (auto& r : routes) kinds[r.scenario][a].push_back(r);
  for (auto& [kind, per] : kinds)
    for (auto& [a, routes] : per) {
      const auto s = eval::summarize_routes(routes);
      j["by_kind"][kind][a] = {{"cls", s.cls}, {"driving_score", s.driving_score}, {"scenes", s.routes}};
    }
  return j;
}

namespace {
std::string open_loop_markdown(const nlohmann::ordered_json& summary, const std::vector<std::string>& agents,
                               const std::vector<std::string>& baselines) {
  const int scenes = summary["scenes"]["total"].get<int>(), test = summary["scenes"]["test"].get<int>();
  const bool curated = summary.contains("curation");
  std::string md = "# prix demo\n\nSynthetic world, " + std::to_string(scenes) + " scenes (seed " +
                   std::to_string(summary["seed"].get<uint64_t>()) + "), PDMS (NAVSIM v1.1 rules) on the " + std::to_string(test) +
                   "-scene test split, 0-100.\n\n" +
                   (curated ? "Curated as NAVSIM curates its splits: of " + std::to_string(summary["curation"]["candidates"].get<int>()) +
                                  " generated scenes, the " + std::to_string(summary["curation"]["kept"].get<int>()) +
                                  " that constant velocity fails (PDMS < 0.8) and the expert passes (PDMS >= 0.8) are kept.\n\n"
                            : std::string("Not curated (--no-curate): every generated scene.\n\n")) +
                   "| agent | PDMS | NC | DAC | DDC | TTC | EP | C |\n|---|---|---|---|---|---|---|---|\n";
  char buf[256];
  for (auto& [name, j] : summary["agents"].items()) {
    std::snprintf(buf, sizeof buf, "| %s | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f |\n", name.c_str(), j["PDMS"].get<double>(),
                  j["NC"].get<double>(), j["DAC"].get<double>(), j["DDC"].get<double>(), j["TTC"].get<double>(), j["EP"].get<double>(),
                  j["C"].get<double>());
    md += buf;
  }
  md += "\nprix-tiny's margin (mean of the per-scene differences ± its paired standard error):";
  for (size_t i = 0; i < baselines.size(); ++i) {
    const auto& j = summary["margins"]["prix-tiny - " + baselines[i]];
    std::snprintf(buf, sizeof buf, " over %s %+.1f ± %.1f PDMS%s", baselines[i].c_str(), j["PDMS"].get<double>(), j["se"].get<double>(),
                  i + 1 < baselines.size() ? ";" : ".\n");
    md += buf;
  }
  md += "\n### PDMS per scenario kind\n\n| kind | scenes |";
  for (auto& a : agents) md += " " + a + " |";
  md += "\n|---|---|";
  for (size_t i = 0; i < agents.size(); ++i) md += "---|";
  md += "\n";
  for (auto& [kind, j] : summary["by_kind"].items()) {
    md += "| " + kind + " | " + std::to_string(j["prix-tiny"]["scenes"].get<int>()) + " |";
    for (auto& a : agents) {
      std::snprintf(buf, sizeof buf, " %.1f |", j[a]["PDMS"].get<double>());
      md += buf;
    }
    md += "\n";
  }
  return md;
}

// The closed-loop table of summary.md.
std::string closed_loop_markdown(const nlohmann::ordered_json& summary) {
  std::string md = "\n### Closed loop (15 s per scene at 2 Hz replanning, reactive traffic; docs/closed-loop.md)\n\n"
                   "| agent | CLS-R | Driving Score | success % | route completion % | comfort % | collisions | red lights | off road |\n"
                   "|---|---|---|---|---|---|---|---|---|\n";
  char buf[512];
  for (auto& [a, j] : summary["closed_loop"].items()) {
    auto inf = [&](const char* k) { return j["infractions"].contains(k) ? j["infractions"][k].get<int>() : 0; };
    const int coll = inf("collision_vehicle") + inf("collision_pedestrian") + inf("collision_bicycle") + inf("collision_static");
    std::snprintf(buf, sizeof buf, "| %s | %.1f | %.1f | %.1f | %.1f | %.1f | %d | %d | %d |\n", a.c_str(), j["cls"].get<double>(),
                  j["driving_score"].get<double>(), j["success_rate"].get<double>(), j["route_completion"].get<double>(),
                  j["comfort"].get<double>(), coll, inf("red_light"), inf("off_road"));
    md += buf;
  }
  md += "\nReplays (time slider, cameras) of each agent's worst routes: `drive/report.html`; videos in `drive/videos/`; "
        "every route in `drive/routes.csv`.\n";
  md += "\nprix-tiny's closed-loop margin (paired by scene, ± standard error):";
  for (auto& [k, m] : summary["closed_loop_margins"].items()) {
    std::snprintf(buf, sizeof buf, " %s: CLS %+.1f ± %.1f, DS %+.1f ± %.1f;", k.substr(std::string("prix-tiny - ").size()).c_str(),
                  m["cls"].get<double>(), m["cls_se"].get<double>(), m["driving_score"].get<double>(),
                  m["driving_score_se"].get<double>());
    md += buf;
  }
  md += "\n\n| kind | scenes | prix-tiny CLS / DS | ego-status-mlp CLS / DS | constant-velocity CLS / DS | pdm-closed CLS / DS |\n"
        "|---|---|---|---|---|---|\n";
  for (auto& [kind, per] : summary["closed_loop_by_kind"].items()) {
    md += "| " + kind + " | " + std::to_string(per.begin().value()["scenes"].get<int>()) + " |";
    for (const char* a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "pdm-closed"}) {
      if (!per.contains(a)) {
        md += " - |";
        continue;
      }
      std::snprintf(buf, sizeof buf, " %.1f / %.1f |", per[a]["cls"].get<double>(), per[a]["driving_score"].get<double>());
      md += buf;
    }
    md += "\n";
  }
  return md;
}
}  // namespace

std::string demo_markdown(const nlohmann::ordered_json& summary, const std::vector<std::string>& open_loop_agents,
                          const std::vector<std::string>& margin_baselines) {
  std::string md = open_loop_markdown(summary, open_loop_agents, margin_baselines);
  md += closed_loop_markdown(summary);
  char buf[128];
  std::snprintf(buf, sizeof buf, "\nWall time %.0f s on %d threads.\n\n", summary["wall_s"].get<double>(), summary["threads"].get<int>());
  md += buf;
  md += "## Training\n\n![prix-tiny losses](runs/prix-tiny/loss_curves.png)\n\n![ego-status MLP losses](runs/ego-status-mlp/loss_curves.png)\n\n";
  md += "## Planned (yellow: prix-tiny, magenta: ego-status MLP) vs expert (green)\n\n";
  for (auto& p : summary["pictures"]) md += "![](" + p.get<std::string>() + ")\n\n";
  md += "Per-agent reports (scenes.csv with the reason of every zero, worst scenes): `eval/<agent>/`.\n";
  return md;
}

}  // namespace prix::report
