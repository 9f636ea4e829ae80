// NAVSIM's metric cache rebuilt from a Scene (navsim-scoring spec §1.2, §2.1): the 10 Hz ground-
// truth observation, the drivable-area map, the PDM-Closed centreline and trajectory, the route
// lanes. Geometry lives in GEOS objects owned by the cache; a cache is read-only once built and
// may be shared by threads (each thread uses its own GEOS context). Torch-free.
#pragma once
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "prix/geom/geos.h"
#include "prix/eval/simulation.h"
#include "prix/scene/scene.h"

namespace prix::eval {

enum class MapLayer { Roadblock, Lane, LaneConnector, Intersection, Carpark };
const char* map_layer_name(MapLayer l);

struct MapPolygon {
  std::string id;
  MapLayer layer = MapLayer::Roadblock;
  std::vector<geom::Vec2> ring;
  geos::Geom geom;
  geos::Prepared prepared;
  geos::BBox bbox;
  // shapely `contains` of a point: strict interior.
  bool contains(double x, double y) const;
};

// PDM-Closed's drivable-area map (PDMDrivableMap), in insertion order.
struct DrivableMap {
  std::vector<MapPolygon> polygons;
  bool in_layer(double x, double y, MapLayer layer) const;
};

// One object polygon of one observation step.
struct ObsObject {
  std::string token;
  scene::AgentType type = scene::AgentType::Vehicle;
  bool red_light = false;
  std::vector<geom::Vec2> ring;  // FL, RL, RR, FR
  geos::Geom geom;
  geos::BBox bbox;
  geom::Vec2 centroid;
};

// What collision typing reads from the first-seen instance of a track.
struct UniqueObject {
  scene::AgentType type = scene::AgentType::Vehicle;
  bool is_agent = true;
  double speed = 0;    // |v| of the first-seen instance
  double heading = 0;  // box heading of the first-seen instance
};

struct Observation {
  std::vector<std::vector<ObsObject>> maps;  // occupancy maps
  std::vector<int> step_to_map;               // scorer step -> map index
  std::unordered_map<std::string, UniqueObject> unique;
  std::vector<std::string> collided_track_ids;
  const std::vector<ObsObject>& at(int step) const;
  int num_steps() const { return static_cast<int>(step_to_map.size()); }
};

// A lane baseline as nuPlan's discrete path: heading to the next vertex, the last vertex copies
// the previous one's (PDM-Closed's centreline, the reactive agents' paths).
std::vector<geom::Pose2> discrete_path(const geom::Polyline& baseline);

// PDMPath: discrete (x, y, heading) path with cumulative vertex distance as progress.
struct PdmPath {
  std::vector<geom::Pose2> states;  // headings numpy-unwrapped
  std::vector<double> progress;
  geos::Geom line;
  double length() const { return progress.empty() ? 0.0 : progress.back(); }
  void build(const std::vector<geom::Pose2>& discrete);
  geom::Pose2 interpolate(double s) const;  // clipped to [1e-5, length], heading normalised
  double project(double x, double y) const { return geos::project(line.get(), x, y); }
  double distance(double x, double y) const;
};

// Ego box corners FL, RL, RR, FR and centre from a rear-axle pose (spec §0.1).
struct EgoCoords {
  geom::Vec2 c[5];  // 0 FL, 1 RL, 2 RR, 3 FR, 4 centre
};
EgoCoords ego_coords(double x, double y, double heading);
// Box corners around a centre pose (nuPlan OrientedBox.all_corners order FL, RL, RR, FR).
std::vector<geom::Vec2> box_corners(const geom::Pose2& center, double length, double width);

struct MetricCache {
  std::string token;
  scene::EgoState ego;
  SimState initial;
  std::vector<TimedPose> pdm_closed;            // 51 states at t0 + k*0.1 s
  Observation observation;                       // v1: 51 steps; v2: 41 steps (+ red lights)
  PdmPath centerline;
  std::vector<std::string> route_lane_ids;       // corrected route
  std::vector<std::string> corrected_route_roadblock_ids;
  DrivableMap drivable;
  // v2 additions
  std::vector<TimedPose> human_knots;            // logged future (global), empty if none
  std::vector<SimState> past_states;             // interpolated past ego states (HC), empty if none
  bool synthetic = false;
  double start_time_s = 0;
  // PDM-Closed internals kept for the report
  double pdm_closed_speed_limit = 0;
};

enum class ScorerVersion { V1_1, V2_2 };

// Builds the whole cache from a Scene (runs PDM-Closed). Throws prix::Error naming the scene.
std::shared_ptr<MetricCache> build_metric_cache(const scene::Scene& scene, ScorerVersion version);

// Drivable map within the ±100 m square around the ego centre (spec §1.2 item 6).
void build_drivable_map(const scene::Scene& scene, const geom::Vec2& ego_center, DrivableMap& out);
// One object of one 10 Hz traffic frame (global box centre pose; global velocity).
struct TrafficObject {
  std::string token;
  scene::AgentType type = scene::AgentType::Vehicle;
  geom::Pose2 center;
  double length = 0, width = 0;
  double vx = 0, vy = 0;
};
using TrafficFrames = std::vector<std::vector<TrafficObject>>;  // [step][object]

// The scene's ground-truth objects at 10 Hz, steps 0..num_steps-1 (2 Hz frames interpolated as
// MetricCacheProcessor does, with its single-frame QUIRK).
TrafficFrames gt_traffic_frames(const scene::Scene& scene, int num_steps);
// Occupancy maps per step and the unique objects (first appearance decides type and speed).
Observation observation_from_frames(const TrafficFrames& frames);
// 10 Hz ground-truth observation from the scene's agent frames (steps 0..num_steps-1).
Observation build_gt_observation(const scene::Scene& scene, int num_steps);

}  // namespace prix::eval
