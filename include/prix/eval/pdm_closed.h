// PDM-Closed, the reference planner whose progress normalises EP (navsim-scoring spec §1.2.1):
// route correction, starting lane, Dijkstra centreline, 3 paths x 5 IDM policies, forecast
// observation, LQR simulation and PDM scoring of the 15 proposals. Run once per scene. Torch-free.
#pragma once
#include <string>
#include <vector>

#include "prix/eval/metric_cache.h"

namespace prix::eval {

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
