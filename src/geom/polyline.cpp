#include "prix/geom/polyline.h"

#include <algorithm>
#include <cmath>

#include "prix/geom/se2.h"

namespace prix::geom {

std::vector<double> arc_lengths(const Polyline& l) {
  std::vector<double> s(l.size(), 0.0);
  for (size_t i = 1; i < l.size(); ++i) s[i] = s[i - 1] + dist(l[i - 1], l[i]);
  return s;
}
double length(const Polyline& l) {
  double s = 0;
  for (size_t i = 1; i < l.size(); ++i) s += dist(l[i - 1], l[i]);
  return s;
}

Projection project(const Polyline& l, const Vec2& p) {
  Projection best;
  if (l.empty()) return best;
  if (l.size() == 1) {
    best.distance = dist(l[0], p);
    return best;
  }
  double acc = 0, bd = 1e300;
  for (size_t i = 0; i + 1 < l.size(); ++i) {
    const Vec2 a = l[i], d = l[i + 1] - l[i];
    const double L2 = dot(d, d), L = std::sqrt(L2);
    double t = L2 > 0 ? dot(p - a, d) / L2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    const Vec2 q = a + t * d;
    const double dd = dist(p, q);
    if (dd < bd) {
      bd = dd;
      best.s = acc + t * L;
      best.distance = dd;
      best.segment = (int)i;
      const double cr = cross(d, p - a);
      best.lateral = cr >= 0 ? dd : -dd;
    }
    acc += L;
  }
  return best;
}

namespace {
// Segment index and fraction at arc length s.
void locate(const Polyline& l, double s, size_t& seg, double& t) {
  double acc = 0;
  for (size_t i = 0; i + 1 < l.size(); ++i) {
    const double L = dist(l[i], l[i + 1]);
    if (s <= acc + L || i + 2 == l.size()) {
      seg = i;
      t = L > 0 ? std::clamp((s - acc) / L, 0.0, 1.0) : 0.0;
      return;
    }
    acc += L;
  }
  seg = 0;
  t = 0;
}
}  // namespace

Vec2 interpolate(const Polyline& l, double s) {
  if (l.empty()) return {};
  if (l.size() == 1) return l[0];
  size_t i;
  double t;
  locate(l, s, i, t);
  return l[i] + t * (l[i + 1] - l[i]);
}
Pose2 interpolate_pose(const Polyline& l, double s) {
  if (l.size() < 2) return l.empty() ? Pose2{} : Pose2{l[0].x, l[0].y, 0};
  size_t i;
  double t;
  locate(l, s, i, t);
  const Vec2 p = l[i] + t * (l[i + 1] - l[i]);
  return {p.x, p.y, std::atan2(l[i + 1].y - l[i].y, l[i + 1].x - l[i].x)};
}

Polyline resample(const Polyline& l, double step) {
  if (l.size() < 2) return l;
  const double L = length(l);
  Polyline out;
  const int n = std::max(1, (int)std::ceil(L / step - 1e-9));
  for (int k = 0; k < n; ++k) out.push_back(interpolate(l, k * step));
  out.push_back(l.back());
  return out;
}

Polyline offset(const Polyline& l, double d) {
  Polyline out;
  const size_t n = l.size();
  if (n < 2) return l;
  for (size_t i = 0; i < n; ++i) {
    Vec2 t{0, 0};
    if (i > 0) {
      Vec2 a = l[i] - l[i - 1];
      double L = norm(a);
      if (L > 0) t = t + (1.0 / L) * a;
    }
    if (i + 1 < n) {
      Vec2 a = l[i + 1] - l[i];
      double L = norm(a);
      if (L > 0) t = t + (1.0 / L) * a;
    }
    double L = norm(t);
    if (L > 0) t = (1.0 / L) * t;
    out.push_back({l[i].x - d * t.y, l[i].y + d * t.x});
  }
  return out;
}

std::vector<double> vertex_headings(const Polyline& l) {
  std::vector<double> h(l.size(), 0.0);
  for (size_t i = 0; i + 1 < l.size(); ++i) h[i] = std::atan2(l[i + 1].y - l[i].y, l[i + 1].x - l[i].x);
  if (l.size() >= 2) h.back() = h[l.size() - 2];
  return h;
}

Polyline reversed(const Polyline& l) { return Polyline(l.rbegin(), l.rend()); }

}  // namespace prix::geom
