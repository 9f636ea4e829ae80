// Bird's-eye-view pictures of a Scene: map (drivable surfaces, walkways, crosswalks, lane
// centrelines, markings, traffic-light states), agents at one frame, the ego's history and
// future, plus optional extra trajectories (e.g. a planner's output). Heading-up, ego frame.
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "prix/scene/scene.h"

namespace prix::viz {

struct BevStyle {
  int width = 1024, height = 640;   // pixels
  double px_per_m = 8.0;
  double behind_m = 16.0;           // ego rear axle sits this far above the bottom edge
  double t_s = 0.0;                 // agent frame / traffic-light frame to draw
  bool legend = true;               // scenario / weather / command / speed line
};

struct BevTrajectory {
  std::vector<geom::Pose2> poses;   // ego frame at t = 0 (x forward, y left), like Scene::trajectory
  cv::Scalar bgr{0, 200, 255};
  std::string label;
  bool footprints = false;          // draw the ego box at each pose
};

// Draws onto `img` (CV_8UC3, BGR; resized/created to style size).
void draw_bev(cv::Mat& img, const scene::Scene& s, const BevStyle& style = {},
              const std::vector<BevTrajectory>& extra = {});
cv::Mat draw_bev(const scene::Scene& s, const BevStyle& style = {}, const std::vector<BevTrajectory>& extra = {});

}  // namespace prix::viz
