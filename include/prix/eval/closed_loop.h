// Closed-loop driving (`prix drive`): the agent's plans move the ego, the world answers, the
// cameras follow. Each scene of a world split starts from exactly that scene's state and runs for
// `duration_s` at 10 Hz; every 1 / replan_hz seconds the agent gets what it gets in open loop,
// built from the world's current state (WorldRollout::observe), and the ego follows its latest
// plan with the LQR tracker and kinematic bicycle the scorer uses (simulation.h). The rollout is
// then scored by closed_loop_metrics.h. Torch-free: a model agent comes through eval/agent.h.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "prix/eval/agent.h"
#include "prix/eval/closed_loop_metrics.h"
#include "prix/world/closed_loop.h"

namespace prix::eval {

struct DriveOptions {
  double duration_s = 15.0;  // nuPlan's closed-loop scenario length
  double replan_hz = 2.0;    // NAVSIM's rate; 10 / replan_hz must be a whole number of steps
  world::TrafficMode traffic = world::TrafficMode::Reactive;
  bool hide_hazards = false;  // cameras without the scenario's hazard (the closed-loop hazard probe)
  bool keep_frames = false;   // keep each replan's camera images (replays of the worst routes)
};
// Throws prix::Error for a duration outside (0, 60] s or a rate that is not 10 / n Hz.
void check_drive_options(const DriveOptions& o);

// One replan: when, what the agent planned (ego frame), and for replays the cameras it saw.
struct PlanStep {
  int step = 0;
  Plan plan;
  std::vector<scene::Camera> cameras;  // only with keep_frames
};

struct RouteResult {
  std::string token, scenario, weather;
  bool failed = false;      // the agent threw, returned NaN or the wrong pose count: scored 0
  std::string failure;      // its reason (routes.csv)
  int failure_step = -1;
  ClosedLoopScores scores;  // zeroed for a failed route
  RolloutTrace trace;       // ego, agents and lights of every step
  std::vector<PlanStep> plans;
  int steps = 0;            // 10 Hz steps driven
  double seconds = 0;       // wall time of the rollout (not in any output that must be reproducible)
  double cls() const;       // nuPlan's scenario score, 0..100 (0 for a failure)
  double driving_score() const;  // Bench2Drive DS, 0..100
};

// Drives one scene of a world dataset (its manifest's config; the token is the scene's seed).
RouteResult drive_route(const world::WorldConfig& cfg, const std::string& token, Agent& agent, const DriveOptions& opt);

// Per-agent means over routes (failures count as 0), the summary.json block of one agent.
struct DriveSummary {
  int routes = 0, failed = 0;
  double cls = 0, driving_score = 0, success_rate = 0, efficiency = 0, comfort = 0, route_completion = 0;
  int efficiency_routes = 0;
  std::map<std::string, int> infractions;  // kind -> count
};
DriveSummary summarize_routes(const std::vector<RouteResult>& routes);

}  // namespace prix::eval
