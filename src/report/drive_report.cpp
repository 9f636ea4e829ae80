#include "prix/report/drive_report.h"

#include <gif_lib.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/eval/drive_runner.h"
#include "prix/geom/se2.h"
#include "prix/report/report.h"

namespace prix::report {
namespace assets {
extern const char* const kDriveTemplate;
extern const char* const kDriveJs;
}  // namespace assets

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

double r2(double v) { return std::round(v * 100.0) / 100.0; }

int type_code(scene::AgentType t) {
  if (t == scene::AgentType::Vehicle) return 0;
  if (t == scene::AgentType::Pedestrian) return 1;
  if (t == scene::AgentType::Bicycle) return 2;
  return 3;
}

// Near the driven track: what the BEV can show.
bool near_track(const geom::Ring& ring, const eval::States& ego, double radius) {
  for (size_t k = 0; k < ego.size(); k += 10)
    for (auto& p : ring)
      if (std::hypot(p.x - ego[k].x, p.y - ego[k].y) < radius) return true;
  return false;
}

ordered_json flat(const std::vector<geom::Vec2>& pts) {
  ordered_json a = ordered_json::array();
  for (auto& p : pts) a.push_back(r2(p.x)), a.push_back(r2(p.y));
  return a;
}

// The three cameras side by side (l0 | f0 | r0), `width` wide, as JPEG bytes ("" without images).
std::string camera_strip_jpeg(const std::vector<scene::Camera>& cams, int width) {
  std::vector<cv::Mat> parts;
  for (auto& c : cams) {
    if (c.image_rgb.size() != (size_t)c.width * c.height * 3 || c.width <= 0) return "";
    cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.image_rgb.data())), bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    parts.push_back(bgr);
  }
  if (parts.empty()) return "";
  cv::Mat strip, small;
  cv::hconcat(parts, strip);
  const double s = (double)width / strip.cols;
  cv::resize(strip, small, cv::Size(width, std::max(1, (int)std::lround(strip.rows * s))), 0, 0, cv::INTER_AREA);
  return encode_jpeg(small.data, small.cols, small.rows, 3, small.step[0], 80, "camera strip");
}

ordered_json replay_json(const DriveReplay& rp, const std::string& dir, const std::string& stem) {
  const auto& r = rp.route;
  ordered_json j;
  j["agent"] = rp.agent;
  j["token"] = r.token;
  j["scenario"] = r.scenario;
  j["cls"] = r.cls();
  j["ds"] = r.driving_score();
  j["failure"] = r.failure;
  j["polys"] = ordered_json::array();
  auto add_poly = [&](const geom::Ring& ring) {
    if (ring.size() >= 3 && near_track(ring, r.trace.ego, 90)) j["polys"].push_back(flat(ring));
  };
  for (auto& x : rp.map.roadblocks) add_poly(x.polygon);
  for (auto& x : rp.map.roadblock_connectors) add_poly(x.polygon);
  for (auto& x : rp.map.intersections) add_poly(x.polygon);
  for (auto& x : rp.map.carparks) add_poly(x.polygon);
  j["lines"] = ordered_json::array();
  for (auto& l : rp.map.lanes)
    if (near_track(l.centerline, r.trace.ego, 90)) j["lines"].push_back(flat(l.centerline));
  // Red-light connectors: their polygons once, indices per step.
  std::map<std::string, int> light_index;
  j["lights"] = ordered_json::array();
  for (auto& c : rp.map.lane_connectors)
    for (auto& frame : r.trace.lights) {
      bool has = false;
      for (auto& tl : frame) has |= tl.lane_connector_id == c.id;
      if (has && c.polygon.size() >= 3) {
        light_index[c.id] = (int)j["lights"].size();
        j["lights"].push_back(flat(c.polygon));
        break;
      }
    }
  j["steps"] = ordered_json::array();
  for (size_t k = 0; k < r.trace.ego.size(); ++k) {
    const auto& e = r.trace.ego[k];
    ordered_json agents = ordered_json::array();
    if (k < r.trace.agents.size())
      for (auto& a : r.trace.agents[k])
        if (std::hypot(a.box.center.x - e.x, a.box.center.y - e.y) < 80)
          agents.push_back({r2(a.box.center.x), r2(a.box.center.y), r2(a.box.center.heading), r2(a.box.length), r2(a.box.width),
                            type_code(a.type)});
    ordered_json red = ordered_json::array();
    if (k < r.trace.lights.size())
      for (auto& tl : r.trace.lights[k])
        if (tl.red && light_index.count(tl.lane_connector_id)) red.push_back(light_index[tl.lane_connector_id]);
    j["steps"].push_back({r2(e.x), r2(e.y), std::round(e.heading * 1e4) / 1e4, r2(std::hypot(e.vx, e.vy)), agents, red});
  }
  j["plans"] = ordered_json::array();
  j["frames"] = ordered_json::array();
  for (auto& p : r.plans) {
    if (p.step >= (int)r.trace.ego.size()) continue;
    const auto& e = r.trace.ego[p.step];
    std::vector<geom::Vec2> g{{e.x, e.y}};
    for (auto& q : p.plan) g.push_back(geom::to_global(geom::Pose2{e.x, e.y, e.heading}, geom::Vec2{q.x, q.y}));
    j["plans"].push_back({p.step, flat(g)});
    const std::string jpg = camera_strip_jpeg(p.cameras, 720);
    if (jpg.empty()) continue;
    const std::string rel = "replay/" + stem + "_" + std::to_string(p.step) + ".jpg";
    write_file_atomic(dir + "/" + rel, jpg);
    j["frames"].push_back({p.step, rel});
  }
  j["infractions"] = ordered_json::array();
  for (auto& x : r.scores.infractions)
    j["infractions"].push_back({{"kind", x.kind}, {"step", x.step}, {"t", x.t_s}, {"x", x.position.x}, {"y", x.position.y},
                                {"object", x.object}});
  return j;
}

// ---- the animated GIF ----

// A fixed 6 x 7 x 6 colour cube (252 colours): no per-frame palette search, and BEV pictures
// are flat colours.
ColorMapObject* cube_palette() {
  ColorMapObject* m = GifMakeMapObject(256, nullptr);
  if (!m) throw Error("gif: out of memory");
  int i = 0;
  for (int r = 0; r < 6; ++r)
    for (int g = 0; g < 7; ++g)
      for (int b = 0; b < 6; ++b, ++i) m->Colors[i] = {(GifByteType)(r * 51), (GifByteType)(g * 42.5), (GifByteType)(b * 51)};
  for (; i < 256; ++i) m->Colors[i] = {0, 0, 0};
  return m;
}
GifByteType cube_index(const cv::Vec3b& bgr) {
  const int r = (bgr[2] * 5 + 127) / 255, g = (bgr[1] * 6 + 127) / 255, b = (bgr[0] * 5 + 127) / 255;
  return (GifByteType)(r * 42 + g * 6 + b);
}

cv::Mat bev_frame(const DriveReplay& rp, size_t k, int W, int H) {
  const auto& r = rp.route;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(228, 239, 232));
  const auto& e = r.trace.ego[k];
  const double S = 4.0, ch = std::cos(-e.heading + M_PI / 2), sh = std::sin(-e.heading + M_PI / 2);
  auto P = [&](double x, double y) {
    const double dx = x - e.x, dy = y - e.y;
    return cv::Point((int)std::lround(W / 2.0 - S * (ch * dx - sh * dy)), (int)std::lround(H * 0.7 - S * (sh * dx + ch * dy)));
  };
  auto fill = [&](const geom::Ring& ring, const cv::Scalar& c) {
    std::vector<cv::Point> pts;
    for (auto& p : ring) pts.push_back(P(p.x, p.y));
    if (pts.size() >= 3) cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts}, c);
  };
  for (auto& x : rp.map.roadblocks) fill(x.polygon, cv::Scalar(201, 201, 201));
  for (auto& x : rp.map.roadblock_connectors) fill(x.polygon, cv::Scalar(201, 201, 201));
  for (auto& x : rp.map.intersections) fill(x.polygon, cv::Scalar(201, 201, 201));
  if (k < r.trace.lights.size())
    for (auto& tl : r.trace.lights[k])
      if (tl.red)
        if (auto* c = rp.map.find_connector(tl.lane_connector_id)) fill(c->polygon, cv::Scalar(60, 60, 220));
  for (size_t i = 1; i <= k; ++i)
    cv::line(img, P(r.trace.ego[i - 1].x, r.trace.ego[i - 1].y), P(r.trace.ego[i].x, r.trace.ego[i].y), cv::Scalar(208, 95, 31), 2);
  const eval::PlanStep* plan = nullptr;
  for (auto& p : r.plans)
    if (p.step <= (int)k) plan = &p;
  if (plan && plan->step < (int)r.trace.ego.size()) {
    const auto& s = r.trace.ego[plan->step];
    cv::Point last = P(s.x, s.y);
    for (auto& q : plan->plan) {
      const geom::Vec2 g = geom::to_global(geom::Pose2{s.x, s.y, s.heading}, geom::Vec2{q.x, q.y});
      const cv::Point p = P(g.x, g.y);
      cv::line(img, last, p, cv::Scalar(0, 140, 255), 2);
      last = p;
    }
  }
  auto box = [&](const geom::OrientedBox& b, const cv::Scalar& c) {
    std::vector<cv::Point> pts;
    for (auto& p : geom::box_corners(b)) pts.push_back(P(p.x, p.y));
    cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts}, c);
  };
  if (k < r.trace.agents.size())
    for (auto& a : r.trace.agents[k])
      box(a.box, a.type == scene::AgentType::Vehicle ? cv::Scalar(110, 110, 110)
                 : scene::is_static_type(a.type)     ? cv::Scalar(43, 90, 139)
                                                     : cv::Scalar(58, 157, 42));
  box(geom::ego_box({e.x, e.y, e.heading}), cv::Scalar(208, 95, 31));
  for (auto& x : r.scores.infractions)
    if (x.step <= (int)k) {
      const cv::Point p = P(x.position.x, x.position.y);
      cv::line(img, p + cv::Point(-6, -6), p + cv::Point(6, 6), cv::Scalar(0, 0, 210), 2);
      cv::line(img, p + cv::Point(6, -6), p + cv::Point(-6, 6), cv::Scalar(0, 0, 210), 2);
    }
  char t[96];
  std::snprintf(t, sizeof t, "%s  t=%.1fs  %.1f m/s", rp.agent.c_str(), 0.1 * k, std::hypot(e.vx, e.vy));
  cv::putText(img, t, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  return img;
}

}  // namespace

std::vector<size_t> worst_routes(const std::vector<eval::RouteResult>& routes, int n) {
  std::vector<size_t> idx(routes.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) {
    const auto &x = routes[a], &y = routes[b];
    if (x.cls() != y.cls()) return x.cls() < y.cls();
    if (x.driving_score() != y.driving_score()) return x.driving_score() < y.driving_score();
    return x.token < y.token;
  });
  idx.resize(std::min(idx.size(), (size_t)std::max(0, n)));
  return idx;
}

std::string route_gif(const DriveReplay& rp, int stride, int width) {
  const auto& r = rp.route;
  if (r.trace.ego.empty()) throw Error("gif: route " + r.token + " has no steps");
  const int W = width, H = width * 3 / 4;
  const std::string tmp = "/tmp/prix_gif_" + std::to_string(::getpid()) + "_" + r.token + ".gif";
  int err = 0;
  GifFileType* gif = EGifOpenFileName(tmp.c_str(), false, &err);
  if (!gif) throw Error(std::string("gif: cannot open ") + tmp + ": " + GifErrorString(err));
  auto fail = [&](const char* what) {
    int e2 = 0;
    EGifCloseFile(gif, &e2);
    std::remove(tmp.c_str());
    throw Error(std::string("gif: ") + what + " failed for route " + r.token);
  };
  EGifSetGifVersion(gif, true);
  ColorMapObject* pal = cube_palette();
  if (EGifPutScreenDesc(gif, W, H, 8, 0, pal) == GIF_ERROR) {
    GifFreeMapObject(pal);
    fail("screen descriptor");
  }
  GifFreeMapObject(pal);
  unsigned char loop[] = {'N', 'E', 'T', 'S', 'C', 'A', 'P', 'E', '2', '.', '0'};
  unsigned char loop_sub[] = {1, 0, 0};  // loop forever
  if (EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR || EGifPutExtensionBlock(gif, 11, loop) == GIF_ERROR ||
      EGifPutExtensionBlock(gif, 3, loop_sub) == GIF_ERROR || EGifPutExtensionTrailer(gif) == GIF_ERROR)
    fail("loop extension");
  std::vector<GifByteType> row(W);
  for (size_t k = 0; k < r.trace.ego.size(); k += (size_t)std::max(1, stride)) {
    const cv::Mat img = bev_frame(rp, k, W, H);
    GraphicsControlBlock gcb;
    gcb.DisposalMode = DISPOSE_DO_NOT;
    gcb.UserInputFlag = false;
    gcb.DelayTime = 10 * std::max(1, stride);  // hundredths of a second: real time
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    EGifGCBToExtension(&gcb, ext);
    if (EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, 4, ext) == GIF_ERROR) fail("frame delay");
    if (EGifPutImageDesc(gif, 0, 0, W, H, false, nullptr) == GIF_ERROR) fail("frame");
    for (int y = 0; y < H; ++y) {
      for (int x = 0; x < W; ++x) row[x] = cube_index(img.at<cv::Vec3b>(y, x));
      if (EGifPutLine(gif, row.data(), W) == GIF_ERROR) fail("frame line");
    }
  }
  if (EGifCloseFile(gif, &err) == GIF_ERROR) {
    std::remove(tmp.c_str());
    throw Error(std::string("gif: closing failed: ") + GifErrorString(err));
  }
  std::string bytes = read_file(tmp);
  std::remove(tmp.c_str());
  return bytes;
}

DriveReportStats report_drive_run(const std::string& dir, const world::WorldConfig& cfg, const std::vector<DrivenAgent>& agents,
                                  const eval::DriveOptions& opt, int replays,
                                  std::vector<std::pair<std::string, std::string>> meta, const std::string& title) {
  DriveReportInput in;
  in.title = title;
  in.meta = std::move(meta);
  eval::DriveOptions keep = opt;
  keep.keep_frames = true;
  for (auto& a : agents) {
    in.agents.push_back({a.name, a.routes});
    for (size_t i : worst_routes(*a.routes, replays)) {
      DriveReplay rp;
      rp.agent = a.name;
      rp.route = eval::drive_route(cfg, (*a.routes)[i].token, *a.agent, keep);
      world::RolloutOptions ro;
      ro.hide_hazards = opt.hide_hazards;
      rp.map = world::WorldRollout(cfg, world::world_seed_of_token(rp.route.token), ro).map();
      in.replays.push_back(std::move(rp));
    }
  }
  return write_drive_report(dir, in);
}

DriveReportStats write_drive_report(const std::string& dir, const DriveReportInput& in) {
  DriveReportStats st;
  make_dirs(dir);
  ordered_json d;
  d["meta"] = ordered_json::array();
  for (auto& [k, v] : in.meta) d["meta"].push_back({k, v});
  d["agents"] = ordered_json::array();
  for (auto& [name, routes] : in.agents) {
    ordered_json a;
    a["name"] = name;
    a["summary"] = eval::drive_summary_json(eval::summarize_routes(*routes));
    a["routes"] = ordered_json::array();
    for (auto& r : *routes) {
      std::string first;
      if (!r.scores.infractions.empty()) {
        char b[48];
        std::snprintf(b, sizeof b, " at %.1f s", r.scores.infractions.front().t_s);
        first = r.scores.infractions.front().kind + b;
      }
      a["routes"].push_back({{"token", r.token},
                             {"scenario", r.scenario},
                             {"cls", r.cls()},
                             {"ds", r.driving_score()},
                             {"rc", r.failed ? 0.0 : 100.0 * r.scores.b2d.route_completion},
                             {"first", first},
                             {"failure", r.failure}});
    }
    d["agents"].push_back(a);
  }
  d["replays"] = ordered_json::array();
  if (!in.replays.empty()) make_dirs(dir + "/replay"), make_dirs(dir + "/videos");
  for (auto& rp : in.replays) {
    const std::string stem = eval::drive_agent_folder(rp.agent) + "_" + rp.route.token;
    d["replays"].push_back(replay_json(rp, dir, stem));
    const std::string rel = "videos/" + stem + ".gif";
    write_file_atomic(dir + "/" + rel, route_gif(rp));
    st.videos.push_back(rel);
  }
  std::string html = assets::kDriveTemplate;
  auto put = [&](const std::string& key, const std::string& value) {
    const size_t at = html.find(key);
    if (at == std::string::npos) throw Error("drive report template lacks " + key);
    html.replace(at, key.size(), value);
  };
  // Last placeholder first, so that nothing inserted can be taken for a later placeholder.
  put("{{JS}}", assets::kDriveJs);
  put("{{DATA}}", json_for_script(d.dump()));
  std::string title;
  for (char c : in.title) title += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  put("{{TITLE}}", title);
  put("{{TITLE}}", title);
  write_file_atomic(dir + "/report.html", html);
  st.html_bytes = html.size();
  return st;
}

}  // namespace prix::report
