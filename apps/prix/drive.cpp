// `prix drive`: closed-loop driving in the synthetic world (docs/closed-loop.md). The agent's
// plans move the ego, the traffic answers, the cameras follow; every rollout is scored with
// nuPlan's closed-loop score and Bench2Drive's statistics.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/log.h"
#include "prix/core/run_lock.h"
#include "prix/core/safe_name.h"
#include "prix/data/source_spec.h"
#include "prix/eval/agent.h"
#include "prix/eval/drive_runner.h"
#include "prix/report/drive_report.h"
#include "verb.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;

struct Opts {
  std::string data, split = "test", agent, out, traffic = "reactive";
  double duration_s = 15.0, replan_hz = 2.0;
  int threads = 1, scenes = 0, denoising_steps = 2, replays = 3;
  bool resume = false, hide_hazards = false, no_progress = false;
};

// world:DIR or a bare DIR -> DIR (the closed loop runs the world itself: no other source).
std::string world_dir(const std::string& spec) {
  std::string dir = spec.rfind("world:", 0) == 0 ? spec.substr(6) : spec;
  if (dir.empty() || spec.rfind("navsim:", 0) == 0 || spec.rfind("nuscenes:", 0) == 0)
    throw Error("--data " + spec + ": prix drive needs a synthetic world dataset (world:DIR): it re-simulates the world");
  return dir;
}

// The run's scores and infractions, and its speed, on stdout.
void print_drive_summary(const Opts& o, const std::string& agent, const std::string& data, const eval::DriveOptions& drive,
                         const std::vector<eval::RouteResult>& routes, std::chrono::steady_clock::time_point t0) {
  const auto s = eval::summarize_routes(routes);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int replans = 0;
  for (auto& r : routes) replans += (int)r.plans.size();
  std::printf("%s: %d scenes of %s split %s, %s traffic, %.0f s at %g Hz replanning\n", agent.c_str(), s.routes, data.c_str(),
              o.split.c_str(), o.traffic.c_str(), o.duration_s, o.replan_hz);
  std::printf("  %s %.2f | Driving Score %.2f | success %.1f%% | route completion %.1f%% | efficiency %.1f | comfort %.1f%% | %d failed\n",
              drive.traffic == world::TrafficMode::Reactive ? "CLS-R" : "CLS-NR", s.cls, s.driving_score, s.success_rate,
              s.route_completion, s.efficiency, s.comfort, s.failed);
  std::string inf;
  for (auto& [k, n] : s.infractions) inf += (inf.empty() ? "" : ", ") + k + " " + std::to_string(n);
  std::printf("  infractions: %s\n", inf.empty() ? "none" : inf.c_str());
  std::printf("  %d replans in %.1f s wall (%.1f replans/s) -> %s\n", replans, wall, replans / std::max(wall, 1e-9), o.out.c_str());
}

// How long the world's scenario maps last at the expert's pace: pdm-closed's first off-road at
// --duration-s 30 fell at 19.0-24.2 s on the seed-0 demo's test scenes; 15 s never reaches it.
constexpr double kMappedDurationS = 18.0;

prix::app::Verb v("drive", "closed-loop driving in the synthetic world: CLS (nuPlan) and Driving Score (Bench2Drive)",
                  [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--data", o->data, "a synthetic world dataset: world:DIR (or DIR)")->required();
  sub.add_option("--split", o->split, "split whose scenes are driven")->capture_default_str();
  sub.add_option("--agent", o->agent, std::string("the driver: ") + eval::agent_spec_forms())->required();
  sub.add_option("--out", o->out, "run folder (summary.json, routes.csv, infractions.csv, routes/)")->required();
  sub.add_option("--duration-s", o->duration_s, "seconds driven per scene (nuPlan: 15)")->capture_default_str();
  sub.add_option("--replan-hz", o->replan_hz, "how often the agent plans (NAVSIM: 2; 10 / n Hz)")->capture_default_str();
  sub.add_option("--traffic", o->traffic, "reactive (the world's IDM vehicles react to the ego: CLS-R) | log-replay (CLS-NR)")
      ->capture_default_str();
  sub.add_option("--scenes", o->scenes, "drive only the split's first N scenes (0 = all)")->check(CLI::Range(0, 10000000));
  prix::app::add_threads_option(sub, o->threads, "scenes driven in parallel (default 1)");
  sub.add_option("--denoising-steps", o->denoising_steps, "checkpoint agents with the diffusion head (official 2)")
      ->capture_default_str()->check(CLI::Range(1, 20));
  sub.add_flag("--resume", o->resume, "keep the routes an interrupted run into --out finished (R/routes/), drive the rest");
  sub.add_flag("--hide-hazards", o->hide_hazards,
               "render the cameras without the scenario's hazard (the world keeps it): how much of the driving the "
               "cameras carry (use on a world generated with the same probe, or expect step 0 to differ)");
  sub.add_option("--replays", o->replays,
                 "report.html replays (time slider, cameras) and videos/*.gif of the N worst routes")
      ->capture_default_str()->check(CLI::Range(0, 1000));
  sub.add_flag("--no-progress", o->no_progress, "no progress bar");
  return std::function<int()>([o]() -> int {
    const auto t0 = std::chrono::steady_clock::now();
    eval::DriveMeta meta;
    meta.drive.duration_s = o->duration_s;
    meta.drive.replan_hz = o->replan_hz;
    meta.drive.traffic = world::parse_traffic_mode(o->traffic);
    meta.drive.hide_hazards = o->hide_hazards;
    eval::check_drive_options(meta.drive);
    // The world's episodes carry the roads of their scenario (about 19 s of driving at the
    // expert's pace, docs/closed-loop.md "Limits"): past the map's end a route leaves the road.
    if (o->duration_s > kMappedDurationS)
      log_warn("drive: --duration-s " + std::to_string((int)o->duration_s) + " is longer than the world's maps carry (~" +
               std::to_string((int)kMappedDurationS) + " s of driving): routes that reach the map's end leave the road there");
    const std::string dir = world_dir(o->data);
    const world::WorldConfig cfg = eval::world_config_of_dataset(dir);
    const auto source = data::open_scene_source("world:" + dir);
    std::vector<std::string> tokens = source->tokens(o->split);
    if (tokens.empty()) throw Error(source->name() + ": split '" + o->split + "' has no scenes");
    if (o->scenes > 0 && (size_t)o->scenes < tokens.size()) tokens.resize((size_t)o->scenes);
    if (o->threads == 0) o->threads = 1;
    eval::AgentOptions ao;
    ao.threads = 1;  // one intra-op thread per forward: plans do not depend on --threads
    ao.denoising_steps = o->denoising_steps;
    ao.progress = false;
    const eval::AgentPtr agent = eval::parse_agent(o->agent, ao);
    make_dirs(o->out);
    RunLock lock(o->out);
    eval::DriveRunOptions ro;
    ro.drive = meta.drive;
    ro.threads = o->threads;
    ro.progress = !o->no_progress;
    ro.resume = o->resume;
    ro.routes_dir = join_under(o->out + "/routes", eval::drive_agent_folder(agent->name()), "--agent", "agent folder");
    if (!o->resume && fs::exists(ro.routes_dir) && !fs::is_empty(ro.routes_dir))
      throw FileError(ro.routes_dir, "holds routes of an earlier run: pass --resume to keep them, or another --out");
    meta.data = source->name();
    meta.split = o->split;
    auto routes = eval::drive_split(cfg, tokens, *agent, ro);
    eval::write_drive_outputs(o->out, {{agent->name(), routes}}, meta);
    const auto st = report::report_drive_run(
        o->out, cfg, {{agent->name(), agent.get(), &routes}}, meta.drive, o->replays,
        {{"data", meta.data}, {"split", o->split}, {"agent", agent->name()}, {"traffic", o->traffic},
         {"duration", std::to_string((int)o->duration_s) + " s"}, {"replanning", std::to_string(o->replan_hz).substr(0, 4) + " Hz"}});
    std::printf("report: %s/report.html (%.1f MB, %zu videos in videos/)\n", o->out.c_str(), st.html_bytes / 1e6, st.videos.size());
    print_drive_summary(*o, agent->name(), source->name(), meta.drive, routes, t0);
    return 0;
  });
});
}  // namespace
