#include "prix/model/camera_sampling.h"

#include <torch/torch.h>

#include <cmath>

#include "prix/scene/front_rig.h"

namespace prix::model {

namespace {
namespace rig = scene::front_rig;
// The stitched image (camera_sampling.h) in full-resolution pixels: l0 | f0 | r0 after the crop.
constexpr double kRows = rig::kHeightPx - 2 * rig::kCropRowsPx;       // 1024
constexpr double kSideCols = rig::kWidthPx - 2 * rig::kSideCropColsPx;  // 1088
constexpr double kCols = 2 * kSideCols + rig::kWidthPx;                 // 4096
constexpr double kOutside = 3.0;                                        // a grid_sample coordinate that reads zeros

struct Pinhole {
  torch::Tensor u, v, z;  // pixel (continuous, pixel i spans [i, i+1)) and depth
};

Pinhole project(const torch::Tensor& x, const torch::Tensor& y, const rig::Mount& m) {
  const double pitch = rig::kPitchDownDeg * M_PI / 180.0;
  const double ps = std::sin(pitch), pc = std::cos(pitch);
  const double ys = std::sin(m.yaw_deg * M_PI / 180.0), yc = std::cos(m.yaw_deg * M_PI / 180.0);
  // Camera axes in the ego frame (x forward, y left, z up): forward f, right r, down d = f x r.
  const double f[3] = {pc * yc, pc * ys, -ps}, r[3] = {ys, -yc, 0.0}, d[3] = {-ps * yc, -ps * ys, -pc};
  auto qx = x - m.x, qy = y - m.y;
  const double qz = -m.z;  // the point is on the ground
  auto xc = qx * r[0] + qy * r[1];
  auto yc_ = qx * d[0] + qy * d[1] + qz * d[2];
  auto zc = qx * f[0] + qy * f[1] + qz * f[2];
  auto zs = zc.clamp_min(1e-3);
  return {rig::kFocalPx * xc / zs + rig::kCxPx + 0.5, rig::kFocalPx * yc_ / zs + rig::kCyPx + 0.5, zc};
}
}  // namespace

torch::Tensor stitched_image_coords(const torch::Tensor& points, int64_t grid_rows) {
  TORCH_CHECK(grid_rows > 0, "stitched_image_coords: grid_rows must be positive");
  TORCH_CHECK(points.size(-1) >= 2, "stitched_image_coords: points must be [...,2], got ", points.sizes());
  auto x = points.select(-1, 0), y = points.select(-1, 1);
  const Pinhole l = project(x, y, rig::kMounts[0]), c = project(x, y, rig::kMounts[1]), r = project(x, y, rig::kMounts[2]);
  constexpr double kMinDepth = 0.1;
  // The front camera where it sees the point; otherwise the side camera on the point's side, its
  // column clamped at the seam with f0 (the ~4 deg wedge between the crops), out of view beyond
  // its outer edge or behind it.
  constexpr double kCut = rig::kSideCropColsPx;
  auto front = (c.z > kMinDepth) & (c.u >= 0) & (c.u < rig::kWidthPx);
  auto l_col = l.u.clamp_max(kCut + kSideCols) - kCut;                       // [., 1088]
  auto r_col = r.u.clamp_min(kCut) - kCut + kSideCols + rig::kWidthPx;       // [3008, .]
  auto l_seen = (l.z > kMinDepth) & (l.u >= kCut);
  auto r_seen = (r.z > kMinDepth) & (r.u < kCut + kSideCols);
  auto left = y > 0;
  auto col = torch::where(front, c.u + kSideCols, torch::where(left, l_col, r_col));
  auto row = torch::where(front, c.v, torch::where(left, l.v, r.v)) - rig::kCropRowsPx;
  auto seen = front | (left & l_seen) | (~left & r_seen);
  auto u = torch::where(seen, 2.0 * col / kCols - 1.0, torch::full_like(col, kOutside));
  const double edge = 1.0 - 1.0 / (double)grid_rows;  // the outer rows' centres
  auto v = (2.0 * row / kRows - 1.0).clamp(-edge, edge);
  return torch::stack({u, v}, -1);
}

}  // namespace prix::model
