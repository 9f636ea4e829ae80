// PDM-Closed, the reference planner whose progress normalises EP (navsim-scoring spec §1.2.1):
// route correction, starting lane, Dijkstra centreline, 3 paths x 5 IDM policies, forecast
// observation, LQR simulation and PDM scoring of the 15 proposals. Run once per scene. Torch-free.
#pragma once
#include <string>
#include <vector>

#include "prix/eval/metric_cache.h"

namespace prix::eval {

// PDM-Closed's constants (NAVSIM's pdm_closed_planner config and PDM's IDM policy).
struct PdmClosedParams {
  std::vector<double> lateral_offsets_m{0.0, -1.0, 1.0};          // centreline, right, left
  std::vector<double> target_fractions{0.2, 0.4, 0.6, 0.8, 1.0};  // of the starting lane's speed limit
  double default_speed_limit_mps = 15.0;  // a starting lane without a limit
  int proposal_steps = 40;                // 4 s of 0.1 s: what the proposals are scored on
  int trajectory_steps = 50;              // 5 s: the chosen proposal's trajectory
  size_t search_depth_roadblocks = 30;    // Dijkstra goal: this many route blocks ahead
  // IDM policy of the proposals.
  double idm_min_gap_m = 1.0, idm_headway_s = 1.5, idm_accel_max = 1.5, idm_decel_max = 3.0, idm_exponent = 10.0;
};
const PdmClosedParams& pdm_closed_params();

struct PdmClosedResult {
  std::vector<std::string> corrected_route_roadblock_ids;
  std::vector<std::string> route_lane_ids;   // interior lanes of the corrected route, in order
  std::vector<geom::Pose2> centerline;       // discrete centreline (baseline vertices)
  std::string starting_lane_id;
  double speed_limit_mps = 15.0;
  int chosen_proposal = 0;
  std::vector<TimedPose> trajectory;          // 51 states at t0 + k * 0.1 s
};

// Corrected route (route_roadblock_correction), deduplicated, order kept.
std::vector<std::string> correct_route(const scene::Scene& scene);

PdmClosedResult run_pdm_closed(const scene::Scene& scene, const DrivableMap& drivable, ScorerVersion version);

}  // namespace prix::eval
