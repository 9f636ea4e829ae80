#include "prix/geom/se2.h"

#include "prix/geom/vehicle.h"

#include <cmath>

namespace prix::geom {

Pose2 to_local(const Pose2& o, const Pose2& p) {
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  const double dx = p.x - o.x, dy = p.y - o.y;
  return {c * dx + s * dy, -s * dx + c * dy, wrap_angle(p.heading - o.heading)};
}
Vec2 to_local(const Pose2& o, const Vec2& p) {
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  const double dx = p.x - o.x, dy = p.y - o.y;
  return {c * dx + s * dy, -s * dx + c * dy};
}
Pose2 to_global(const Pose2& o, const Pose2& l) {
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  return {o.x + c * l.x - s * l.y, o.y + s * l.x + c * l.y, wrap_angle(o.heading + l.heading)};
}
Vec2 to_global(const Pose2& o, const Vec2& l) {
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  return {o.x + c * l.x - s * l.y, o.y + s * l.x + c * l.y};
}
Vec2 rotate_to_local(const Pose2& o, const Vec2& v) {
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  return {c * v.x + s * v.y, -s * v.x + c * v.y};
}
Vec2 rotate_to_global(const Pose2& o, const Vec2& v) {
  const double c = std::cos(o.heading), s = std::sin(o.heading);
  return {c * v.x - s * v.y, s * v.x + c * v.y};
}

std::array<Vec2, 4> box_corners(const OrientedBox& b) {
  const double h = b.center.heading, hl = h + M_PI / 2.0;
  const double hlen = b.length / 2.0, hwid = b.width / 2.0;
  const double lon[4] = {hlen, -hlen, -hlen, hlen}, lat[4] = {hwid, hwid, -hwid, -hwid};
  std::array<Vec2, 4> out;
  for (int i = 0; i < 4; ++i)
    out[i] = {b.center.x + (lat[i] * std::cos(hl) + lon[i] * std::cos(h)),
              b.center.y + (lat[i] * std::sin(hl) + lon[i] * std::sin(h))};
  return out;
}
Ring box_ring(const OrientedBox& b) {
  auto c = box_corners(b);
  return Ring(c.begin(), c.end());
}

OrientedBox ego_box(const Pose2& ra) {
  constexpr double kToCenter = kPacifica.rear_axle_to_center_m();
  OrientedBox b;
  b.center = {ra.x + kToCenter * std::cos(ra.heading), ra.y + kToCenter * std::sin(ra.heading), ra.heading};
  b.length = kPacifica.length_m();
  b.width = kPacifica.width_m;
  return b;
}

}  // namespace prix::geom
