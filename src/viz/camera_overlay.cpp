#include "prix/viz/camera_overlay.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "prix/data/features.h"
#include "prix/scene/front_rig.h"

namespace prix::viz {

std::optional<cv::Point2f> project_to_stitched(const std::vector<scene::Camera>& rig, geom::Vec2 p, int out_w, int out_h) {
  if (rig.size() != 3) return std::nullopt;
  const int W = rig[0].width, H = rig[0].height;
  namespace fr = scene::front_rig;  // the stitch crop, as data::stitched_camera cuts it
  const int crop_r = (int)std::lround(fr::kCropRowsPx * H / fr::kHeightPx), crop_c = (int)std::lround(fr::kSideCropColsPx * W / fr::kWidthPx);
  const int side_w = W - 2 * crop_c, sh = H - 2 * crop_r, sw = 2 * side_w + W;
  const int offset[3] = {0, side_w, side_w + W}, col0[3] = {crop_c, 0, crop_c}, width[3] = {side_w, W, side_w};
  for (int i = 0; i < 3; ++i) {
    const auto& c = rig[i];
    const double d[3] = {p.x - c.translation[0], p.y - c.translation[1], 0.0 - c.translation[2]};
    double pc[3];
    for (int a = 0; a < 3; ++a) pc[a] = c.rotation[0 * 3 + a] * d[0] + c.rotation[1 * 3 + a] * d[1] + c.rotation[2 * 3 + a] * d[2];
    if (pc[2] < 0.5) continue;
    const double u = c.fx * pc[0] / pc[2] + c.cx, v = c.fy * pc[1] / pc[2] + c.cy;
    const double uc = u - col0[i], vc = v - crop_r;
    if (uc < 0 || uc >= width[i] || vc < 0 || vc >= sh) continue;
    return cv::Point2f((float)((offset[i] + uc) * out_w / sw), (float)(vc * out_h / sh));
  }
  return std::nullopt;
}

void draw_trajectory_on_camera(cv::Mat& img, const std::vector<scene::Camera>& rig, const std::vector<geom::Pose2>& poses,
                               const cv::Scalar& bgr, int thickness) {
  // Densify so that the polyline follows the ground between the 2 Hz poses.
  std::vector<geom::Vec2> pts{{0, 0}};
  for (auto& q : poses) {
    const geom::Vec2 a = pts.back(), b{q.x, q.y};
    for (int k = 1; k <= 8; ++k) pts.push_back({a.x + (b.x - a.x) * k / 8.0, a.y + (b.y - a.y) * k / 8.0});
  }
  std::optional<cv::Point2f> prev;
  for (size_t i = 0; i < pts.size(); ++i) {
    auto px = project_to_stitched(rig, pts[i], img.cols, img.rows);
    if (px && prev && cv::norm(*px - *prev) < img.cols / 4.0) cv::line(img, *prev, *px, bgr, thickness, cv::LINE_AA);
    if (px && i % 8 == 0 && i > 0) cv::circle(img, *px, thickness + 2, bgr, cv::FILLED, cv::LINE_AA);
    prev = px;
  }
}

cv::Mat stitched_bgr(const scene::Scene& s, int out_w, int out_h) {
  auto rgb = data::stitched_camera(s, out_w, out_h);
  cv::Mat view(out_h, out_w, CV_8UC3, rgb.data()), bgr;
  cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);  // a copy: rgb goes out of scope
  return bgr;
}

cv::Mat stack_above(const cv::Mat& top, const cv::Mat& bottom) {
  cv::Mat t = top, out;
  if (t.cols != bottom.cols) cv::resize(top, t, cv::Size(bottom.cols, top.rows * bottom.cols / top.cols), 0, 0, cv::INTER_AREA);
  cv::vconcat(t, bottom, out);
  return out;
}

}  // namespace prix::viz
