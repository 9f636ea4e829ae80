// Polylines: arc length, projection, interpolation, resampling, lateral offset. Frames: whatever
// frame the points are in; arc lengths in metres from the first vertex.
#pragma once
#include <vector>

#include "prix/geom/types.h"

namespace prix::geom {

// Cumulative arc length per vertex (first = 0).
std::vector<double> arc_lengths(const Polyline& line);
double length(const Polyline& line);

struct Projection {
  double s = 0;        // arc length of the nearest point (first segment on ties, as GEOS project)
  double distance = 0; // Euclidean distance to it
  double lateral = 0;  // signed: > 0 when the point is left of the line direction
  int segment = 0;     // index of the segment holding the nearest point
};
Projection project(const Polyline& line, const Vec2& p);

// Point / pose at arc length s (clamped to [0, length]); heading = direction of the segment.
Vec2 interpolate(const Polyline& line, double s);
Pose2 interpolate_pose(const Polyline& line, double s);

// Vertices every `step` metres from 0 to length (the last vertex always included).
Polyline resample(const Polyline& line, double step);

// Lateral offset (> 0 = left) using per-vertex normals averaged over adjacent segments.
Polyline offset(const Polyline& line, double d);

// Per-vertex headings: direction to the next vertex, the last copies the previous (nuPlan
// baseline-path convention).
std::vector<double> vertex_headings(const Polyline& line);

Polyline reversed(const Polyline& line);

}  // namespace prix::geom
