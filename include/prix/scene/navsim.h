// NAVSIM / OpenScene as a SceneSource (spec navsim-scoring.md §3; docs/datasets.md). Torch-free.
//
//   --data navsim:[ROOT][,split=NAME][,filter=FILE.yaml][,maps=DIR][,logs=DIR][,blobs=DIR][,allow_missing=1]
//
// ROOT defaults to $OPENSCENE_DATA_ROOT, maps to $NUPLAN_MAPS_ROOT (else ROOT/maps); logs are
// ROOT/navsim_logs/<split>/*.pkl and camera blobs ROOT/sensor_blobs/<split>/ unless given; the
// split may be left out when navsim_logs/ holds exactly one. `filter` is one of NAVSIM's scene
// filter YAMLs (navtest.yaml, navtrain.yaml, ...): the source then offers one split named after
// the file's stem. Without a filter the split is "all": NAVSIM's default SceneFilter (4 history +
// 10 future frames, non-overlapping windows, has_route).
//
// Scenes are built as NAVSIM's Scene.from_scene_dict_list + NavSimScenario build them:
//  * ego: every frame's rear-axle pose (ego2global translation x, y; pyquaternion yaw),
//    velocity / acceleration ego_dynamic_state as float32, µs timestamps;
//  * agent_frames: one per frame at the nominal t = (i - current) * 0.5 s, boxes moved to the
//    global frame with that frame's ego pose (annotations_to_detection_tracks: rotate by the ego
//    yaw, heading normalised twice), velocities rotated by the ego yaw (treated as ego frame,
//    spec §6.1), token = track token;
//  * traffic_lights per frame; route = the current frame's roadblock_ids; command = the index of
//    the one-hot driving_command (unknown when none is set);
//  * the map: every feature within the ±kMapRadiusM square around the current ego pose plus the route's
//    roadblocks (nuPlan's route correction and PDM-Closed look them up by id at any distance);
//  * cameras L0, F0, R0 of the current frame: intrinsics, camera -> ego extrinsics
//    (lidar2ego * sensor2lidar: OpenScene stores the camera relative to the lidar), 1920x1080.
// Logs are parsed once at open (to list tokens) and again on demand, a few kept in memory.
#pragma once
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "prix/scene/navsim_log.h"
#include "prix/scene/source.h"

namespace prix::scene {

class NuplanMaps;

struct NavsimSpec {
  std::string root, split, filter, maps, logs, blobs;
  // A filter token no window holds is an error unless allow_missing=1 (then it is skipped, as
  // NAVSIM skips it silently, and listed in missing_tokens()).
  bool allow_missing = false;
};
// Parses what follows "navsim:" (environment defaults applied). Throws prix::Error naming the key.
NavsimSpec parse_navsim_spec(const std::string& rest);

// Builds one Scene from a window of frames (frames[start .. start + num_frames)). `map` may be
// null (no map). Throws prix::Error naming the log and token.
Scene navsim_scene(const std::vector<NavsimFrame>& frames, int start, const NavsimSceneFilter& filter,
                   const std::string& blobs_dir, const NuplanMaps* maps, bool with_images, const std::string& log_path);

class NavsimSource : public SceneSource {
 public:
  // Map features meeting the ±110 m square around the rear axle are loaded (nuPlan's proximity
  // query is a square): PDM-Closed's drivable map is the ±100 m square around the ego's box
  // centre, 1.461 m ahead of the rear axle; the BEV target needs ±32 m.
  static constexpr double kMapRadiusM = 110.0;

  explicit NavsimSource(NavsimSpec spec);
  ~NavsimSource() override;
  std::string name() const override;
  std::vector<std::string> splits() const override { return {filter_.name}; }
  std::vector<std::string> tokens(const std::string& split) const override;
  Scene load(const std::string& token, bool with_images) const override;
  bool has(const std::string& token) const override { return index_.count(token) > 0; }

  const NavsimSpec& spec() const { return spec_; }
  const NavsimSceneFilter& filter() const { return filter_; }
  size_t log_count() const { return logs_.size(); }
  double open_seconds() const { return open_seconds_; }
  const std::vector<std::string>& missing_tokens() const { return missing_tokens_; }

 private:
  struct Where {
    int log = 0;
    int start = 0;
  };
  std::shared_ptr<const std::vector<NavsimFrame>> frames_of(int log) const;
  void check_requested_tokens();

  NavsimSpec spec_;
  NavsimSceneFilter filter_;
  std::vector<std::string> logs_;  // pickle paths, sorted by log name
  std::vector<std::string> tokens_, missing_tokens_;
  std::unordered_map<std::string, Where> index_;
  std::shared_ptr<NuplanMaps> maps_;
  double open_seconds_ = 0;
  // A few parsed logs, most recently used first (scenes of one log are usually read together).
  mutable std::mutex mu_;
  mutable std::list<std::pair<int, std::shared_ptr<const std::vector<NavsimFrame>>>> cache_;
};

}  // namespace prix::scene
