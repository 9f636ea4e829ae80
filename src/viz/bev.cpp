#include "prix/viz/bev.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/imgproc.hpp>

#include "prix/geom/se2.h"

namespace prix::viz {

using geom::Pose2;
using geom::Vec2;

namespace {
struct View {
  Pose2 ego;
  BevStyle st;
  // Ego frame point -> pixel (heading up: +x up, +y left).
  cv::Point2f px(const Vec2& l) const {
    return {(float)(st.width / 2.0 - l.y * st.px_per_m), (float)(st.height - st.behind_m * st.px_per_m - l.x * st.px_per_m)};
  }
  cv::Point2f gpx(const Vec2& g) const { return px(geom::to_local(ego, g)); }
  std::vector<cv::Point> ring(const std::vector<Vec2>& g, bool global = true) const {
    std::vector<cv::Point> o;
    for (auto& p : g) {
      cv::Point2f q = global ? gpx(p) : px(p);
      o.push_back({(int)std::lround(q.x * 16), (int)std::lround(q.y * 16)});
    }
    return o;
  }
};
void fill(cv::Mat& img, const std::vector<cv::Point>& p, cv::Scalar c) {
  if (p.size() < 3) return;
  const cv::Point* pp = p.data();
  int n = (int)p.size();
  cv::fillPoly(img, &pp, &n, 1, c, cv::LINE_AA, 4);
}
void line(cv::Mat& img, const std::vector<cv::Point>& p, cv::Scalar c, int th, bool closed = false) {
  if (p.size() < 2) return;
  const cv::Point* pp = p.data();
  int n = (int)p.size();
  cv::polylines(img, &pp, &n, 1, closed, c, th, cv::LINE_AA, 4);
}
cv::Scalar type_colour(scene::AgentType t) {
  using T = scene::AgentType;
  switch (t) {
    case T::Vehicle: return {230, 140, 40};
    case T::Pedestrian: return {60, 60, 230};
    case T::Bicycle: return {200, 60, 200};
    default: return {0, 170, 255};
  }
}
}  // namespace

namespace {
// The map: areas, markings, the route's roadblocks tinted, centrelines thin, and the first metres
// of each lane connector in its light's colour at the style's time.
void draw_map_layers(cv::Mat& img, const scene::Scene& s, const BevStyle& st, const View& v) {
  const auto& m = s.map;
  for (auto& a : m.carparks) fill(img, v.ring(a.polygon), {80, 80, 95});
  for (auto& r : m.roadblocks) fill(img, v.ring(r.polygon), {92, 92, 92});
  for (auto& r : m.roadblock_connectors) fill(img, v.ring(r.polygon), {92, 92, 92});
  for (auto& a : m.intersections) fill(img, v.ring(a.polygon), {100, 100, 100});
  for (auto& a : m.walkways) fill(img, v.ring(a.polygon), {130, 150, 150});
  for (auto& a : m.crosswalks) line(img, v.ring(a.polygon), {210, 210, 210}, 1, true);
  for (auto& k : m.markings) line(img, v.ring(k.line), k.yellow ? cv::Scalar(40, 190, 220) : cv::Scalar(200, 200, 200), 1);
  for (auto& id : s.route_roadblock_ids)
    if (auto* rb = m.find_roadblock(id)) line(img, v.ring(rb->polygon), {90, 160, 90}, 1, true);
  for (auto& l : m.lanes) line(img, v.ring(l.centerline), {125, 125, 125}, 1);
  std::map<std::string, bool> red;
  if (!s.traffic_lights.empty()) {
    int fi = (int)std::lround(s.current_index + st.t_s / s.frame_interval_s);
    fi = std::max(0, std::min(fi, (int)s.traffic_lights.size() - 1));
    for (auto& l : s.traffic_lights[fi]) red[l.lane_connector_id] = l.red;
  }
  for (auto& c : m.lane_connectors) {
    auto it = red.find(c.id);
    cv::Scalar col = it == red.end() ? cv::Scalar(125, 125, 125) : (it->second ? cv::Scalar(40, 40, 230) : cv::Scalar(60, 200, 60));
    std::vector<Vec2> head(c.centerline.begin(), c.centerline.begin() + std::min<size_t>(c.centerline.size(), 4));
    line(img, v.ring(c.centerline), {110, 110, 110}, 1);
    if (it != red.end()) line(img, v.ring(head), col, 3);
  }
  if (!s.route_centerline.empty()) line(img, v.ring(s.route_centerline), {80, 200, 80}, 1);
}

// The agents at the style's time (box, outline, a 1 s velocity tick) and the ego: its history and
// future points and its box now.
void draw_agents_and_ego(cv::Mat& img, const scene::Scene& s, const BevStyle& st, const View& v) {
  if (const scene::AgentFrame* f = s.agents_at(st.t_s))
    for (auto& a : f->agents) {
      auto c = geom::box_corners(a.box);
      auto r = v.ring({c[0], c[1], c[2], c[3]});
      fill(img, r, type_colour(a.type));
      line(img, r, {20, 20, 20}, 1, true);
      const double sp = std::hypot(a.vx, a.vy);
      if (sp > 0.2) {
        Vec2 tip{a.box.center.x + a.vx, a.box.center.y + a.vy};
        line(img, v.ring({{a.box.center.x, a.box.center.y}, tip}), {240, 240, 240}, 1);
      }
    }
  for (size_t i = 0; i < s.ego.size(); ++i) {
    cv::Point2f p = v.gpx({s.ego[i].rear_axle.x, s.ego[i].rear_axle.y});
    const bool fut = (int)i > s.current_index;
    cv::circle(img, p, fut ? 4 : 3, fut ? cv::Scalar(80, 255, 80) : cv::Scalar(200, 200, 255), -1, cv::LINE_AA);
  }
  auto c = geom::box_corners(geom::ego_box(s.current().rear_axle));
  auto r = v.ring({c[0], c[1], c[2], c[3]});
  fill(img, r, {60, 220, 60});
  line(img, r, {255, 255, 255}, 1, true);
}

void draw_legend(cv::Mat& img, const scene::Scene& s, const std::vector<BevTrajectory>& extra) {
  static const char* cmd[] = {"left", "straight", "right", "unknown"};
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s  %s  %s  cmd=%s  v=%.1f m/s  a=%.1f m/s2", s.token.c_str(), s.scenario.c_str(), s.weather.c_str(),
                cmd[(int)s.command], s.current().vx, s.current().ax);
  cv::putText(img, buf, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {255, 255, 255}, 1, cv::LINE_AA);
  int y = 44;
  for (auto& t : extra)
    if (!t.label.empty()) {
      cv::putText(img, t.label, {8, y}, cv::FONT_HERSHEY_SIMPLEX, 0.55, t.bgr, 1, cv::LINE_AA);
      y += 20;
    }
}
}  // namespace

void draw_bev(cv::Mat& img, const scene::Scene& s, const BevStyle& st, const std::vector<BevTrajectory>& extra) {
  img.create(st.height, st.width, CV_8UC3);
  img.setTo(cv::Scalar(38, 38, 38));
  View v{s.current().rear_axle, st};
  draw_map_layers(img, s, st, v);
  draw_agents_and_ego(img, s, st, v);
  for (auto& t : extra) {
    std::vector<Vec2> pts{{0, 0}};
    for (auto& p : t.poses) pts.push_back({p.x, p.y});
    line(img, v.ring(pts, false), t.bgr, 2);
    for (auto& p : t.poses) {
      cv::circle(img, v.px({p.x, p.y}), 3, t.bgr, -1, cv::LINE_AA);
      if (t.footprints) {
        auto c = geom::box_corners(geom::ego_box(p));
        line(img, v.ring({c[0], c[1], c[2], c[3]}, false), t.bgr, 1, true);
      }
    }
  }
  if (st.legend) draw_legend(img, s, extra);
}

cv::Mat draw_bev(const scene::Scene& s, const BevStyle& st, const std::vector<BevTrajectory>& extra) {
  cv::Mat img;
  draw_bev(img, s, st, extra);
  return img;
}

}  // namespace prix::viz
