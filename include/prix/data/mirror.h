// Left-right mirror augmentation for training (train config data.mirror_probability; not in the
// official recipe, off by default): a scene seen in a mirror, i.e. reflected in the ego's x axis.
// The stitched camera image l0 | f0 | r0 flipped horizontally is what the mirrored rig would see
// (the rig is left-right symmetric: l0 and r0 at ±55° yaw, ±0.45 m); the command swaps left and
// right; v_y, a_y, every y and every heading change sign; the BEV semantic map's lateral axis
// (its columns, pixel y / px + cols / 2 truncated) reverses, which is the exact raster of the
// mirrored scene. Agent slots keep their order (sorted by distance, which the mirror keeps).
#pragma once
#include "prix/data/loader.h"

namespace prix::data {

// Mirrors the samples b with flip[b] true, in place. flip: [B] bool.
void mirror_samples(Batch& batch, const torch::Tensor& flip);

}  // namespace prix::data
