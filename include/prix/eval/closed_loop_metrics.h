// Scores of one closed-loop rollout, each faithful to its source (docs/closed-loop-metrics-spec.md
// says where every rule and constant comes from): nuPlan's closed-loop score (CLS-R / CLS-NR by
// traffic mode: four multipliers times the 5/5/4/2 weighted mean of progress, time to collision,
// speed-limit compliance and comfort) and Bench2Drive's statistics (route completion times one
// penalty per infraction, success, efficiency, comfortness). Torch-free.
#pragma once
#include <string>
#include <vector>

#include "prix/eval/simulation.h"
#include "prix/geom/types.h"
#include "prix/scene/scene.h"

namespace prix::eval {

// What the closed loop recorded, one entry per 10 Hz step 0..N (global frame).
struct RolloutTrace {
  States ego;                                             // the driven ego (tracker states)
  std::vector<std::vector<scene::Agent>> agents;          // every other object at each step
  std::vector<std::vector<scene::TrafficLight>> lights;   // light states at each step
  std::vector<geom::Pose2> expert;                        // the expert's rear axle at each step
  // The step the agent's plan in force at each step was made at (for infraction records).
  std::vector<int> plan_step;
};

// One infraction: what happened, when (step, seconds), where (ego rear axle), and with what.
struct Infraction {
  std::string kind;    // collision_vehicle | collision_pedestrian | collision_bicycle | collision_static |
                       // red_light | off_road | wrong_way | route_deviation | blocked | agent_failure
  int step = 0;
  double t_s = 0;
  geom::Vec2 position;
  std::string object;  // track token, connector id, ...
  bool at_fault = true;   // collisions: nuPlan's at-fault rule
  int plan_step = -1;     // the step whose plan the ego was following
};

struct NuplanScores {
  double no_at_fault_collisions = 1, drivable_area_compliance = 1, driving_direction_compliance = 1, making_progress = 1;
  double progress = 1, time_to_collision = 1, speed_limit = 1, comfort = 1;
  double ego_progress_m = 0, expert_progress_m = 0;
  double min_ttc_s = 1e9;
  double score = 1;  // product of the multipliers x (5 progress + 5 TTC + 4 speed + 2 comfort) / 16, 0..1
};

struct Bench2DriveScores {
  double route_completion = 0;  // 0..1 of the route (the expert's driven distance over the duration)
  double penalty = 1;           // product of the infraction factors
  double driving_score = 0;     // route_completion x penalty, 0..1
  bool success = false;         // completed (>= 99 %) without an infraction
  double efficiency = -1;       // ego speed over the surrounding vehicles' mean speed, % (-1: no sample)
  double comfort = 1;           // share of 2 s windows inside nuPlan's comfort bounds
  int route_end_step = -1;      // the step the route ended at (deviation), -1 = ran to the end
};

struct ClosedLoopScores {
  NuplanScores nuplan;
  Bench2DriveScores b2d;
  std::vector<Infraction> infractions;
};

// Scores a rollout on `map` (global) along the route (its centreline and roadblock ids).
ClosedLoopScores score_rollout(const RolloutTrace& trace, const scene::Map& map, const geom::Polyline& route,
                               const std::vector<std::string>& route_roadblock_ids);

// Bench2Drive's penalty factor of an infraction kind (1 for kinds that carry none).
double b2d_penalty(const std::string& kind);

}  // namespace prix::eval
