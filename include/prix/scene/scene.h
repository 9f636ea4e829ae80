// The Scene: one planning moment with everything NAVSIM's scene + metric cache carry, whatever
// its source (synthetic world, NAVSIM/OpenScene, nuScenes, golden scoring cases). Torch-free.
//
// Frames and units: global map frame in metres / radians (heading CCW from +x); the ego pose is
// the REAR-AXLE pose; ego velocity/acceleration are in the EGO frame (x forward, y left); agent
// velocities are GLOBAL. Times are seconds relative to the current frame unless named *_us.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "prix/geom/types.h"
#include "prix/geom/vehicle.h"

namespace prix::scene {

// The ego vehicle's dimensions as named constants (derived from geom::kPacifica, the one
// vehicle description).
struct EgoVehicle {
  static constexpr double kWidth = geom::kPacifica.width_m;                  // 2.297
  static constexpr double kFrontLength = geom::kPacifica.front_length_m;     // rear axle -> front bumper
  static constexpr double kRearLength = geom::kPacifica.rear_length_m;       // rear axle -> rear bumper
  static constexpr double kLength = geom::kPacifica.length_m();              // 5.176
  static constexpr double kHalfLength = geom::kPacifica.half_length_m();     // 2.588
  static constexpr double kHalfWidth = geom::kPacifica.half_width_m();       // 1.1485
  static constexpr double kRearAxleToCenter = geom::kPacifica.rear_axle_to_center_m();  // 1.461
  static constexpr double kWheelBase = geom::kPacifica.wheel_base_m;
  static constexpr double kHeight = geom::kPacifica.height_m;
};

// Driving command, in NAVSIM's one-hot index order (left, straight, right, unknown).
enum class DrivingCommand { Left = 0, Straight = 1, Right = 2, Unknown = 3 };

// NAVSIM tracked object types (`gt_names`).
enum class AgentType { Vehicle, Pedestrian, Bicycle, TrafficCone, Barrier, CzoneSign, GenericObject };
const char* agent_type_name(AgentType t);          // "vehicle", "pedestrian", ...
AgentType agent_type_from_name(const std::string& s);  // throws prix::Error
inline bool is_static_type(AgentType t) {
  return t == AgentType::TrafficCone || t == AgentType::Barrier || t == AgentType::CzoneSign ||
         t == AgentType::GenericObject;
}

// Rigid 3-D transform p -> R p + t (row-major R, metres). nuScenes keeps its calibration and
// poses in 3-D so that metric-frame quantities compose exactly as the devkit does (spec §1.1).
struct Rigid3 {
  double rotation[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  double translation[3] = {0, 0, 0};
  std::array<double, 3> apply(double x, double y, double z) const;  // R p + t
  Rigid3 inverse() const;
  Rigid3 then(const Rigid3& outer) const;  // outer * this
};

struct EgoState {
  geom::Pose2 rear_axle;     // global
  double vx = 0, vy = 0;     // ego frame, m/s
  double ax = 0, ay = 0;     // ego frame, m/s^2
  int64_t time_us = 0;
};

struct Agent {
  std::string token;         // track token, constant over time
  AgentType type = AgentType::Vehicle;
  geom::OrientedBox box;     // centre pose global
  double height = 1.5;
  double vx = 0, vy = 0;     // global, m/s (ignored for static types)
  // nuScenes annotation fields (defaults elsewhere): raw category ("vehicle.car"), box-centre
  // height (global z, m), lidar / radar point counts, visibility level 1..4 (0 = unknown).
  std::string category;
  double z = 0;
  int num_lidar_pts = -1, num_radar_pts = -1, visibility = 0;
};

struct AgentFrame {
  double t_s = 0;            // relative to the current frame
  std::vector<Agent> agents;
};

// ---- map ----
struct Lane {
  std::string id;
  std::string roadblock_id;
  geom::Polyline centerline;      // baseline path, driving direction
  geom::Polyline left_boundary, right_boundary;
  geom::Ring polygon;
  std::optional<double> speed_limit_mps;
  int lane_index = 0;             // 0 = leftmost in its roadblock
};

struct LaneConnector {
  std::string id;
  std::string roadblock_connector_id;
  std::string from_lane_id, to_lane_id;
  geom::Polyline centerline;
  geom::Polyline left_boundary, right_boundary;
  geom::Ring polygon;
  std::optional<double> speed_limit_mps;
  DrivingCommand turn = DrivingCommand::Straight;  // informational
};

struct Roadblock {
  std::string id;
  std::vector<std::string> lane_ids;  // left to right
  geom::Ring polygon;
};

struct RoadblockConnector {
  std::string id;
  std::vector<std::string> lane_connector_ids;
  std::string from_roadblock_id, to_roadblock_id;
  std::optional<std::string> intersection_id;
  geom::Ring polygon;
};

struct MapArea {  // intersections, walkways, crosswalks, car parks, stop polygons
  std::string id;
  geom::Ring polygon;
};

// Lane markings for rendering (the scorer ignores them).
struct LaneMarking {
  geom::Polyline line;
  bool dashed = false;
  bool yellow = false;
  double width_m = 0.15;  // painted width (stop lines are wider)
};

struct Map {
  std::string name;
  std::vector<Lane> lanes;
  std::vector<LaneConnector> lane_connectors;
  std::vector<Roadblock> roadblocks;
  std::vector<RoadblockConnector> roadblock_connectors;
  std::vector<MapArea> intersections, walkways, crosswalks, carparks, stop_polygons;
  std::vector<LaneMarking> markings;

  const Lane* find_lane(const std::string& id) const;
  const LaneConnector* find_connector(const std::string& id) const;
  const Roadblock* find_roadblock(const std::string& id) const;
  const RoadblockConnector* find_roadblock_connector(const std::string& id) const;
};

struct TrafficLight {
  std::string lane_connector_id;
  bool red = false;
};

// One camera of the rig with its image.
struct Camera {
  std::string name;            // "cam_l0", "cam_f0", "cam_r0"
  int width = 0, height = 0;   // image size in pixels
  double fx = 0, fy = 0, cx = 0, cy = 0;  // intrinsics (pixels)
  // sensor -> ego (rear axle) extrinsics: rotation (row-major 3x3) and translation (m).
  // Camera axes: x right, y down, z forward (OpenCV convention).
  double rotation[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  double translation[3] = {0, 0, 0};
  std::string image_path;            // on disk (may be empty if in memory)
  std::vector<uint8_t> image_rgb;    // H*W*3 RGB, empty if not loaded
};

struct Scene {
  std::string token;
  std::string log_name;
  std::string scenario;        // world scenario kind / free text
  std::string weather;         // world weather, informational

  // Ego states of all frames (NAVSIM: 4 history + 10 future at 2 Hz), current = ego[current_index].
  std::vector<EgoState> ego;
  int current_index = 3;
  double frame_interval_s = 0.5;

  // Agents per time step (relative times). For world/NAVSIM scenes one frame per ego frame;
  // golden cases may give 10 Hz frames from t = 0 on.
  std::vector<AgentFrame> agent_frames;
  double agent_rate_hz = 2.0;

  // Traffic-light states per ego frame (same indexing as `ego`); golden cases hold one frame.
  std::vector<std::vector<TrafficLight>> traffic_lights;

  Map map;
  std::vector<std::string> route_roadblock_ids;  // roadblocks and roadblock connectors, in order
  geom::Polyline route_centerline;               // optional, global frame
  DrivingCommand command = DrivingCommand::Unknown;

  std::vector<Camera> cameras;                   // current frame: l0, f0, r0

  // Optional trajectory carried by the source (golden cases): ego frame at t=0, 8x(x,y,h).
  std::vector<geom::Pose2> trajectory;
  double trajectory_interval_s = 0.5;

  // NAVSIM v2.2 extended comfort (EC) compares the plan with the plan of the same log 0.5 s
  // earlier. Sources holding whole logs pair scenes by log_name and start time; a source whose
  // earlier frame is not a scene of its own (golden cases) carries it here, with its trajectory.
  std::shared_ptr<const Scene> previous_frame;

  // ---- nuScenes (spec nuscenes.md §1, §3.2); left empty / false by other sources ----
  // The open-loop metrics work in the current LIDAR_TOP frame (x right, y forward, z up), not at
  // the rear axle: lidar_to_ego is its calibrated_sensor, lidar_to_global = ego_pose * that.
  bool has_lidar = false;
  Rigid3 lidar_to_ego, lidar_to_global;
  // Future LIDAR_TOP origins (each future keyframe's own ego_pose * calibrated_sensor) in the
  // current lidar frame, one per 0.5 s step (6 = 3 s), padded with the last valid position.
  std::vector<geom::Vec2> lidar_future;
  // future_mask[k] = 1 when ego[current_index + 1 + k] is a real keyframe of the scene, 0 when it
  // pads a scene that ended early (the pad repeats the last real state). Empty = all real.
  std::vector<uint8_t> future_mask;
  // SparseDrive's 10-d ego status from the CAN bus expansion, nearest message by utime:
  // pose.accel (3, m/s^2), pose.rotation_rate (3, rad/s), pose.vel (3, m/s), all ego frame, then
  // steeranglefeedback (rad, + = left). Zeros and has_can = false where the scene has no CAN data.
  std::array<double, 10> can_status{};
  bool has_can = false;

  const EgoState& current() const { return ego.at(current_index); }
  // Future ego poses relative to the current rear-axle pose (NAVSIM get_future_trajectory).
  std::vector<geom::Pose2> future_trajectory(int num_poses = 8) const;
  // Agent frame closest to relative time t (nullptr if none).
  const AgentFrame* agents_at(double t_s) const;
};

}  // namespace prix::scene
