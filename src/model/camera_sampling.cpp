#include "prix/model/camera_sampling.h"

#include <torch/torch.h>

#include <cmath>

namespace prix::model {

namespace {
// The nominal rig (camera_sampling.h), in the 1920x1080 frame of each camera.
constexpr double kF = 1545.0, kCx = 960.0, kCy = 540.0;
constexpr double kHeight = 1.62, kPitchRad = 1.0 * M_PI / 180.0;
constexpr double kTopCut = 28.0;     // rows cut at the top (and bottom): 1024 rows remain
constexpr double kSideCut = 416.0;   // columns cut on both sides of l0 and r0: 1088 remain
constexpr double kRows = 1080.0 - 2 * kTopCut;
constexpr double kSideCols = 1920.0 - 2 * kSideCut;
constexpr double kCols = 2 * kSideCols + 1920.0;  // 4096
constexpr double kOutside = 3.0;                  // a grid_sample coordinate that reads zeros

struct Pinhole {
  torch::Tensor u, v, z;  // pixel (continuous, pixel i spans [i, i+1)) and depth
};

Pinhole project(const torch::Tensor& x, const torch::Tensor& y, double tx, double ty, double yaw_deg) {
  const double ps = std::sin(kPitchRad), pc = std::cos(kPitchRad);
  const double ys = std::sin(yaw_deg * M_PI / 180.0), yc = std::cos(yaw_deg * M_PI / 180.0);
  // Camera axes in the ego frame (x forward, y left, z up): forward f, right r, down d = f x r.
  const double f[3] = {pc * yc, pc * ys, -ps}, r[3] = {ys, -yc, 0.0}, d[3] = {-ps * yc, -ps * ys, -pc};
  auto qx = x - tx, qy = y - ty;
  const double qz = -kHeight;
  auto xc = qx * r[0] + qy * r[1];
  auto yc_ = qx * d[0] + qy * d[1] + qz * d[2];
  auto zc = qx * f[0] + qy * f[1] + qz * f[2];
  auto zs = zc.clamp_min(1e-3);
  return {kF * xc / zs + kCx + 0.5, kF * yc_ / zs + kCy + 0.5, zc};
}
}  // namespace

torch::Tensor stitched_image_coords(const torch::Tensor& points, int64_t grid_rows) {
  TORCH_CHECK(grid_rows > 0, "stitched_image_coords: grid_rows must be positive");
  TORCH_CHECK(points.size(-1) >= 2, "stitched_image_coords: points must be [...,2], got ", points.sizes());
  auto x = points.select(-1, 0), y = points.select(-1, 1);
  const Pinhole l = project(x, y, 1.60, 0.45, 55.0), c = project(x, y, 1.70, 0.0, 0.0), r = project(x, y, 1.60, -0.45, -55.0);
  constexpr double kMinDepth = 0.1;
  // The front camera where it sees the point; otherwise the side camera on the point's side, its
  // column clamped at the seam with f0 (the ~4 deg wedge between the crops), out of view beyond
  // its outer edge or behind it.
  auto front = (c.z > kMinDepth) & (c.u >= 0) & (c.u < 1920.0);
  auto l_col = l.u.clamp_max(kSideCut + kSideCols) - kSideCut;             // [., 1088]
  auto r_col = r.u.clamp_min(kSideCut) - kSideCut + kSideCols + 1920.0;    // [3008, .]
  auto l_seen = (l.z > kMinDepth) & (l.u >= kSideCut);
  auto r_seen = (r.z > kMinDepth) & (r.u < kSideCut + kSideCols);
  auto left = y > 0;
  auto col = torch::where(front, c.u + kSideCols, torch::where(left, l_col, r_col));
  auto row = torch::where(front, c.v, torch::where(left, l.v, r.v)) - kTopCut;
  auto seen = front | (left & l_seen) | (~left & r_seen);
  auto u = torch::where(seen, 2.0 * col / kCols - 1.0, torch::full_like(col, kOutside));
  const double edge = 1.0 - 1.0 / (double)grid_rows;  // the outer rows' centres
  auto v = (2.0 * row / kRows - 1.0).clamp(-edge, edge);
  return torch::stack({u, v}, -1);
}

}  // namespace prix::model
