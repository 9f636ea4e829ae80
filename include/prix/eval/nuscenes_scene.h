// nuScenes Scenes (the nuscenes: source, or a folder converted from it) -> the cases the
// open-loop metrics read (eval/nuscenes.h). Metric frame: the current LIDAR_TOP frame (spec
// §1.1), which the Scene carries (has_lidar, lidar_to_global, lidar_future). Torch-free.
#pragma once
#include <vector>

#include "prix/eval/cases.h"

namespace prix::eval {

// A planner's ego-frame rear-axle plan (x forward, y left, heading; 0.5 s steps, >= 6 poses) ->
// the positions of the LIDAR_TOP origin at steps 1..6 in the current lidar frame: each pose
// carries the lidar mounting (lidar_to_ego translation) and the point is mapped through
// lidar_to_ego^-1. (The GT itself is composed exactly in 3-D by the source: lidar_future.)
// Throws prix::Error naming the scene when it has no lidar frame or the plan is too short.
std::vector<geom::Vec2> plan_in_lidar_frame(const scene::Scene& s, const std::vector<geom::Pose2>& plan);

// The case of one keyframe: gt = lidar_future, gt_mask = future_mask[0..5], history_frames =
// min(2, past keyframes), agents = every annotated instance of the frames t = -2..6 with its
// boxes moved from global into the current lidar frame (centre in 3-D through
// lidar_to_global^-1, yaw of R_global->lidar * Rz(yaw)). `pred`: 6 lidar-frame points.
NuscCase nusc_case_from_scene(const scene::Scene& s, const std::vector<geom::Vec2>& pred);

}  // namespace prix::eval
