// OpenScene / NAVSIM logs read in C++ (spec navsim-scoring.md §3.2, §3.4): one pickle per nuPlan
// log holding a list of 2 Hz frame dicts, and NAVSIM's scene filter (`SceneFilter`,
// `navsim/common/dataloader.py filter_scenes`) that cuts the logs into scenes. Torch-free.
//
// Checked against NAVSIM v2.2 (navsim/common/dataclasses.py, dataloader.py):
//  * the ego heading is pyquaternion's yaw of ego2global_rotation (w, x, y, z), after
//    normalising a quaternion whose squared norm differs from 1 by >= 1e-14:
//    atan2(2(wz - xy), 1 - 2(y^2 + z^2)) — NOT atan2(R10, R00);
//  * ego velocity / acceleration are ego_dynamic_state[:2] / [2:] cast to float32;
//  * windows: frames [i, i + num_frames) for i = 0, frame_interval, ...; a window shorter than
//    num_frames is dropped; with has_route, one whose current frame has no roadblock_ids too;
//    the token is the current frame's (index num_history_frames - 1); `tokens` / `log_names`
//    filter; a later window with the same token replaces the earlier one; max_scenes stops.
//    NAVSIM walks the log folder in file-system order; prix sorts the log names (deterministic).
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace prix::scene {

struct NavsimCameraInfo {
  std::string channel;                        // "CAM_F0", ...
  std::string data_path;                      // relative to sensor_blobs/<split>
  std::array<double, 9> sensor2lidar_rotation{};  // row-major
  std::array<double, 3> sensor2lidar_translation{};
  std::array<double, 9> intrinsic{};          // row-major 3x3
  std::array<double, 5> distortion{};         // k1 k2 p1 p2 k3
};

struct NavsimAnnotation {
  std::array<double, 7> box{};                // x y z length width height yaw (ego frame of the frame)
  std::string name;                           // gt_names: vehicle, pedestrian, ...
  std::array<double, 3> velocity{};           // gt_velocity_3d (NAVSIM treats it as ego frame)
  std::string instance_token, track_token;
};

struct NavsimFrame {
  std::string token, log_name, log_token, scene_name, scene_token, map_location, vehicle_name;
  int64_t timestamp_us = 0;
  int64_t frame_idx = 0;
  std::vector<std::string> roadblock_ids;
  std::array<double, 3> ego_translation{};    // ego2global_translation (rear axle)
  std::array<double, 4> ego_rotation{};       // ego2global_rotation, w x y z
  std::array<double, 3> lidar2ego_translation{};
  std::array<double, 4> lidar2ego_rotation{};  // w x y z
  std::array<double, 4> ego_dynamic_state{};  // vx vy ax ay, ego frame
  std::array<int64_t, 4> driving_command{};   // one-hot: left, straight, right, unknown
  std::vector<std::pair<std::string, bool>> traffic_lights;  // lane connector id, is_red
  std::vector<NavsimCameraInfo> cams;
  std::string lidar_path;
  std::optional<std::string> sample_prev, sample_next;
  bool has_anns = false;                      // private test logs carry no `anns`
  std::vector<NavsimAnnotation> anns;
};

// Reads one log pickle (protocols 2-5). Throws prix::FileError naming the log, the frame index /
// token and the key for a missing key or a value of the wrong type or size.
std::vector<NavsimFrame> read_navsim_log(const std::string& path);
std::vector<NavsimFrame> read_navsim_log_bytes(const std::string& bytes, const std::string& source);

// pyquaternion's yaw (see above), for a w x y z quaternion.
double navsim_quaternion_yaw(const std::array<double, 4>& wxyz);
// pyquaternion's rotation matrix (after the same normalisation), row-major.
std::array<double, 9> navsim_quaternion_matrix(const std::array<double, 4>& wxyz);

// NAVSIM's SceneFilter (navsim/common/dataclasses.py). The YAML files of
// navsim/planning/script/config/common/train_test_split/scene_filter/ load as they are.
struct NavsimSceneFilter {
  int num_history_frames = 4;
  int num_future_frames = 10;
  std::optional<int> frame_interval;          // unset -> num_frames (non-overlapping)
  bool has_route = true;
  std::optional<int64_t> max_scenes;
  std::optional<std::vector<std::string>> log_names;
  std::optional<std::vector<std::string>> tokens;
  std::string name;                           // the file's stem ("navtest"), "all" for the default
  int num_frames() const { return num_history_frames + num_future_frames; }
  int interval() const { return frame_interval.value_or(num_frames()); }
};

// Strict: unknown keys and wrong types are errors naming the file and key; NAVSIM's keys prix
// does not use (synthetic scenes, `_target_`, `_convert_`) are accepted; synthetic-scene options
// that would change the selection (include_synthetic_scenes: true) are refused.
NavsimSceneFilter load_navsim_scene_filter(const std::string& path);
// Same, from YAML text (`source` names it in errors).
NavsimSceneFilter parse_navsim_scene_filter(const std::string& yaml, const std::string& source);

// One scene: frames [start, start + num_frames) of a log; token = current frame's token.
struct NavsimWindow {
  std::string token;
  int start = 0;
};
// The windows of one log the filter keeps, in log order (before max_scenes, which spans logs).
std::vector<NavsimWindow> navsim_windows(const std::vector<NavsimFrame>& frames, const NavsimSceneFilter& f);

}  // namespace prix::scene
