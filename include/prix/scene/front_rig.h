// The nominal NAVSIM front-camera rig and how its three images are stitched, in one place: the
// world renders with it (world/render.h make_camera_rig), the feature builder crops by it
// (data/features.h stitched_camera) and the camera-sampled planner head projects through it
// (model/camera_sampling.h). Pixel figures are at the rig's full 1920 x 1080 resolution; other
// image sizes scale them.
#pragma once

namespace prix::scene::front_rig {

struct Mount {
  const char* name;
  double x, y, z;  // camera centre in the ego frame (rear axle; x forward, y left, z up), metres
  double yaw_deg;  // optical axis, counter-clockwise from the ego's x axis
};
// In stitching order, left to right: l0 | f0 | r0.
inline constexpr Mount kMounts[3] = {
    {"cam_l0", 1.60, 0.45, 1.62, 55.0}, {"cam_f0", 1.70, 0.0, 1.62, 0.0}, {"cam_r0", 1.60, -0.45, 1.62, -55.0}};
inline constexpr double kPitchDownDeg = 1.0;
inline constexpr double kWidthPx = 1920.0, kHeightPx = 1080.0;
inline constexpr double kFocalPx = 1545.0, kCxPx = 960.0, kCyPx = 540.0;
// The stitch cuts these rows off each image's top and bottom, and these columns off both sides
// of l0 and r0 (f0 keeps its width): 1088 + 1920 + 1088 = 4096 x 1024.
inline constexpr double kCropRowsPx = 28.0, kSideCropColsPx = 416.0;

}  // namespace prix::scene::front_rig
