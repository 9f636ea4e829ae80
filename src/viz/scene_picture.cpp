#include "prix/viz/scene_picture.h"

#include <opencv2/imgproc.hpp>

#include "prix/viz/camera_overlay.h"

namespace prix::viz {

cv::Mat scene_picture(const scene::Scene& s, const std::vector<BevTrajectory>& trajectories) {
  cv::Mat bgr = stitched_bgr(s, 1024, 256);
  int y = 20;
  for (auto& t : trajectories) {
    draw_trajectory_on_camera(bgr, s.cameras, t.poses, t.bgr, 2);
    cv::putText(bgr, t.label, {10, y}, cv::FONT_HERSHEY_SIMPLEX, 0.55, t.bgr, 2, cv::LINE_AA);
    y += 22;
  }
  BevStyle st;
  st.width = 1024, st.height = 520;
  return stack_above(bgr, draw_bev(s, st, trajectories));
}

}  // namespace prix::viz
