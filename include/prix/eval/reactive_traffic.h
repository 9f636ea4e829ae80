// Reactive traffic for EPDMS: NAVSIM v2.2's `NavsimIDMTrafficAgents` (`traffic_agents: reactive`)
// re-simulates the frame-0 vehicles as nuPlan IDM agents on the map's lanes and connectors,
// reacting to the simulated ego and to each other; other objects are replayed from the log
// (navsim-scoring spec §2.1, §2.1.1, with its QUIRKs kept). Torch-free.
#pragma once
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "prix/eval/metric_cache.h"
#include "prix/eval/simulation.h"
#include "prix/scene/scene.h"

namespace prix::eval {

// NAVSIM v2.2's reactive-agent configuration (navsim_IDM_traffic_agents.yaml and nuPlan's IDM).
struct IdmParams {
  double target_velocity_mps = 10.0;   // fallback target when a segment has no speed limit
  double min_gap_m = 1.0;               // min_gap_to_lead_agent
  double headway_s = 1.5;
  double accel_max = 1.0;
  double decel_max = 2.0;
  double exponent = 4.0;                // nuPlan IDMPolicy's acceleration exponent
  double radius_m = 100.0;              // agents farther than this from the ego leave for good
  double snap_distance_m = 3.0;         // a vehicle farther than this from its lane's baseline is not an agent
  double parked_speed_mps = 0.1;        // slower vehicles off every lane stay as logged
  double dt_s = 0.1;
};

// The map layers the IDM agents read, prepared once per scene.
class IdmMap {
 public:
  explicit IdmMap(const scene::Map& map);
  ~IdmMap();
  IdmMap(const IdmMap&) = delete;
  IdmMap& operator=(const IdmMap&) = delete;
  struct Segment {
    std::string id;
    const geom::Polyline* baseline = nullptr;
    std::optional<double> speed_limit_mps;
  };
  // Lanes whose polygon strictly contains the point; else connectors of an intersection that
  // strictly contains it (nuPlan's starting-segment rule); empty if neither.
  std::vector<const Segment*> starting_candidates(const geom::Vec2& p) const;
  bool in_lane_or_intersection(const geom::Vec2& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The 41 traffic frames of one scoring call. `gt` holds the scene's 10 Hz ground truth
// (gt_traffic_frames, steps 0..40): frame 0 seeds the agents, its non-vehicle objects of every
// step are replayed. `ego` are the simulated ego states (rear axle) that drive the reaction;
// step t reacts to ego state t - 1 (nuPlan's one step of lag).
TrafficFrames idm_traffic(const IdmMap& map, const TrafficFrames& gt, const States& ego, const IdmParams& p = {});

// The scoring observation of reactive traffic: occupancy maps from the frames (unique objects =
// first appearance, no collided-track ignore list) plus the red-light polygons of `base`.
Observation reactive_observation(const TrafficFrames& frames, const Observation& base);

}  // namespace prix::eval
