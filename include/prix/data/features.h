// The official TransFuser/DiffusionDrive feature and target builders (navsim-scoring §4,
// prix-model §2, §5.1, §5.2), torch-free: plain arrays that builders.h wraps into tensors.
// They take any Scene (world, NAVSIM, nuScenes) and the sizes a model preset asks for.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "prix/scene/scene.h"

namespace prix::data {

struct FeatureSpec {
  int image_width = 1024, image_height = 256;  // stitched camera input
  int bev_rows = 128, bev_cols = 256;           // rows = forward (x), cols = lateral (y)
  double bev_pixel_m = 0.25;
  double bev_radius_m = 32.0;                   // map query: axis-aligned square of this half size
  int num_agents = 30;
  double agent_range_m = 32.0;                  // |x|, |y| <= range (inclusive)
  int num_poses = 8;
  // The model samples its planner grid through the NAVSIM front-camera rig (model config
  // planner_grid_sampling: camera): camera_feature refuses other layouts (nuScenes' panorama).
  bool three_camera_stitch_only = false;
};

// Crop / stitch / resize. Each view is cropped by round(28 * H / 1080) rows top and bottom; l0 and
// r0 also lose round(416 * W / 1920) columns each side (the full-resolution rule scaled to the
// stored size); l0 | f0 | r0 are stitched and resized with bilinear interpolation (cv::resize
// INTER_LINEAR) to image_width x image_height. Returns HWC uint8 RGB.
// nuScenes scenes (cameras CAM_FRONT ... and no cam_f0) use the six views instead: each resized
// by max(H / 900, (W / 6) / 1600) and cropped to its bottom H rows and centre W / 6 columns
// (SparseDrive's test-time rule; 704 x 256 per view for W = 4224, H = 256), stitched as the
// clockwise panorama FRONT_LEFT | FRONT | FRONT_RIGHT | BACK_RIGHT | BACK | BACK_LEFT.
std::vector<uint8_t> stitched_camera(const scene::Scene& s, int out_w, int out_h);
// CHW float32 in [0, 1] (divide by 255), RGB, no normalisation.
std::vector<float> camera_feature(const scene::Scene& s, const FeatureSpec& spec);

// driving_command one-hot (left, straight, right, unknown) ++ (vx, vy) ++ (ax, ay), ego frame.
std::array<float, 8> status_feature(const scene::Scene& s);

// Class-balanced sampling by driving command (train config data.command_repeats,
// SceneDataset::repeat_by_command): "" when `repeats` is 4 values (left, straight, right,
// unknown) in [0, 100], not all 0; else what is wrong with it.
std::string command_repeats_problem(const std::vector<int>& repeats);

// num_poses x (x, y, heading) future rear-axle poses relative to the current one.
std::vector<float> trajectory_target(const scene::Scene& s, int num_poses);

struct AgentTargets {
  std::vector<float> states;    // num_agents x 5: x, y, heading, length, width (ego frame)
  std::vector<uint8_t> labels;  // num_agents: 1 = valid vehicle slot
};
// Vehicles of the current frame with |x|, |y| <= range, the num_agents nearest by (x, y) norm
// (stable order on ties), zero-padded. Heading = wrap(box heading - ego heading).
AgentTargets agent_targets(const scene::Scene& s, int num_agents, double range_m);

// BEV semantic labels, bev_rows x bev_cols (row-major), classes 0 background, 1 road (LANE +
// INTERSECTION polygons), 2 walkways, 3 centrelines (LANE + LANE_CONNECTOR baselines, 2 px),
// 4 static objects, 5 vehicles, 6 pedestrians, painted in that order. Pixel of an ego-frame
// point: (x / px, y / px + bev_cols / 2) truncated toward zero, rasterised with OpenCV on a
// cols x rows canvas and transposed (the official rot90 + flip).
std::vector<uint8_t> bev_semantic_map(const scene::Scene& s, const FeatureSpec& spec);
constexpr int kBevClasses = 7;

}  // namespace prix::data
