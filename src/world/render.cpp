#include "prix/world/render.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "prix/core/hash.h"
#include "prix/geom/polygon.h"
#include "prix/geom/polyline.h"
#include "prix/scene/front_rig.h"
#include "prix/geom/se2.h"

namespace prix::world {

using geom::Polyline;
using geom::Pose2;
using geom::Vec2;

namespace {

struct V3 {
  double x, y, z;
};
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
double dot3(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 cross3(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

struct Rgb {
  double r, g, b;
};
Rgb mix(Rgb a, Rgb b, double t) { return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t}; }
Rgb scale(Rgb a, double s) { return {a.r * s, a.g * s, a.b * s}; }

struct Weather {
  Rgb sky_top, sky_horizon, fog;
  double fog_dist = 1e9;   // metres: weight = 1 - exp(-d / fog_dist)
  double ambient = 1.0;    // global light
  bool night = false, rain = false, snow = false;
  Rgb ground, road, walk, kerb, carpark, marking_white, marking_yellow;
};

Weather make_weather(const std::string& w) {
  Weather x;
  x.sky_top = {95, 145, 215}, x.sky_horizon = {195, 215, 238}, x.fog = {200, 210, 225};
  x.fog_dist = 450;
  x.ground = {105, 120, 80}, x.road = {88, 88, 92}, x.walk = {165, 160, 152}, x.kerb = {190, 188, 182};
  x.carpark = {100, 100, 104}, x.marking_white = {230, 230, 225}, x.marking_yellow = {225, 185, 40};
  if (w == "rain") {
    x.sky_top = {105, 110, 120}, x.sky_horizon = {155, 160, 168}, x.fog = {150, 155, 162};
    x.fog_dist = 160, x.ambient = 0.78, x.rain = true;
    x.road = {62, 64, 70}, x.walk = {125, 122, 118}, x.ground = {80, 95, 65};
    x.marking_white = {200, 202, 200};
  } else if (w == "snow") {
    x.sky_top = {175, 180, 190}, x.sky_horizon = {215, 218, 225}, x.fog = {210, 213, 220};
    x.fog_dist = 130, x.ambient = 0.92, x.snow = true;
    x.ground = {228, 230, 236}, x.walk = {215, 217, 222}, x.kerb = {225, 226, 230};
    x.road = {105, 105, 110}, x.carpark = {170, 170, 175};
  } else if (w == "fog") {
    x.sky_top = {185, 188, 192}, x.sky_horizon = {198, 200, 203}, x.fog = {196, 198, 201};
    x.fog_dist = 45, x.ambient = 0.9;
  } else if (w == "night") {
    x.sky_top = {4, 6, 16}, x.sky_horizon = {22, 26, 42}, x.fog = {14, 16, 26};
    x.fog_dist = 220, x.ambient = 0.22, x.night = true;
  }
  return x;
}

struct Cam {
  V3 r, d, f, t;
  double fx, fy, cx, cy;
  int W, H;
  V3 to_cam(V3 p) const {
    V3 q = p - t;
    return {dot3(r, q), dot3(d, q), dot3(f, q)};
  }
};
Cam cam_of(const scene::Camera& c) {
  Cam k;
  const double* R = c.rotation;
  k.r = {R[0], R[3], R[6]}, k.d = {R[1], R[4], R[7]}, k.f = {R[2], R[5], R[8]};
  k.t = {c.translation[0], c.translation[1], c.translation[2]};
  k.fx = c.fx, k.fy = c.fy, k.cx = c.cx, k.cy = c.cy, k.W = c.width, k.H = c.height;
  return k;
}

constexpr double kNear = 0.3;

// Clips a camera-space polygon to z >= kNear and projects it (pixel coords * 8 for shift 3).
bool project(const Cam& c, const std::vector<V3>& cp, std::vector<cv::Point>& out) {
  out.clear();
  const size_t n = cp.size();
  bool any = false;
  for (auto& p : cp)
    if (p.z >= kNear) any = true;
  if (!any) return false;
  std::vector<V3> cl;
  cl.reserve(n + 2);
  for (size_t i = 0; i < n; ++i) {
    const V3 a = cp[i], b = cp[(i + 1) % n];
    const bool ia = a.z >= kNear, ib = b.z >= kNear;
    if (ia) cl.push_back(a);
    if (ia != ib) {
      const double t = (kNear - a.z) / (b.z - a.z);
      cl.push_back({a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), kNear});
    }
  }
  if (cl.size() < 3) return false;
  double minx = 1e18, maxx = -1e18, miny = 1e18, maxy = -1e18;
  for (auto& p : cl) {
    const double u = c.fx * p.x / p.z + c.cx, v = c.fy * p.y / p.z + c.cy;
    minx = std::min(minx, u), maxx = std::max(maxx, u), miny = std::min(miny, v), maxy = std::max(maxy, v);
    out.push_back({(int)std::lround(std::clamp(u, -2e5, 2e5) * 8), (int)std::lround(std::clamp(v, -2e5, 2e5) * 8)});
  }
  if (maxx < 0 || minx > c.W || maxy < 0 || miny > c.H) return false;
  return true;
}

struct Face {
  std::vector<V3> pts;  // ego frame
  Rgb colour;
  bool emissive = false;
  V3 n{0, 0, 0};        // outward normal (ego frame); zero = always drawn
};
struct Obj {
  std::vector<Face> faces;
  V3 centre;
};

struct Ctx {
  Weather w;
  V3 sun{0.45, 0.35, 0.82};
};

Rgb shade(const Ctx& cx, Rgb base, V3 n) {
  const double l = std::max(0.0, dot3(n, cx.sun));
  const double k = (0.62 + 0.38 * l);
  return scale(base, k * cx.w.ambient);
}

// Box faces (sides, top, and bottom if raised): footprint box in ego frame.
void add_box(Obj& o, const geom::OrientedBox& b, double z0, double z1, Rgb side, Rgb top, const Ctx& cx,
             bool emissive = false) {
  auto c = geom::box_corners(b);  // FL RL RR FR
  V3 lo[4], hi[4];
  for (int i = 0; i < 4; ++i) lo[i] = {c[i].x, c[i].y, z0}, hi[i] = {c[i].x, c[i].y, z1};
  const double ch = std::cos(b.center.heading), sh = std::sin(b.center.heading);
  const V3 nrm[4] = {{-sh, ch, 0}, {-ch, -sh, 0}, {sh, -ch, 0}, {ch, sh, 0}};  // left, rear, right, front
  const int idx[4][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}};
  for (int k = 0; k < 4; ++k) {
    const int a = idx[k][0], bb = idx[k][1];
    o.faces.push_back({{lo[a], lo[bb], hi[bb], hi[a]}, emissive ? side : shade(cx, side, nrm[k]), emissive, nrm[k]});
  }
  o.faces.push_back({{hi[0], hi[1], hi[2], hi[3]}, emissive ? top : shade(cx, top, {0, 0, 1}), emissive, {0, 0, 1}});
  if (z0 > 1.0)
    o.faces.push_back({{lo[0], lo[3], lo[2], lo[1]}, emissive ? side : scale(side, 0.55 * cx.w.ambient), emissive, {0, 0, -1}});
}

// Quad on the face of a box side (for lamps / windows), slightly in front of it.
Face side_quad(const geom::OrientedBox& b, int side, double u0, double u1, double z0, double z1, Rgb col, bool emissive,
               const Ctx& cx) {
  // side: 0 front (+x), 1 rear (-x), 2 left (+y), 3 right (-y); u in [-1, 1] across the face.
  const double ch = std::cos(b.center.heading), sh = std::sin(b.center.heading);
  const double hl = b.length / 2 + 0.03, hw = b.width / 2 + 0.03;
  auto P = [&](double lx, double ly, double z) {
    return V3{b.center.x + lx * ch - ly * sh, b.center.y + lx * sh + ly * ch, z};
  };
  Face f;
  V3 n;
  if (side == 0) f.pts = {P(hl, -u0 * b.width / 2, z0), P(hl, -u1 * b.width / 2, z0), P(hl, -u1 * b.width / 2, z1), P(hl, -u0 * b.width / 2, z1)}, n = {ch, sh, 0};
  else if (side == 1) f.pts = {P(-hl, u0 * b.width / 2, z0), P(-hl, u1 * b.width / 2, z0), P(-hl, u1 * b.width / 2, z1), P(-hl, u0 * b.width / 2, z1)}, n = {-ch, -sh, 0};
  else if (side == 2) f.pts = {P(u0 * b.length / 2, hw, z0), P(u1 * b.length / 2, hw, z0), P(u1 * b.length / 2, hw, z1), P(u0 * b.length / 2, hw, z1)}, n = {-sh, ch, 0};
  else f.pts = {P(-u0 * b.length / 2, -hw, z0), P(-u1 * b.length / 2, -hw, z0), P(-u1 * b.length / 2, -hw, z1), P(-u0 * b.length / 2, -hw, z1)}, n = {sh, -ch, 0};
  f.colour = emissive ? col : shade(cx, col, n);
  f.emissive = emissive;
  f.n = n;
  return f;
}

uint64_t hash_str(const std::string& s) { return fnv1a_64(s); }

const Rgb kCarColours[] = {{200, 200, 205}, {30, 30, 35},  {150, 20, 25},  {20, 45, 110}, {235, 235, 235},
                           {110, 115, 120}, {60, 90, 60},  {180, 140, 40}, {90, 30, 30},  {70, 100, 150},
                           {240, 240, 240}, {45, 45, 50}};
const Rgb kShirts[] = {{180, 40, 40}, {40, 70, 160}, {230, 200, 60}, {40, 130, 70}, {220, 220, 220}, {60, 60, 60}, {200, 100, 30}};

// A vehicle (or bicycle): under-body, body and cabin or a truck's cab and cargo box, lights.
void add_vehicle(Obj& o, const scene::Agent& a, const geom::OrientedBox& b, bool braking, uint64_t h, const Ctx& cx) {
  const bool night = cx.w.night;
  const double H = a.height, L = b.length, W = b.width;
  Rgb body = kCarColours[h % 12];
  Rgb glass{35, 45, 60};
  geom::OrientedBox under = b;
  under.length *= 0.94, under.width *= 0.94;
  add_box(o, under, 0.0, 0.38, {20, 20, 22}, {20, 20, 22}, cx);
  if (H > 2.6) {  // truck: cab + cargo box
    geom::OrientedBox cab = b, box = b;
    cab.length = 0.22 * L;
    cab.center.x += std::cos(b.center.heading) * (L / 2 - cab.length / 2);
    cab.center.y += std::sin(b.center.heading) * (L / 2 - cab.length / 2);
    box.length = 0.74 * L;
    box.center.x -= std::cos(b.center.heading) * (L / 2 - box.length / 2);
    box.center.y -= std::sin(b.center.heading) * (L / 2 - box.length / 2);
    add_box(o, cab, 0.4, 0.78 * H, body, body, cx);
    o.faces.push_back(side_quad(cab, 0, -0.8, 0.8, 0.5 * H, 0.72 * H, glass, false, cx));
    Rgb cargo = (h >> 8) % 2 ? Rgb{225, 225, 220} : Rgb{170, 60, 40};
    add_box(o, box, 0.45, H, cargo, cargo, cx);
    o.faces.push_back(side_quad(box, 1, -0.95, -0.7, 0.5, 0.75, braking || night ? Rgb{255, 40, 30} : Rgb{130, 20, 20}, braking || night, cx));
    o.faces.push_back(side_quad(box, 1, 0.7, 0.95, 0.5, 0.75, braking || night ? Rgb{255, 40, 30} : Rgb{130, 20, 20}, braking || night, cx));
  } else {
    const double zb = 0.3, zm = 0.58 * H;
    add_box(o, b, zb, zm, body, body, cx);
    geom::OrientedBox cabin = b;
    cabin.length = 0.52 * L, cabin.width = 0.88 * W;
    cabin.center.x -= std::cos(b.center.heading) * 0.06 * L;
    cabin.center.y -= std::sin(b.center.heading) * 0.06 * L;
    add_box(o, cabin, zm, H, glass, body, cx);
    const Rgb tail = braking || night ? Rgb{255, 35, 25} : Rgb{140, 20, 20};
    o.faces.push_back(side_quad(b, 1, -0.95, -0.62, zm - 0.2, zm - 0.05, tail, braking || night, cx));
    o.faces.push_back(side_quad(b, 1, 0.62, 0.95, zm - 0.2, zm - 0.05, tail, braking || night, cx));
    const Rgb head = night ? Rgb{255, 250, 220} : Rgb{210, 210, 200};
    o.faces.push_back(side_quad(b, 0, -0.92, -0.6, zm - 0.2, zm - 0.06, head, night, cx));
    o.faces.push_back(side_quad(b, 0, 0.6, 0.92, zm - 0.2, zm - 0.06, head, night, cx));
  }
}

// A pedestrian: legs, shirt, head.
void add_pedestrian(Obj& o, const scene::Agent& a, const geom::OrientedBox& b, uint64_t h, const Ctx& cx) {
  const double H = a.height;
  Rgb shirt = kShirts[h % 7], legs = (h >> 5) % 2 ? Rgb{40, 40, 60} : Rgb{70, 60, 50};
  geom::OrientedBox lb = b;
  lb.length = 0.3, lb.width = 0.42;
  add_box(o, lb, 0, 0.48 * H, legs, legs, cx);
  geom::OrientedBox tb = b;
  tb.length = 0.32, tb.width = 0.5;
  add_box(o, tb, 0.48 * H, 0.83 * H, shirt, shirt, cx);
  geom::OrientedBox hb = b;
  hb.length = 0.22, hb.width = 0.2;
  add_box(o, hb, 0.86 * H, H, {205, 160, 130}, {60, 40, 30}, cx);
}

Obj make_agent(const scene::Agent& a, const geom::OrientedBox& b, bool braking, const Ctx& cx) {
  Obj o;
  o.centre = {b.center.x, b.center.y, a.height / 2};
  const uint64_t h = hash_str(a.token);
  using T = scene::AgentType;
  if (a.type == T::Vehicle || a.type == T::Bicycle) {
    add_vehicle(o, a, b, braking, h, cx);
  } else if (a.type == T::Pedestrian) {
    add_pedestrian(o, a, b, h, cx);
  } else if (a.type == T::TrafficCone) {
    geom::OrientedBox base = b;
    add_box(o, base, 0, 0.05, {240, 100, 20}, {240, 100, 20}, cx);
    geom::OrientedBox c1 = b;
    c1.length = c1.width = 0.3;
    add_box(o, c1, 0.05, 0.35, {245, 110, 20}, {245, 110, 20}, cx);
    geom::OrientedBox c2 = b;
    c2.length = c2.width = 0.22;
    add_box(o, c2, 0.35, 0.5, {240, 240, 240}, {240, 240, 240}, cx);
    geom::OrientedBox c3 = b;
    c3.length = c3.width = 0.14;
    add_box(o, c3, 0.5, a.height, {245, 110, 20}, {245, 110, 20}, cx);
  } else if (a.type == T::Barrier) {
    add_box(o, b, 0, a.height, {235, 235, 235}, {235, 235, 235}, cx);
    for (int s : {0, 1, 2, 3}) {
      o.faces.push_back(side_quad(b, s, -1.0, -0.35, 0.55 * a.height, 0.85 * a.height, {210, 30, 30}, false, cx));
      o.faces.push_back(side_quad(b, s, 0.35, 1.0, 0.55 * a.height, 0.85 * a.height, {210, 30, 30}, false, cx));
    }
  } else if (a.type == T::CzoneSign) {
    geom::OrientedBox pole = b;
    pole.length = pole.width = 0.08;
    add_box(o, pole, 0, a.height * 0.6, {90, 90, 90}, {90, 90, 90}, cx);
    geom::OrientedBox sign = b;
    sign.length = 0.05, sign.width = 0.7;
    add_box(o, sign, a.height * 0.6, a.height, {250, 140, 20}, {250, 140, 20}, cx);
  } else {
    add_box(o, b, 0, a.height, {120, 100, 80}, {140, 120, 95}, cx);
  }
  return o;
}

// Per-pixel ground fog weight and headlight gain for one camera geometry and weather, cached.
struct GroundMaps {
  cv::Mat fog;   // CV_32F weight in [0, 1]; -1 above the horizon
  cv::Mat gain;  // CV_32F headlight gain (1 by day)
};
const GroundMaps& ground_maps(const Cam& c, double fog_dist, bool night) {
  static std::mutex mu;
  static std::map<std::vector<double>, GroundMaps> cache;
  std::vector<double> key{c.fx, c.fy, c.cx, c.cy, (double)c.W, (double)c.H, c.t.x, c.t.y, c.t.z,
                          c.f.x, c.f.y, c.f.z, c.r.x, c.r.y, fog_dist, night ? 1.0 : 0.0};
  std::lock_guard<std::mutex> lk(mu);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  GroundMaps m;
  m.fog = cv::Mat(c.H, c.W, CV_32F);
  m.gain = cv::Mat(c.H, c.W, CV_32F);
  for (int v = 0; v < c.H; ++v)
    for (int u = 0; u < c.W; ++u) {
      const double xc = (u + 0.5 - c.cx) / c.fx, yc = (v + 0.5 - c.cy) / c.fy;
      V3 d{c.r.x * xc + c.d.x * yc + c.f.x, c.r.y * xc + c.d.y * yc + c.f.y, c.r.z * xc + c.d.z * yc + c.f.z};
      float fog = -1.f, gain = 1.f;
      if (d.z < -1e-6) {
        const double t = -c.t.z / d.z;
        const double dist = t * std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
        fog = (float)(1 - std::exp(-dist / fog_dist));
        if (night) {
          const double ang = std::atan2(d.y, d.x);
          gain = (float)(1.0 + 3.5 * std::exp(-std::pow(ang / 0.45, 2)) * std::exp(-dist / 22.0));
        }
      }
      m.fog.at<float>(v, u) = fog;
      m.gain.at<float>(v, u) = gain;
    }
  return cache.emplace(key, std::move(m)).first->second;
}

cv::Scalar cvc(Rgb c) {
  return cv::Scalar(std::clamp(c.r, 0.0, 255.0), std::clamp(c.g, 0.0, 255.0), std::clamp(c.b, 0.0, 255.0));
}

Rgb apply_fog(const Ctx& cx, Rgb c, double d) {
  const double f = 1 - std::exp(-d / cx.w.fog_dist);
  return mix(c, cx.w.fog, f);
}

// Night: objects lit by the ego's headlights near the front, plus a dim ambient.
double night_gain(const Ctx& cx, V3 p) {
  if (!cx.w.night) return 1.0;
  const double d = std::hypot(p.x, p.y);
  const double front = p.x > 0 ? std::exp(-std::pow(std::atan2(std::abs(p.y), p.x) / 0.5, 2)) : 0.0;
  return 1.0 + 3.2 * front * std::exp(-d / 28.0);
}

void render_one(const scene::Scene& s, const Cam& c, cv::Mat& img, const Ctx& cx,
                const std::vector<std::pair<std::vector<V3>, Rgb>>& ground, const std::vector<Obj>& objs, uint64_t seed) {
  img.create(c.H, c.W, CV_8UC3);
  // Sky gradient to the horizon row, ground haze below.
  const double hn = std::hypot(c.f.x, c.f.y);
  const V3 hz{c.f.x / hn, c.f.y / hn, 0};
  const double horizon = c.cy + c.fy * dot3(c.d, hz) / dot3(c.f, hz);
  for (int v = 0; v < c.H; ++v) {
    Rgb col;
    if (v < horizon) col = mix(cx.w.sky_top, cx.w.sky_horizon, std::clamp(v / std::max(horizon, 1.0), 0.0, 1.0));
    else col = cx.w.fog;
    img.row(v).setTo(cvc(col));
  }
  std::vector<cv::Point> pts;
  std::vector<V3> cp;
  for (auto& [poly, col] : ground) {
    cp.clear();
    for (auto& p : poly) cp.push_back(c.to_cam(p));
    if (!project(c, cp, pts)) continue;
    const cv::Point* pp = pts.data();
    int n = (int)pts.size();
    cv::fillPoly(img, &pp, &n, 1, cvc(col), cv::LINE_8, 3);
  }
  // Per-pixel fog / headlight falloff on the ground layers.
  const GroundMaps& gm = ground_maps(c, cx.w.fog_dist, cx.w.night);
  const float fogc[3] = {(float)cx.w.fog.r, (float)cx.w.fog.g, (float)cx.w.fog.b};
  for (int v = 0; v < c.H; ++v) {
    uint8_t* row = img.ptr<uint8_t>(v);
    const float* fr = gm.fog.ptr<float>(v);
    const float* gr = gm.gain.ptr<float>(v);
    for (int u = 0; u < c.W; ++u) {
      const float f = fr[u];
      if (f < 0) continue;
      for (int k = 0; k < 3; ++k) {
        const float val = row[3 * u + k] * gr[u] * (1 - f) + fogc[k] * f;
        row[3 * u + k] = (uint8_t)std::min(255.f, std::max(0.f, val + 0.5f));
      }
    }
  }
  // Objects, far to near.
  std::vector<std::pair<double, const Obj*>> order;
  for (auto& o : objs) {
    V3 q = c.to_cam(o.centre);
    if (q.z < -15) continue;
    order.push_back({q.x * q.x + q.y * q.y + q.z * q.z, &o});
  }
  std::sort(order.begin(), order.end(), [](auto& a, auto& b) { return a.first > b.first; });
  for (auto& [d2, o] : order) {
    const double d = std::sqrt(d2);
    for (auto& f : o->faces) {
      if ((f.n.x != 0 || f.n.y != 0 || f.n.z != 0) && dot3(f.n, f.pts[0] - c.t) >= 0) continue;  // back face
      cp.clear();
      for (auto& p : f.pts) cp.push_back(c.to_cam(p));
      if (!project(c, cp, pts)) continue;
      Rgb col = f.colour;
      if (!f.emissive) col = scale(col, night_gain(cx, f.pts[0]));
      col = f.emissive && cx.w.night ? col : apply_fog(cx, col, d);
      cv::fillConvexPoly(img, pts.data(), (int)pts.size(), cvc(col), cv::LINE_8, 3);
    }
  }
  // Precipitation.
  Rng r(seed);
  if (cx.w.rain) {
    for (int i = 0; i < c.W * c.H / 900; ++i) {
      const int x = r.i(0, c.W - 1), y = r.i(0, c.H - 1), len = r.i(4, 12);
      cv::line(img, {x, y}, {x - len / 4, y + len}, cv::Scalar(185, 190, 200), 1, cv::LINE_8);
    }
  }
  if (cx.w.snow) {
    for (int i = 0; i < c.W * c.H / 450; ++i) {
      const int x = r.i(0, c.W - 1), y = r.i(0, c.H - 1);
      cv::circle(img, {x, y}, r.p(0.2) ? 2 : 1, cv::Scalar(245, 245, 250), -1, cv::LINE_8);
    }
  }
  (void)s;
}

std::vector<V3> lift(const std::vector<Vec2>& v, const Pose2& ego, double z) {
  std::vector<V3> o;
  o.reserve(v.size());
  for (auto& p : v) {
    Vec2 l = geom::to_local(ego, p);
    o.push_back({l.x, l.y, z});
  }
  return o;
}
bool near_ego(const std::vector<Vec2>& v, const Pose2& ego, double r) {
  for (auto& p : v)
    if (std::hypot(p.x - ego.x, p.y - ego.y) < r) return true;
  return false;
}
// Strip polygon of a polyline (closed outline), ego frame.
std::vector<V3> strip_of(const Polyline& l, double w, double z) {
  Polyline a = geom::offset(l, w / 2), b = geom::offset(l, -w / 2);
  std::vector<V3> o;
  for (auto& p : a) o.push_back({p.x, p.y, z});
  for (auto it = b.rbegin(); it != b.rend(); ++it) o.push_back({it->x, it->y, z});
  return o;
}
Polyline clip_range(const Polyline& l, double r) {
  // Keeps the part of a local-frame polyline within r of the origin (by vertex).
  Polyline o;
  for (auto& p : l)
    if (std::hypot(p.x, p.y) < r) o.push_back(p);
  return o;
}

}  // namespace

std::vector<scene::Camera> make_camera_rig(int width, int height) {
  namespace rig = scene::front_rig;
  const double k = width / rig::kWidthPx;
  std::vector<scene::Camera> out;
  const double pitch = rig::kPitchDownDeg * M_PI / 180;
  for (auto& sp : rig::kMounts) {
    scene::Camera c;
    c.name = sp.name;
    c.width = width, c.height = height;
    c.fx = c.fy = rig::kFocalPx * k;
    c.cx = rig::kCxPx * k, c.cy = rig::kCyPx * k;
    const double y = sp.yaw_deg * M_PI / 180;
    const V3 f{std::cos(pitch) * std::cos(y), std::cos(pitch) * std::sin(y), -std::sin(pitch)};
    const V3 r{std::sin(y), -std::cos(y), 0};
    const V3 d = cross3(f, r);
    const V3 cols[3] = {r, d, f};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) c.rotation[3 * i + j] = j == 0 ? (i == 0 ? cols[0].x : i == 1 ? cols[0].y : cols[0].z)
                                                        : j == 1 ? (i == 0 ? cols[1].x : i == 1 ? cols[1].y : cols[1].z)
                                                                 : (i == 0 ? cols[2].x : i == 1 ? cols[2].y : cols[2].z);
    c.translation[0] = sp.x, c.translation[1] = sp.y, c.translation[2] = sp.z;
    out.push_back(std::move(c));
  }
  return out;
}

namespace {
geom::OrientedBox local_box(const Pose2& ego, const geom::OrientedBox& b) {
  geom::OrientedBox o = b;
  o.center = geom::to_local(ego, b.center);
  return o;
}

// The ground within R of the ego, in its frame: a base square, roads, intersections, connectors,
// car parks, kerb faces, raised walkways, crosswalk stripes and lane markings (dashes every 9 m).
std::vector<std::pair<std::vector<V3>, Rgb>> ground_faces(const scene::Scene& s, const Net& net, const Ctx& cx, const Pose2& ego, double R) {
  const auto& m = s.map;
  std::vector<std::pair<std::vector<V3>, Rgb>> ground;
  // Base ground (a big square under everything).
  ground.push_back({{{-400, -400, 0}, {400, -400, 0}, {400, 400, 0}, {-400, 400, 0}}, scale(cx.w.ground, cx.w.ambient)});
  const Rgb road = scale(cx.w.road, cx.w.ambient), walk = scale(cx.w.walk, cx.w.ambient);
  for (auto& rb : m.roadblocks)
    if (near_ego(rb.polygon, ego, R)) ground.push_back({lift(rb.polygon, ego, 0), road});
  for (auto& a : m.intersections)
    if (near_ego(a.polygon, ego, R)) ground.push_back({lift(a.polygon, ego, 0), road});
  for (auto& a : m.roadblock_connectors)
    if (near_ego(a.polygon, ego, R)) ground.push_back({lift(a.polygon, ego, 0), road});
  for (auto& a : m.carparks)
    if (near_ego(a.polygon, ego, R)) ground.push_back({lift(a.polygon, ego, 0), scale(cx.w.carpark, cx.w.ambient)});
  // Kerb faces, then raised walkways.
  const Rgb kerb = scale(cx.w.kerb, cx.w.ambient * 0.9);
  for (auto& k : net.kerbs) {
    std::vector<Vec2> l;
    for (auto& p : k) l.push_back(geom::to_local(ego, p));
    Polyline rs = clip_range(geom::resample(l, 4.0), R);
    for (size_t i = 0; i + 1 < rs.size(); ++i)
      ground.push_back({{{rs[i].x, rs[i].y, 0}, {rs[i + 1].x, rs[i + 1].y, 0}, {rs[i + 1].x, rs[i + 1].y, 0.15}, {rs[i].x, rs[i].y, 0.15}}, kerb});
  }
  for (auto& a : m.walkways)
    if (near_ego(a.polygon, ego, R)) ground.push_back({lift(a.polygon, ego, 0.15), walk});
  // Crosswalk stripes.
  const Rgb white = scale(cx.w.marking_white, cx.w.ambient), yellow = scale(cx.w.marking_yellow, cx.w.ambient);
  for (auto& a : m.crosswalks) {
    if (a.polygon.size() < 4 || !near_ego(a.polygon, ego, R)) continue;
    std::vector<Vec2> q;
    for (int i = 0; i < 4; ++i) q.push_back(geom::to_local(ego, a.polygon[i]));
    if (geom::dist(q[0], q[1]) > geom::dist(q[1], q[2])) std::rotate(q.begin(), q.begin() + 1, q.end());
    // q0-q1 short side (along the road), q1-q2 long side (across).
    const double across = geom::dist(q[1], q[2]);
    const int n = (int)(across / 1.0);
    for (int i = 0; i < n; ++i) {
      const double t0 = (i + 0.2) / n, t1 = (i + 0.7) / n;
      auto L = [&](const Vec2& a0, const Vec2& a1, double t) { return Vec2{a0.x + (a1.x - a0.x) * t, a0.y + (a1.y - a0.y) * t}; };
      Vec2 p0 = L(q[0], q[3], t0), p1 = L(q[1], q[2], t0), p2 = L(q[1], q[2], t1), p3 = L(q[0], q[3], t1);
      ground.push_back({{{p0.x, p0.y, 0.01}, {p1.x, p1.y, 0.01}, {p2.x, p2.y, 0.01}, {p3.x, p3.y, 0.01}}, white});
    }
  }
  for (auto& k : m.markings) {
    if (!near_ego(k.line, ego, R)) continue;
    Polyline l;
    for (auto& p : k.line) l.push_back(geom::to_local(ego, p));
    l = clip_range(geom::resample(l, 1.0), R);
    if (l.size() < 2) continue;
    const Rgb col = k.yellow ? yellow : white;
    if (!k.dashed) {
      ground.push_back({strip_of(l, k.width_m, 0.01), col});
    } else {
      auto s = geom::arc_lengths(l);
      for (double d = 0; d + 3 < s.back(); d += 9.0) {
        Polyline dash{geom::interpolate(l, d), geom::interpolate(l, d + 1.5), geom::interpolate(l, d + 3.0)};
        ground.push_back({strip_of(dash, k.width_m, 0.01), col});
      }
    }
  }
  return ground;
}

// The network's solids (buildings with their windows, lit at night; walls; lamps) within R.
void add_solids(std::vector<Obj>& objs, const Net& net, const Ctx& cx, const Pose2& ego, double R) {
  for (auto& so : net.solids) {
    geom::OrientedBox b = local_box(ego, so.box);
    if (std::hypot(b.center.x, b.center.y) > R) continue;
    Obj o;
    o.centre = {b.center.x, b.center.y, (so.z0 + so.z1) / 2};
    Rgb col{(double)so.rgb[0], (double)so.rgb[1], (double)so.rgb[2]};
    Rgb top = so.kind == 1 ? Rgb{120, 120, 125} : col;
    if (cx.w.snow && (so.kind == 1 || so.kind == 2)) top = {235, 237, 242};
    add_box(o, b, so.z0, so.z1, col, top, cx);
    if (so.kind == 1 && std::hypot(b.center.x, b.center.y) < 120) {
      const uint64_t h = hash_str(std::to_string(so.box.center.x));
      for (double z = 1.2; z + 1.4 < so.z1; z += 3.2)
        for (int side : {2, 3, 0, 1}) {
          const bool lit = cx.w.night && ((h >> ((int)z % 13)) & 1);
          Rgb wc = lit ? Rgb{255, 220, 140} : Rgb{55, 70, 90};
          o.faces.push_back(side_quad(b, side, -0.9, 0.9, z, z + 1.3, wc, lit, cx));
        }
    }
    if (so.kind == 3 && cx.w.night) {
      Face f;
      auto c4 = geom::box_corners(b);
      for (int i = 3; i >= 0; --i) f.pts.push_back({c4[i].x, c4[i].y, so.z0 - 0.01});
      f.colour = {255, 235, 190}, f.emissive = true, f.n = {0, 0, -1};
      o.faces.push_back(f);
    }
    objs.push_back(std::move(o));
  }
}

// Traffic-light heads within R, red or green as the current frame's lights.
void add_signals(std::vector<Obj>& objs, const scene::Scene& s, const Net& net, const Ctx& cx, const Pose2& ego, double R) {
  std::map<std::string, bool> red;
  if (!s.traffic_lights.empty()) {
    const auto& tl = s.traffic_lights[std::min((size_t)s.current_index, s.traffic_lights.size() - 1)];
    for (auto& l : tl) red[l.lane_connector_id] = l.red;
  }
  for (auto& sg : net.signals) {
    bool is_red = false;
    for (auto& id : sg.connector_ids)
      if (red.count(id) && red[id]) is_red = true;
    Vec2 p = geom::to_local(ego, sg.pos);
    if (std::hypot(p.x, p.y) > R) continue;
    geom::OrientedBox b{{p.x, p.y, geom::wrap_angle(sg.facing - ego.heading)}, 0.35, 0.38};
    Obj o;
    o.centre = {p.x, p.y, sg.z};
    add_box(o, b, sg.z - 0.55, sg.z + 0.55, {25, 25, 25}, {25, 25, 25}, cx);
    const Rgb dim_r{70, 15, 15}, dim_y{70, 60, 10}, dim_g{10, 60, 25};
    o.faces.push_back(side_quad(b, 0, -0.6, 0.6, sg.z + 0.2, sg.z + 0.45, is_red ? Rgb{255, 30, 20} : dim_r, is_red, cx));
    o.faces.push_back(side_quad(b, 0, -0.6, 0.6, sg.z - 0.12, sg.z + 0.12, dim_y, false, cx));
    o.faces.push_back(side_quad(b, 0, -0.6, 0.6, sg.z - 0.45, sg.z - 0.2, is_red ? dim_g : Rgb{40, 255, 120}, !is_red, cx));
    objs.push_back(std::move(o));
  }
}

// The current frame's agents within R; brake lights from the speed change over the last frame
// (and on some standing vehicles), never in a car park.
void add_agents(std::vector<Obj>& objs, const scene::Scene& s, const Ctx& cx, const Pose2& ego, double R) {
  const auto& m = s.map;
  const scene::AgentFrame* now = s.agents_at(0.0);
  const scene::AgentFrame* prev = s.agents_at(-0.5);
  std::map<std::string, double> prev_speed;
  if (prev)
    for (auto& a : prev->agents) prev_speed[a.token] = std::hypot(a.vx, a.vy);
  if (now)
    for (auto& a : now->agents) {
      geom::OrientedBox b = local_box(ego, a.box);
      if (std::hypot(b.center.x, b.center.y) > R) continue;
      const double sp = std::hypot(a.vx, a.vy);
      auto it = prev_speed.find(a.token);
      bool parked = false;
      for (auto& cp : m.carparks)
        if (geom::ring_contains_point(cp.polygon, {a.box.center.x, a.box.center.y})) parked = true;
      const bool braking = !parked && ((it != prev_speed.end() && it->second - sp > 0.4) ||
                                       (sp < 0.2 && it != prev_speed.end() && !scene::is_static_type(a.type) &&
                                        it->second < 0.2 && (hash_str(a.token) % 3 != 0)));
      objs.push_back(make_agent(a, b, braking, cx));
    }
}
}  // namespace

void render_cameras(scene::Scene& s, const Net& net, const std::string& weather, uint64_t seed) {
  Ctx cx;
  cx.w = make_weather(weather);
  const Pose2 ego = s.current().rear_axle;
  const double R = 170;
  const auto ground = ground_faces(s, net, cx, ego, R);
  std::vector<Obj> objs;
  add_solids(objs, net, cx, ego, R);
  add_signals(objs, s, net, cx, ego, R);
  add_agents(objs, s, cx, ego, R);
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    scene::Camera& cam = s.cameras[i];
    Cam c = cam_of(cam);
    cv::Mat img;
    render_one(s, c, img, cx, ground, objs, mix_seed(seed, i));
    cam.image_rgb.assign(img.data, img.data + img.total() * 3);
  }
}

}  // namespace prix::world
