// Where a point on the ground appears in the stitched camera image, for the planner head's
// `planner_grid_sampling: camera` (config.h). The planner grid G is P3 resized: its rows and
// columns are those of the stitched l0 | f0 | r0 image, not a BEV raster. The official head
// samples G at (u, v) = (y / 32, x / 32) (`metric`), so a plan point 20 m ahead reads the image
// where the road ~9 m ahead is and points beyond 32 m read zeros; `camera` samples it where the
// point is seen instead: the ground point (x, y, 0) in the ego frame projected through the nominal
// NAVSIM rig the world renders with (scene/front_rig.h: l0 / f0 / r0 at yaw 55 / 0 / -55 deg,
// pitched 1 deg down, 1.62 m high, fx = fy = 1545 px at 1920x1080) into the l0 | f0 | r0 stitch
// as data/features crops it (4096 x 1024 before the resize). Not part of the official model.
#pragma once
#include <torch/types.h>

namespace prix::model {

// points [...,2] metres (x forward, y left, rear axle) -> [...,2] grid_sample coordinates
// (u across the stitched image's width, v down its height, align_corners false: -1 / +1 are the
// outer edges). A point seen by a camera gets its pixel; rows outside the image (ground nearer
// than the lowest row shows, ~6 m ahead) are clamped to the centre of the grid's bottom row (G has
// grid_rows rows), so near points read the road just ahead; a point that no camera sees (behind,
// or beyond the side cameras' 74 deg) gets u outside [-1, 1], i.e. zeros under grid_sample's zero
// padding.
torch::Tensor stitched_image_coords(const torch::Tensor& points, int64_t grid_rows);

}  // namespace prix::model
