#include "prix/eval/nuscenes.h"

#include <cmath>

#include "prix/geom/geos.h"
#include "prix/eval/metric_cache.h"

namespace prix::eval {
namespace {
constexpr double kEgoLength = 4.084, kEgoWidth = 1.85;

// Ego rectangles along a trajectory with SparseDrive's heading rule and 0.5 m forward offset.
std::vector<geos::Geom> ego_boxes(const std::vector<geom::Vec2>& P) {
  std::vector<double> psi(6);
  double d = std::hypot(P[5].x - P[0].x, P[5].y - P[0].y);
  for (int t = 0; t < 6; ++t) {
    if (d < 0.5) {
      psi[t] = M_PI / 2.0;
      continue;
    }
    geom::Vec2 prev = t == 0 ? geom::Vec2{0, 0} : P[t - 1];
    geom::Vec2 next = t == 5 ? P[5] : P[t + 1];
    if (t == 5) prev = P[4];
    psi[t] = std::atan2(next.y - prev.y, next.x - prev.x);
  }
  std::vector<geos::Geom> out;
  for (int t = 0; t < 6; ++t) {
    geom::Pose2 c{P[t].x + 0.5 * std::cos(psi[t]), P[t].y + 0.5 * std::sin(psi[t]), psi[t]};
    out.push_back(geos::polygon(box_corners(c, kEgoLength, kEgoWidth)));
  }
  return out;
}
// Float32 round trip: the released evaluators see float32 trajectories.
std::vector<geom::Vec2> f32(const std::vector<geom::Vec2>& v) {
  std::vector<geom::Vec2> o(v);
  for (auto& p : o) {
    p.x = static_cast<float>(p.x);
    p.y = static_cast<float>(p.y);
  }
  return o;
}
}  // namespace

NuscSample sparsedrive_sample(const NuscCase& c) {
  NuscSample s;
  for (int m : c.gt_mask)
    if (m != 1) return s;
  s.evaluated = true;
  auto pred = f32(c.pred);
  // GT is stored as float32 per-step offsets and cumulatively summed in float32.
  std::vector<geom::Vec2> gt(6);
  {
    float cx = 0, cy = 0, px = 0, py = 0;
    for (int t = 0; t < 6; ++t) {
      float ox = static_cast<float>(c.gt[t].x - (t ? c.gt[t - 1].x : 0.0));
      float oy = static_cast<float>(c.gt[t].y - (t ? c.gt[t - 1].y : 0.0));
      cx += ox;
      cy += oy;
      gt[t] = {cx, cy};
    }
    (void)px;
    (void)py;
  }
  for (int t = 0; t < 6; ++t) {  // torch float32: ((p - g)^2).sum().sqrt()
    float dx = static_cast<float>(pred[t].x) - static_cast<float>(gt[t].x);
    float dy = static_cast<float>(pred[t].y) - static_cast<float>(gt[t].y);
    s.l2[t] = std::sqrt(dx * dx + dy * dy);
  }
  auto pb = ego_boxes(pred), gb = ego_boxes(gt);
  for (int t = 0; t < 6; ++t) {
    bool pc = false, gc = false;
    for (auto& a : c.agents)
      for (auto& b : a.boxes) {
        if (b.t != t + 1 || b.num_lidar_pts <= 0) continue;
        geos::Geom ob = geos::polygon(box_corners({b.x, b.y, b.yaw}, b.length, b.width));
        if (!pc && geos::intersects(pb[t].get(), ob.get())) pc = true;
        if (!gc && geos::intersects(gb[t].get(), ob.get())) gc = true;
      }
    s.gt_col[t] = gc;
    s.col[t] = pc && !gc;
  }
  return s;
}

NuscSummary summarize(const std::vector<NuscSample>& samples) {
  NuscSummary r;
  for (auto& s : samples) {
    if (!s.evaluated) continue;
    ++r.evaluated_samples;
    for (int t = 0; t < 6; ++t) {
      r.l2_per_step[t] += s.l2[t];
      r.col_per_step[t] += s.col[t];
      r.gt_col_per_step[t] += s.gt_col[t];
    }
  }
  if (r.evaluated_samples == 0) return r;
  double n = r.evaluated_samples;
  for (int t = 0; t < 6; ++t) {
    r.l2_per_step[t] /= n;
    r.col_per_step[t] = r.col_per_step[t] / n * 100.0;
    r.gt_col_per_step[t] = r.gt_col_per_step[t] / n * 100.0;
  }
  auto cum = [](const std::array<double, 6>& v, std::array<double, 6>& c) {
    double s = 0;
    for (int t = 0; t < 6; ++t) {
      s += v[t];
      c[t] = s / (t + 1);
    }
  };
  cum(r.l2_per_step, r.l2_cumulative);
  cum(r.col_per_step, r.col_cumulative);
  cum(r.gt_col_per_step, r.gt_col_cumulative);
  r.l2_1s = r.l2_cumulative[1];
  r.l2_2s = r.l2_cumulative[3];
  r.l2_3s = r.l2_cumulative[5];
  r.l2_avg = (r.l2_1s + r.l2_2s + r.l2_3s) / 3.0;
  r.col_1s = r.col_cumulative[1];
  r.col_2s = r.col_cumulative[3];
  r.col_3s = r.col_cumulative[5];
  r.col_avg = (r.col_1s + r.col_2s + r.col_3s) / 3.0;
  r.gt_col_1s = r.gt_col_cumulative[1];
  r.gt_col_2s = r.gt_col_cumulative[3];
  r.gt_col_3s = r.gt_col_cumulative[5];
  r.gt_col_avg = (r.gt_col_1s + r.gt_col_2s + r.gt_col_3s) / 3.0;
  return r;
}

}  // namespace prix::eval

// ---------------------------------------------------------------------------------------------
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

namespace prix::eval {
namespace {
constexpr int kGrid = 200;
constexpr double kRes = 0.5;
constexpr double kStart = -49.75;  // first cell centre

// skimage.draw.polygon: cells (r, c) whose integer coordinates pass the crossing test.
std::vector<std::pair<int, int>> sk_polygon(const std::vector<double>& vr, const std::vector<double>& vc) {
  double minr = *std::min_element(vr.begin(), vr.end()), maxr = *std::max_element(vr.begin(), vr.end());
  double minc = *std::min_element(vc.begin(), vc.end()), maxc = *std::max_element(vc.begin(), vc.end());
  int r0 = static_cast<int>(std::max(0.0, minr)), r1 = static_cast<int>(std::ceil(maxr));
  int c0 = static_cast<int>(std::max(0.0, minc)), c1 = static_cast<int>(std::ceil(maxc));
  std::vector<std::pair<int, int>> out;
  const size_t n = vr.size();
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c) {
      bool in = false;
      size_t j = n - 1;
      for (size_t i = 0; i < n; ++i) {
        double yi = vr[i], yj = vr[j], xi = vc[i], xj = vc[j];
        if (((yi <= r && r < yj) || (yj <= r && r < yi)) && (c < (xj - xi) * (r - yi) / (yj - yi) + xi)) in = !in;
        j = i;
      }
      if (in) out.push_back({r, c});
    }
  return out;
}

const std::set<std::string>& vad_classes() {
  static const std::set<std::string> s = {
      "human.pedestrian.adult", "human.pedestrian.child", "human.pedestrian.construction_worker",
      "human.pedestrian.police_officer", "vehicle.bicycle", "vehicle.bus.bendy", "vehicle.bus.rigid", "vehicle.car",
      "vehicle.construction", "vehicle.motorcycle", "vehicle.trailer", "vehicle.truck"};
  return s;
}

// VAD's _get_poly_region_in_image + cv2.fillPoly on a [row][col] grid.
void vad_fill(cv::Mat& grid, double x, double y, double yaw, double length, double width) {
  double c = std::cos(yaw), s = std::sin(yaw);
  const double lx[4] = {length / 2, -length / 2, -length / 2, length / 2};
  const double ly[4] = {width / 2, width / 2, -width / 2, -width / 2};
  std::vector<cv::Point> pts;
  for (int i = 0; i < 4; ++i) {
    double px = c * lx[i] - s * ly[i] + x, py = s * lx[i] + c * ly[i] + y;
    double u = (px - kStart + kRes / 2.0) / kRes, v = (-py - kStart + kRes / 2.0) / kRes;
    pts.push_back(cv::Point(static_cast<int>(std::nearbyint(u)), static_cast<int>(std::nearbyint(v))));
  }
  cv::fillPoly(grid, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(1));
}

// The ego footprint cells (rows = forward index, cols = side index), computed once.
const std::vector<std::pair<int, int>>& vad_ego_cells() {
  static const std::vector<std::pair<int, int>> cells = [] {
    const double H = 4.084, W = 1.85;
    double fwd[4] = {-H / 2. + 0.5, H / 2. + 0.5, H / 2. + 0.5, -H / 2. + 0.5};
    double side[4] = {W / 2., W / 2., -W / 2., -W / 2.};
    std::vector<double> vr(4), vc(4);
    for (int i = 0; i < 4; ++i) {
      // pts = (pts - bx) / dx, then columns swapped: col0 = side, col1 = fwd; polygon(pts[:,1], pts[:,0])
      vr[i] = (fwd[i] - kStart) / kRes;
      vc[i] = (side[i] - kStart) / kRes;
    }
    return sk_polygon(vr, vc);
  }();
  return cells;
}

std::array<bool, 6> vad_box_collisions(const std::vector<geom::Vec2>& traj, const std::vector<cv::Mat>& seg,
                                       bool stp3 = false) {
  std::array<bool, 6> col{};
  for (int t = 0; t < 6; ++t) {
    float ty = static_cast<float>(traj[t].y) / 0.5f, tx = static_cast<float>(traj[t].x) / 0.5f;
    if (stp3) tx = -static_cast<float>(traj[t].x) / 0.5f;  // ST-P3 negates x first
    for (auto& [fr, sc] : vad_ego_cells()) {
      double a0 = static_cast<double>(ty) + fr, a1 = static_cast<double>(tx) + sc;
      int r = stp3 ? static_cast<int>(a0) : static_cast<int>(kGrid - a0), c = static_cast<int>(a1);
      r = std::clamp(r, 0, kGrid - 1);
      c = std::clamp(c, 0, kGrid - 1);
      if (seg[t].at<float>(r, c) > 0) {
        col[t] = true;
        break;
      }
    }
  }
  return col;
}

std::vector<geom::Vec2> gt_float32(const NuscCase& c) {
  std::vector<geom::Vec2> gt(6);
  float cx = 0, cy = 0;
  for (int t = 0; t < 6; ++t) {
    cx += static_cast<float>(c.gt[t].x - (t ? c.gt[t - 1].x : 0.0));
    cy += static_cast<float>(c.gt[t].y - (t ? c.gt[t - 1].y : 0.0));
    gt[t] = {cx, cy};
  }
  return gt;
}

void grid_metrics(const NuscCase& c, const std::vector<cv::Mat>& seg, NuscGridSample& s, bool stp3 = false) {
  auto pred = f32(c.pred);
  auto gt = gt_float32(c);
  auto gcol = vad_box_collisions(gt, seg, stp3);
  auto pcol = vad_box_collisions(pred, seg, stp3);
  std::array<double, 6> box{}, center{}, l2{};
  for (int t = 0; t < 6; ++t) {
    float dx = static_cast<float>(pred[t].x) - static_cast<float>(gt[t].x);
    float dy = static_cast<float>(pred[t].y) - static_cast<float>(gt[t].y);
    l2[t] = std::sqrt(dx * dx + dy * dy);
    box[t] = (pcol[t] && !gcol[t]) ? 1.0 : 0.0;
    // obj_col: the single cell at the waypoint (VAD's index formula, kept as released).
    long xi = static_cast<long>((24.875f - static_cast<float>(pred[t].y)) / 0.5f);
    long yi = static_cast<long>((24.875f + static_cast<float>(pred[t].x)) / 0.5f);
    if (stp3) {  // row = forward index, column = left index
      xi = static_cast<long>((static_cast<float>(pred[t].y) + 49.75f) / 0.5f);
      yi = static_cast<long>((-static_cast<float>(pred[t].x) + 49.75f) / 0.5f);
    }
    if (xi >= 0 && xi < kGrid && yi >= 0 && yi < kGrid && !gcol[t]) center[t] = seg[t].at<float>(xi, yi) > 0 ? 1.0 : 0.0;
  }
  for (int k = 0; k < 3; ++k) {
    int n = 2 * (k + 1);
    double a = 0, b = 0, cc = 0;
    for (int t = 0; t < n; ++t) a += l2[t], b += box[t], cc += center[t];
    s.l2[k] = a / n;
    s.col[k] = b / n;
    s.center_col[k] = cc / n;
  }
  for (int t = 0; t < 6; ++t) s.occupied[t] = cv::countNonZero(seg[t]);
}
}  // namespace

NuscGridSample vad_sample(const NuscCase& c) {
  NuscGridSample s;
  s.evaluated = true;
  for (int m : c.gt_mask)
    if (m != 1) s.evaluated = false;
  std::vector<cv::Mat> seg(6);
  for (auto& m : seg) m = cv::Mat::zeros(kGrid, kGrid, CV_32F);
  for (auto& a : c.agents) {
    const NuscBox* b0 = nullptr;
    std::vector<const NuscBox*> fut;
    for (auto& b : a.boxes) {
      if (b.t == 0) b0 = &b;
      if (b.t > 0) fut.push_back(&b);
    }
    if (!b0) continue;
    if (b0->num_lidar_pts + b0->num_radar_pts <= 0) continue;
    if (!(b0->x > -15 && b0->x < 15 && b0->y > -30 && b0->y < 30)) continue;
    // mmdet3d NameMapping (10 detection classes) decides what survives the pipeline; only the
    // human / vehicle category indices among them are drawn.
    bool mapped = vad_classes().count(a.category) || a.category == "movable_object.barrier" ||
                  a.category == "movable_object.trafficcone";
    if (!mapped) continue;
    ++s.agents;
    if (!vad_classes().count(a.category)) continue;
    std::sort(fut.begin(), fut.end(), [](auto* p, auto* q) { return p->t < q->t; });
    float px = static_cast<float>(b0->x), py = static_cast<float>(b0->y);
    double yaw = b0->yaw, prev_yaw = b0->yaw;
    double prevx = b0->x, prevy = b0->y;
    for (size_t k = 0; k < fut.size() && k < 6; ++k) {
      px += static_cast<float>(fut[k]->x - prevx);
      py += static_cast<float>(fut[k]->y - prevy);
      yaw += geom::wrap_angle(fut[k]->yaw - prev_yaw);
      prevx = fut[k]->x, prevy = fut[k]->y, prev_yaw = fut[k]->yaw;
      vad_fill(seg[k], px, py, yaw, b0->length, b0->width);
    }
  }
  if (s.evaluated) grid_metrics(c, seg, s);
  return s;
}

namespace {
// ST-P3's _get_poly_region_in_image on ego-frame boxes (x_e = y, y_e = -x, yaw_e = yaw - pi/2):
// skipped unless the whole box lies inside the grid; row = forward index, column = left index.
void stp3_fill(cv::Mat& grid, const NuscBox& b) {
  double xe = b.y, ye = -b.x, yaw = b.yaw - M_PI / 2.0;
  double c = std::cos(yaw), s = std::sin(yaw);
  const double lx[4] = {b.length / 2, b.length / 2, -b.length / 2, -b.length / 2};
  const double ly[4] = {-b.width / 2, b.width / 2, b.width / 2, -b.width / 2};
  double px[4], py[4];
  for (int i = 0; i < 4; ++i) {
    px[i] = c * lx[i] - s * ly[i] + xe;
    py[i] = s * lx[i] + c * ly[i] + ye;
  }
  double mnx = *std::min_element(px, px + 4), mxx = *std::max_element(px, px + 4);
  double mny = *std::min_element(py, py + 4), mxy = *std::max_element(py, py + 4);
  if (!(-50.0 <= mnx && mxx <= 50.0 && -50.0 <= mny && mxy <= 50.0)) return;
  std::vector<cv::Point> pts;
  for (int i = 0; i < 4; ++i) {
    int row = static_cast<int>(std::nearbyint((px[i] - kStart + kRes / 2.0) / kRes));
    int col = static_cast<int>(std::nearbyint((py[i] - kStart + kRes / 2.0) / kRes));
    pts.push_back(cv::Point(col, row));
  }
  cv::fillPoly(grid, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(1));
}
}  // namespace

NuscGridSample stp3_sample(const NuscCase& c) {
  NuscGridSample s;
  for (int m : c.gt_mask)
    if (m != 1) return s;
  if (c.history_frames != 2) return s;
  s.evaluated = true;
  std::set<std::string> registered;
  for (auto& a : c.agents) {
    bool cls = a.category.find("vehicle") != std::string::npos || a.category.find("human") != std::string::npos;
    if (!cls) continue;
    for (auto& b : a.boxes)
      if (b.t <= 0 && b.t >= -2 && b.visibility != 1) registered.insert(a.id);
  }
  std::vector<cv::Mat> seg(6);
  for (auto& m : seg) m = cv::Mat::zeros(kGrid, kGrid, CV_32F);
  for (auto& a : c.agents) {
    if (!registered.count(a.id)) continue;
    ++s.agents;
    for (auto& b : a.boxes)
      if (b.t >= 1 && b.t <= 6) stp3_fill(seg[b.t - 1], b);
  }
  grid_metrics(c, seg, s, true);
  return s;
}

NuscGridSummary summarize_grid(const std::vector<NuscGridSample>& v) {
  NuscGridSummary r;
  std::array<double, 3> l2{}, col{}, cc{};
  for (auto& s : v) {
    if (!s.evaluated) continue;
    ++r.evaluated_samples;
    for (int k = 0; k < 3; ++k) l2[k] += s.l2[k], col[k] += s.col[k], cc[k] += s.center_col[k];
  }
  if (!r.evaluated_samples) return r;
  double n = r.evaluated_samples;
  r.l2_1s = l2[0] / n, r.l2_2s = l2[1] / n, r.l2_3s = l2[2] / n;
  r.col_1s = 100 * col[0] / n, r.col_2s = 100 * col[1] / n, r.col_3s = 100 * col[2] / n;
  r.center_col_1s = 100 * cc[0] / n, r.center_col_2s = 100 * cc[1] / n, r.center_col_3s = 100 * cc[2] / n;
  r.l2_avg = (r.l2_1s + r.l2_2s + r.l2_3s) / 3;
  r.col_avg = (r.col_1s + r.col_2s + r.col_3s) / 3;
  r.center_col_avg = (r.center_col_1s + r.center_col_2s + r.center_col_3s) / 3;
  return r;
}

}  // namespace prix::eval
