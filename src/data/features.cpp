#include "prix/data/features.h"

#include "prix/data/status_layout.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "prix/core/error.h"
#include "prix/geom/polygon.h"
#include "prix/geom/se2.h"
#include "prix/scene/front_rig.h"

namespace prix::data {

using geom::Pose2;
using geom::Vec2;

namespace {
const scene::Camera& find_cam(const scene::Scene& s, const char* name) {
  for (auto& c : s.cameras)
    if (c.name == name) {
      if (c.image_rgb.size() != (size_t)c.width * c.height * 3)
        throw Error("scene " + s.token + ": camera " + name + " has no image loaded");
      return c;
    }
  throw Error("scene " + s.token + ": camera " + name + " missing");
}
cv::Mat crop(const scene::Camera& c, bool side) {
  cv::Mat m(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.image_rgb.data()));
  namespace rig = scene::front_rig;
  const int top = (int)std::lround(rig::kCropRowsPx * c.height / rig::kHeightPx);
  const int cols = side ? (int)std::lround(rig::kSideCropColsPx * c.width / rig::kWidthPx) : 0;
  return m(cv::Rect(cols, top, c.width - 2 * cols, c.height - 2 * top));
}
}  // namespace

namespace {
bool has_cam(const scene::Scene& s, const char* name) {
  for (auto& c : s.cameras)
    if (c.name == name) return true;
  return false;
}
// nuScenes (our choice, docs/datasets.md): the six views, each given SparseDrive's test-time
// transform (resize by max(h / H, w / W), keep the bottom h rows, centre w columns), side by
// side as a clockwise panorama FRONT_LEFT | FRONT | FRONT_RIGHT | BACK_RIGHT | BACK | BACK_LEFT.
std::vector<uint8_t> nuscenes_panorama(const scene::Scene& s, int out_w, int out_h) {
  if (out_w % 6) throw Error("scene " + s.token + ": the nuScenes camera layout needs an image width divisible by 6 (got " + std::to_string(out_w) + ")");
  const int w = out_w / 6, h = out_h;
  std::vector<cv::Mat> views;
  for (const char* name : {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT"}) {
    const auto& c = find_cam(s, name);
    cv::Mat m(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.image_rgb.data()));
    const double sc = std::max((double)h / c.height, (double)w / c.width);
    const int rw = std::max(w, (int)std::lround(c.width * sc)), rh = std::max(h, (int)std::lround(c.height * sc));
    cv::Mat r;
    cv::resize(m, r, cv::Size(rw, rh), 0, 0, cv::INTER_LINEAR);
    views.push_back(r(cv::Rect((rw - w) / 2, rh - h, w, h)));
  }
  cv::Mat out;
  cv::hconcat(views, out);
  if (!out.isContinuous()) out = out.clone();
  return std::vector<uint8_t>(out.data, out.data + out.total() * 3);
}
}  // namespace

std::vector<uint8_t> stitched_camera(const scene::Scene& s, int out_w, int out_h) {
  if (!has_cam(s, "cam_f0") && has_cam(s, "CAM_FRONT")) return nuscenes_panorama(s, out_w, out_h);
  const auto& l0 = find_cam(s, "cam_l0");
  const auto& f0 = find_cam(s, "cam_f0");
  const auto& r0 = find_cam(s, "cam_r0");
  if (l0.height != f0.height || r0.height != f0.height)
    throw Error("scene " + s.token + ": cameras must share one image height");
  cv::Mat st;
  cv::hconcat(std::vector<cv::Mat>{crop(l0, true), crop(f0, false), crop(r0, true)}, st);
  cv::Mat out;
  cv::resize(st, out, cv::Size(out_w, out_h), 0, 0, cv::INTER_LINEAR);
  if (!out.isContinuous()) out = out.clone();
  return std::vector<uint8_t>(out.data, out.data + out.total() * 3);
}

std::vector<float> camera_feature(const scene::Scene& s, const FeatureSpec& spec) {
  const int W = spec.image_width, H = spec.image_height;
  if (spec.three_camera_stitch_only && !has_cam(s, "cam_f0"))
    throw Error("scene " + s.token + ": the model samples its planner grid through the NAVSIM l0 | f0 | r0 rig " +
                "(planner_grid_sampling: camera), but this scene has no cam_f0 (nuScenes' six-camera panorama has " +
                "another geometry): use planner_grid_sampling: metric");
  auto hwc = stitched_camera(s, W, H);
  std::vector<float> chw((size_t)3 * H * W);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c) chw[((size_t)c * H + y) * W + x] = hwc[((size_t)y * W + x) * 3 + c] / 255.0f;
  return chw;
}

std::array<float, 8> status_feature(const scene::Scene& s) {
  const auto& e = s.current();
  return status_layout::make((int)s.command, e.vx, e.vy, e.ax, e.ay);
}

std::vector<float> trajectory_target(const scene::Scene& s, int num_poses) {
  std::vector<float> out;
  for (auto& p : s.future_trajectory(num_poses)) out.push_back((float)p.x), out.push_back((float)p.y), out.push_back((float)p.heading);
  return out;
}

namespace {
struct LocalBox {
  Pose2 c;
  double l, w;
  scene::AgentType type;
};
std::vector<LocalBox> current_boxes(const scene::Scene& s) {
  std::vector<LocalBox> out;
  const scene::AgentFrame* f = s.agents_at(0.0);
  if (!f) return out;
  const Pose2 ego = s.current().rear_axle;
  for (auto& a : f->agents) out.push_back({geom::to_local(ego, a.box.center), a.box.length, a.box.width, a.type});
  return out;
}
}  // namespace

AgentTargets agent_targets(const scene::Scene& s, int n, double range) {
  AgentTargets t;
  t.states.assign((size_t)n * 5, 0.0f);
  t.labels.assign(n, 0);
  std::vector<std::array<float, 5>> v;
  for (auto& b : current_boxes(s)) {
    if (b.type != scene::AgentType::Vehicle) continue;
    if (!(b.c.x >= -range && b.c.x <= range && b.c.y >= -range && b.c.y <= range)) continue;
    v.push_back({(float)b.c.x, (float)b.c.y, (float)b.c.heading, (float)b.l, (float)b.w});
  }
  std::vector<size_t> idx(v.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::vector<double> d(v.size());
  for (size_t i = 0; i < v.size(); ++i) d[i] = std::hypot((double)v[i][0], (double)v[i][1]);
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return d[a] < d[b]; });
  for (size_t k = 0; k < idx.size() && (int)k < n; ++k) {
    for (int j = 0; j < 5; ++j) t.states[k * 5 + j] = v[idx[k]][j];
    t.labels[k] = 1;
  }
  return t;
}

namespace {
// Official _coords_to_pixel: coords / px + (0, cols / 2), astype(int32) (truncation toward zero).
std::vector<cv::Point> to_pixels(const std::vector<Vec2>& pts, const Pose2& ego, const FeatureSpec& sp) {
  std::vector<cv::Point> out;
  out.reserve(pts.size());
  for (auto& p : pts) {
    Vec2 l = geom::to_local(ego, p);
    const double px = l.x / sp.bev_pixel_m, py = l.y / sp.bev_pixel_m + sp.bev_cols / 2.0;
    out.push_back({(int)std::trunc(px), (int)std::trunc(py)});
  }
  return out;
}
std::vector<cv::Point> local_pixels(const std::vector<Vec2>& pts, const FeatureSpec& sp) {
  std::vector<cv::Point> out;
  for (auto& l : pts) out.push_back({(int)std::trunc(l.x / sp.bev_pixel_m), (int)std::trunc(l.y / sp.bev_pixel_m + sp.bev_cols / 2.0)});
  return out;
}
}  // namespace

std::vector<uint8_t> bev_semantic_map(const scene::Scene& s, const FeatureSpec& sp) {
  // Canvas: rows = lateral pixel (y), cols = forward pixel (x); transposed at the end.
  cv::Mat label = cv::Mat::zeros(sp.bev_cols, sp.bev_rows, CV_8U);
  const Pose2 ego = s.current().rear_axle;
  const double R = sp.bev_radius_m;
  geom::Geometry patch = geom::make_box(ego.x - R, ego.y - R, ego.x + R, ego.y + R);
  auto near = [&](const geom::Ring& r) { return r.size() >= 3 && geom::intersects(geom::make_polygon(r), patch); };
  auto paint_polys = [&](const std::vector<const geom::Ring*>& rings, uint8_t cls) {
    cv::Mat mask = cv::Mat::zeros(sp.bev_cols, sp.bev_rows, CV_8U);
    for (auto* r : rings) {
      if (!near(*r)) continue;
      std::vector<std::vector<cv::Point>> p{to_pixels(*r, ego, sp)};
      cv::fillPoly(mask, p, cv::Scalar(255));
    }
    label.setTo(cls, mask);
  };
  const auto& m = s.map;
  {
    std::vector<const geom::Ring*> r;
    for (auto& l : m.lanes) r.push_back(&l.polygon);
    for (auto& a : m.intersections) r.push_back(&a.polygon);
    paint_polys(r, 1);
  }
  {
    std::vector<const geom::Ring*> r;
    for (auto& a : m.walkways) r.push_back(&a.polygon);
    paint_polys(r, 2);
  }
  {
    cv::Mat mask = cv::Mat::zeros(sp.bev_cols, sp.bev_rows, CV_8U);
    auto line = [&](const geom::Ring& poly, const geom::Polyline& c) {
      if (c.size() < 2 || !near(poly)) return;
      std::vector<std::vector<cv::Point>> p{to_pixels(c, ego, sp)};
      cv::polylines(mask, p, false, cv::Scalar(255), 2);
    };
    for (auto& l : m.lanes) line(l.polygon, l.centerline);
    for (auto& l : m.lane_connectors) line(l.polygon, l.centerline);
    label.setTo(3, mask);
  }
  const auto boxes = current_boxes(s);
  auto paint_boxes = [&](auto pred, uint8_t cls) {
    cv::Mat mask = cv::Mat::zeros(sp.bev_cols, sp.bev_rows, CV_8U);
    for (auto& b : boxes) {
      if (!pred(b.type)) continue;
      auto c = geom::box_corners({b.c, b.l, b.w});
      std::vector<std::vector<cv::Point>> p{local_pixels({c[0], c[1], c[2], c[3], c[0]}, sp)};
      cv::fillPoly(mask, p, cv::Scalar(255));
    }
    label.setTo(cls, mask);
  };
  using T = scene::AgentType;
  paint_boxes([](T t) { return scene::is_static_type(t); }, 4);
  paint_boxes([](T t) { return t == T::Vehicle; }, 5);
  paint_boxes([](T t) { return t == T::Pedestrian; }, 6);
  cv::Mat out = label.t();  // rows = forward x, cols = lateral y
  return std::vector<uint8_t>(out.data, out.data + out.total());
}

std::string command_repeats_problem(const std::vector<int>& repeats) {
  if (repeats.size() != 4) return "expected 4 values (left, straight, right, unknown), got " + std::to_string(repeats.size());
  int kept = 0;
  for (int v : repeats) {
    if (v < 0 || v > 100) return "values must be in [0, 100], got " + std::to_string(v);
    kept += v;
  }
  return kept == 0 ? "all zero: no scene would be trained on" : "";
}

}  // namespace prix::data
