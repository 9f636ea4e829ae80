#include "prix/eval/nuscenes.h"

#include <cmath>

#include "prix/eval/geos.h"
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
