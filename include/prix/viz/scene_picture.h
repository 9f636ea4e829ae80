// "Planned vs expert" for one scene: the stitched camera strip with each trajectory drawn and
// named, above the BEV of the same scene with the same trajectories (the demo's pictures/).
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "prix/viz/bev.h"

namespace prix::viz {

// `trajectories` in the ego frame at t = 0, drawn in order; BevTrajectory::footprints is honoured
// on the BEV (label names each one on the camera strip too).
cv::Mat scene_picture(const scene::Scene& s, const std::vector<BevTrajectory>& trajectories);

}  // namespace prix::viz
