// Plain 2-D geometry value types shared by every area (no GEOS, no torch). Frames and units:
// metres and radians; heading counter-clockwise from +x.
#pragma once
#include <cmath>
#include <vector>

namespace prix::geom {

struct Vec2 {
  double x = 0, y = 0;
};

// SE(2) pose: position + heading.
struct Pose2 {
  double x = 0, y = 0, heading = 0;
};

using Polyline = std::vector<Vec2>;  // open, in driving direction
using Ring = std::vector<Vec2>;      // polygon outer ring, open or closed, no holes

// Oriented box: centre pose, full length (along heading) and width.
struct OrientedBox {
  Pose2 center;
  double length = 0, width = 0;
};

// atan2(sin a, cos a): wraps into (-pi, pi].
inline double wrap_angle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

}  // namespace prix::geom
