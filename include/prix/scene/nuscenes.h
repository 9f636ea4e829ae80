// The nuScenes dataset as a SceneSource: `--data nuscenes:ROOT[,version=v1.0-trainval|v1.0-mini]`
// (spec nuscenes.md §1-§4). Torch-free.
//
// ROOT holds v1.0-<x>/*.json (the tables), samples/<CHANNEL>/*.jpg and optionally can_bus/
// (the CAN bus expansion). The tables are read once, streaming (SAX), keeping only what Scenes
// need: keyframe sample_data of the 6 cameras and LIDAR_TOP, and their ego poses. The devkit's
// reverse indexes are rebuilt (sample.data by channel, sample.anns, instance -> category) and
// every token the reader follows is checked at open time, so a dangling token is an error
// naming the table, the record and the token.
//
// One Scene per keyframe (token = sample token), 2 Hz:
//  * ego: up to 3 history keyframes, the current one, 8 future keyframes (padded with the last
//    real state past the scene end, future_mask says which are real); rear-axle = ego_pose.
//    Velocity / acceleration (ego frame) from the CAN pose message nearest in utime where the
//    scene has CAN data, else velocity from keyframe pose differences (central inside the scene)
//    and zero acceleration.
//  * metric frame (spec §1.1): lidar_to_ego, lidar_to_global, lidar_future (6 steps), the
//    command by the spec §3.1 rule on lidar_future (x_end >= 2 m right, <= -2 m left).
//  * cameras: the 6 views in SparseDrive's order (CAM_FRONT, CAM_FRONT_RIGHT, CAM_FRONT_LEFT,
//    CAM_BACK, CAM_BACK_LEFT, CAM_BACK_RIGHT), intrinsics from calibrated_sensor, extrinsics
//    camera -> ego at the lidar time: cs_cam, then ego_pose(cam time), then ego_pose(lidar)^-1.
//  * agent_frames: keyframes t = -2 ... +6 (t_s = 0.5 k, nominal) inside the scene, every
//    annotation: token = instance token, NAVSIM-like type, global box (length = size[1], width =
//    size[0]), box-centre z, devkit box_velocity (NaN -> 0), lidar/radar points, visibility.
//  * can_status: SparseDrive's 10-d vector (scene.h), has_can.
// No map (the map expansion is not read): scene.map is empty, map.name = the log's location.
#pragma once
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "prix/scene/source.h"

namespace prix::scene {

// Official split names and their scene names (devkit splits.py). Throws for an unknown split.
const std::vector<std::string>& nuscenes_split_names();
const std::vector<std::string>& nuscenes_split_scenes(const std::string& split);

// Spec §3.1 on the lidar-frame future (x = lidar x, to the right): the last step's x, which
// already holds the last valid position when the scene ended early.
DrivingCommand nuscenes_command(const std::vector<geom::Vec2>& lidar_future);
// Raw category -> NAVSIM-like type: vehicle.bicycle / vehicle.motorcycle -> bicycle, other
// vehicle.* -> vehicle, human.pedestrian.* -> pedestrian, movable_object.trafficcone ->
// traffic_cone, movable_object.barrier -> barrier, everything else (animal, debris,
// pushable_pullable, bicycle_rack) -> generic_object.
AgentType nuscenes_agent_type(const std::string& category);
// Devkit [w, x, y, z] quaternion -> row-major rotation matrix.
void quaternion_to_matrix(const double q[4], double R[9]);

struct NuscTables;  // the parsed tables (nuscenes.cpp)

// A version's tables as bytes: table name ("sample_data", ...) -> the JSON text of NAME.json.
using NuscenesTableBytes = std::map<std::string, std::string>;

class NuscenesSource : public SceneSource {
 public:
  // Reads ROOT/VERSION/*.json. Throws FileError naming the missing table, the bad record or token.
  NuscenesSource(std::string root, std::string version);
  // The same reader (parser, indexes, token checks) on tables held in memory, for the fuzzer
  // (fuzz/fuzz_nuscenes_tables.cpp) and tests: ROOT is only where images and can_bus/ are looked
  // for, errors name ROOT/VERSION/NAME.json as if the table were read from there.
  NuscenesSource(std::string root, std::string version, const NuscenesTableBytes& tables);
  ~NuscenesSource() override;
  std::string name() const override;
  // train, val, mini_train, mini_val (test too for v1.0-test): keyframes of the split's scenes
  // present in the tables, scenes in the devkit's split order, keyframes in time order.
  std::vector<std::string> splits() const override;
  std::vector<std::string> tokens(const std::string& split) const override;
  Scene load(const std::string& token, bool with_images) const override;
  bool has(const std::string& token) const override;

  const std::string& root() const { return root_; }
  const std::string& version() const { return version_; }
  // Scene names present in the tables, in table order; the scene a keyframe belongs to.
  std::vector<std::string> scene_names() const;
  std::string scene_name_of(const std::string& sample_token) const;
  // Seconds spent reading the tables (for the docs' reader-speed figure).
  double open_seconds() const { return open_seconds_; }

 private:
  // Reads, indexes and checks the tables: from `tables` where given, else from ROOT/VERSION.
  void open(const NuscenesTableBytes* tables);
  std::string root_, version_;
  std::unique_ptr<NuscTables> t_;
  double open_seconds_ = 0;
  struct CanData;
  const CanData& can_of(const std::string& scene_name) const;
  mutable std::mutex can_mu_;
  mutable std::map<std::string, std::shared_ptr<CanData>> can_;
};

// `ROOT[,version=V]` (what follows `nuscenes:`); version defaults to v1.0-trainval.
std::shared_ptr<NuscenesSource> open_nuscenes(const std::string& rest);

}  // namespace prix::scene
