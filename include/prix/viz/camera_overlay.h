// Trajectories drawn into the stitched l0 | f0 | r0 camera view that PRIX sees: ego-frame ground
// points (z = 0) are projected through the rig (scene::Camera intrinsics + sensor->ego
// extrinsics) and mapped through the same crop / stitch / resize as data::stitched_camera.
#pragma once
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "prix/geom/types.h"
#include "prix/scene/scene.h"

namespace prix::viz {

// Pixel of an ego-frame ground point in the stitched image (out_w x out_h), if some view sees it.
// `rig` is cam_l0, cam_f0, cam_r0 in that order (all the same size).
std::optional<cv::Point2f> project_to_stitched(const std::vector<scene::Camera>& rig, geom::Vec2 p, int out_w, int out_h);

// Draws the poses (ego frame) as a polyline with dots, starting at the ego rear axle.
void draw_trajectory_on_camera(cv::Mat& stitched_bgr, const std::vector<scene::Camera>& rig,
                               const std::vector<geom::Pose2>& poses, const cv::Scalar& bgr, int thickness = 2);

}  // namespace prix::viz

namespace prix::viz {

// The stitched camera view PRIX sees (data::stitched_camera: l0 | f0 | r0, or nuScenes' six-view
// panorama) as an out_w x out_h BGR picture: the strip the demo's, `prix show`'s and `prix plan`'s
// pictures put above (or beside) a BEV.
cv::Mat stitched_bgr(const scene::Scene& s, int out_w, int out_h);
// `top` resized to `bottom`'s width (keeping its aspect), stacked above it.
cv::Mat stack_above(const cv::Mat& top, const cv::Mat& bottom);

}  // namespace prix::viz
