// Camera renderer of the synthetic world: cam_l0 / cam_f0 / cam_r0 of a fixed nuPlan-like rig
// (1920x1080 full resolution, f0 looking ahead, l0/r0 yawed +-55 deg), rendered at a scaled
// resolution (default 480x270 = full/4) with the intrinsics scaled the same way, so the NAVSIM
// crop (28 rows top/bottom, 416 columns each side of l0/r0 at full resolution) scales exactly.
// Flat-shaded polygons in painter's order, near-plane clipped, drawn with OpenCV.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "prix/scene/scene.h"
#include "prix/world/network.h"

namespace prix::world {

// The fixed rig at the given per-camera resolution (must be 16:9). Extrinsics: sensor -> ego
// (rear axle), camera axes x right, y down, z forward.
std::vector<scene::Camera> make_camera_rig(int width, int height);

// Renders the current frame of `s` (its map, agents at t = 0, lights at the current frame) plus
// the roadside geometry of `net` into s.cameras[*].image_rgb. `s` and `net` share one frame.
void render_cameras(scene::Scene& s, const Net& net, const std::string& weather, uint64_t seed);

}  // namespace prix::world
