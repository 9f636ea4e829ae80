// Golden-case readers: `navsim-case/1` (a NAVSIM scoring case -> Scene + trajectory) and
// `nuscenes-plan-case/1` (a nuScenes keyframe reduced to what the planning metrics read).
// Formats: shared/golden/navsim-v1.1/FORMAT.md and shared/golden/nuscenes/FORMAT.md. Torch-free.
#pragma once
#include <string>
#include <vector>

#include "prix/scene/scene.h"

namespace prix::eval {

struct NavsimCase {
  std::string name, description, file;
  scene::Scene scene;  // ego has one state (current_index 0); trajectory carried in scene.trajectory
};

// One nuScenes box annotation (current LIDAR_TOP frame).
struct NuscBox {
  int t = 0;
  double x = 0, y = 0, yaw = 0;
  double length = 0, width = 0;
  int num_lidar_pts = 1, num_radar_pts = 0, visibility = 4;
};
struct NuscAgent {
  std::string id, category;
  double length = 0, width = 0;
  std::vector<NuscBox> boxes;
};
struct NuscCase {
  std::string name, description, file;
  std::vector<geom::Vec2> pred, gt;  // 6 x (x, y), lidar frame
  std::vector<int> gt_mask;          // 6
  int history_frames = 2;
  std::vector<NuscAgent> agents;
};

// What format a JSON file holds: "navsim-case/1", "nuscenes-plan-case/1", or "" if unknown.
std::string case_file_format(const std::string& path);
// Read all cases of a file (object, list, or .jsonl); throws prix::FileError naming the field.
std::vector<NavsimCase> read_navsim_cases(const std::string& path);
// The same from text already in memory (`path` names it in errors; ".jsonl" = one per line).
std::vector<NavsimCase> navsim_cases_from_text(const std::string& text, const std::string& path);
std::vector<NuscCase> read_nuscenes_cases(const std::string& path);

}  // namespace prix::eval
