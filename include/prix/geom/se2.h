// SE(2) transforms and oriented-box corners, exactly as navsim-scoring spec §0 / §0.1.
// Global -> local for pose p relative to origin o:
//   dx = p.x - o.x, dy = p.y - o.y; x' = cos(o.h) dx + sin(o.h) dy; y' = -sin(o.h) dx + cos(o.h) dy;
//   h' = wrap(p.h - o.h).
// Local -> global: x = o.x + cos(o.h) x' - sin(o.h) y'; y = o.y + sin(o.h) x' + cos(o.h) y';
//   h = wrap(o.h + h').
#pragma once
#include <array>

#include "prix/geom/types.h"

namespace prix::geom {

Pose2 to_local(const Pose2& origin, const Pose2& p);
Vec2 to_local(const Pose2& origin, const Vec2& p);
Pose2 to_global(const Pose2& origin, const Pose2& local);
Vec2 to_global(const Pose2& origin, const Vec2& local);
// Rotates a free vector (velocity) by -origin.heading / +origin.heading.
Vec2 rotate_to_local(const Pose2& origin, const Vec2& v);
Vec2 rotate_to_global(const Pose2& origin, const Vec2& v);

// Corners in nuPlan order FL, RL, RR, FR (spec §0.1 formula: c + lat*(cos(h+pi/2), sin(h+pi/2))
// + lon*(cos h, sin h)).
std::array<Vec2, 4> box_corners(const OrientedBox& b);
Ring box_ring(const OrientedBox& b);  // FL, RL, RR, FR (open ring)

// Box of the nuPlan Pacifica from a rear-axle pose (centre 1.461 m ahead of the rear axle).
OrientedBox ego_box(const Pose2& rear_axle);

inline double dot(const Vec2& a, const Vec2& b) { return a.x * b.x + a.y * b.y; }
inline double cross(const Vec2& a, const Vec2& b) { return a.x * b.y - a.y * b.x; }
inline Vec2 operator+(const Vec2& a, const Vec2& b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(const Vec2& a, const Vec2& b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(double s, const Vec2& a) { return {s * a.x, s * a.y}; }
inline double norm(const Vec2& a) { return std::hypot(a.x, a.y); }
inline double dist(const Vec2& a, const Vec2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

}  // namespace prix::geom
