#include "prix/report/report.h"

#include "prix/core/build_info.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/hash.h"
#include "prix/train/run_folder.h"
#include "prix/core/image_io.h"
#include "prix/geom/se2.h"
#include "prix/viz/curves.h"

namespace prix::report {

namespace assets {
extern const char* const kTemplate;
extern const char* const kCss;
extern const char* const kJs;
}  // namespace assets

namespace {
namespace fs = std::filesystem;
using json = nlohmann::json;
using geom::Pose2;
using geom::Vec2;

// Non-finite -> null: the page shows "n/a".
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
// Picture coordinates: centimetres are plenty and keep the page small.
double r2(double v) { return std::round(v * 100.0) / 100.0; }
json pt(const Vec2& p) { return json::array({r2(p.x), r2(p.y)}); }

// Map geometry is drawn around the ego only: clipped to this ego-frame window, simplified
// (Douglas-Peucker, 5 cm) and rounded to 1 dm, which keeps a picture scene's map near 10 KB.
constexpr double kWinBack = 50, kWinFront = 100, kWinSide = 75;

void simplify(const std::vector<Vec2>& p, size_t a, size_t b, double eps, std::vector<char>& keep) {
  if (b <= a + 1) return;
  const Vec2 d{p[b].x - p[a].x, p[b].y - p[a].y};
  const double len = std::hypot(d.x, d.y);
  double best = -1;
  size_t at = a;
  for (size_t k = a + 1; k < b; ++k) {
    const double e = len > 1e-9 ? std::fabs(d.x * (p[k].y - p[a].y) - d.y * (p[k].x - p[a].x)) / len
                                : std::hypot(p[k].x - p[a].x, p[k].y - p[a].y);
    if (e > best) best = e, at = k;
  }
  if (best <= eps) return;
  keep[at] = 1;
  simplify(p, a, at, eps, keep);
  simplify(p, at, b, eps, keep);
}
std::vector<Vec2> simplified(const std::vector<Vec2>& p) {
  if (p.size() < 3) return p;
  std::vector<char> keep(p.size(), 0);
  keep.front() = keep.back() = 1;
  simplify(p, 0, p.size() - 1, 0.05, keep);
  std::vector<Vec2> o;
  for (size_t k = 0; k < p.size(); ++k)
    if (keep[k]) o.push_back(p[k]);
  return o;
}
// Sutherland-Hodgman against the window (closed rings) / split at the window (open lines).
std::vector<Vec2> clip_ring(std::vector<Vec2> r) {
  struct Edge { int axis; double v; bool keep_less; };
  const Edge edges[4] = {{0, kWinFront, true}, {0, -kWinBack, false}, {1, kWinSide, true}, {1, -kWinSide, false}};
  for (auto& e : edges) {
    if (r.empty()) break;
    auto in = [&](const Vec2& q) { const double c = e.axis ? q.y : q.x; return e.keep_less ? c <= e.v : c >= e.v; };
    std::vector<Vec2> o;
    for (size_t k = 0; k < r.size(); ++k) {
      const Vec2 &a = r[k], &b = r[(k + 1) % r.size()];
      const bool ia = in(a), ib = in(b);
      if (ia) o.push_back(a);
      if (ia != ib) {
        const double ca = e.axis ? a.y : a.x, cb = e.axis ? b.y : b.x, t = (e.v - ca) / (cb - ca);
        o.push_back({a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)});
      }
    }
    r = std::move(o);
  }
  return r;
}
std::vector<std::vector<Vec2>> clip_line(const std::vector<Vec2>& l) {
  std::vector<std::vector<Vec2>> out(1);
  for (auto& q : l) {
    if (q.x <= kWinFront && q.x >= -kWinBack && std::fabs(q.y) <= kWinSide) {
      out.back().push_back(q);
    } else if (!out.back().empty()) {
      out.back().push_back(q);  // one point past the edge so that the line reaches it
      out.emplace_back();
    }
  }
  std::vector<std::vector<Vec2>> o;
  for (auto& x : out)
    if (x.size() >= 2) o.push_back(std::move(x));
  return o;
}
json coarse(const std::vector<Vec2>& p) {
  json a = json::array();
  for (auto& q : p) a.push_back(json::array({std::round(q.x * 10) / 10, std::round(q.y * 10) / 10}));
  return a;
}

json ring_json(const std::vector<Vec2>& g, const Pose2& ego) {
  json a = json::array();
  for (auto& p : g) a.push_back(pt(geom::to_local(ego, p)));
  return a;
}

uint64_t splitmix(uint64_t& s) { return splitmix64_next(s); }

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M UTC", &tm);
  return b;
}

// Ground point (ego frame, z = 0) -> pixel of one camera (before any resize), if in front of it.
std::optional<cv::Point2f> project(const scene::Camera& c, Vec2 p) {
  const double d[3] = {p.x - c.translation[0], p.y - c.translation[1], 0.0 - c.translation[2]};
  double pc[3];
  for (int a = 0; a < 3; ++a) pc[a] = c.rotation[0 * 3 + a] * d[0] + c.rotation[1 * 3 + a] * d[1] + c.rotation[2 * 3 + a] * d[2];
  if (pc[2] < 0.5) return std::nullopt;
  return cv::Point2f((float)(c.fx * pc[0] / pc[2] + c.cx), (float)(c.fy * pc[1] / pc[2] + c.cy));
}

// Polylines of an ego-frame trajectory in one camera (scaled pixels), split where it leaves the
// view, densified so that the line follows the ground between the 2 Hz poses.
json camera_lines(const scene::Camera& c, const std::vector<Pose2>& poses, double scale) {
  std::vector<Vec2> pts{{0, 0}};
  for (auto& q : poses) {
    const Vec2 a = pts.back(), b{q.x, q.y};
    for (int k = 1; k <= 8; ++k) pts.push_back({a.x + (b.x - a.x) * k / 8.0, a.y + (b.y - a.y) * k / 8.0});
  }
  json lines = json::array(), cur = json::array();
  const double margin = 0.5 * c.width;
  for (auto& p : pts) {
    auto px = project(c, p);
    const bool in = px && px->x > -margin && px->x < c.width + margin && px->y > -margin && px->y < c.height + margin;
    if (!in) {
      if (cur.size() >= 2) lines.push_back(cur);
      cur = json::array();
      continue;
    }
    cur.push_back(json::array({std::round(px->x * scale * 10) / 10, std::round(px->y * scale * 10) / 10}));
  }
  if (cur.size() >= 2) lines.push_back(cur);
  return lines;
}

// Simulated states sampled at 0.5 s, in the ego frame: the plan when the agent cannot re-plan.
std::vector<Pose2> plan_from_simulated(const eval::States& sim, const Pose2& ego) {
  std::vector<Pose2> out;
  for (size_t k = 5; k < sim.size(); k += 5) out.push_back(geom::to_local(ego, Pose2{sim[k].x, sim[k].y, sim[k].heading}));
  return out;
}

json poses_json(const std::vector<Pose2>& p) {
  json a = json::array();
  for (auto& q : p) a.push_back(json::array({r2(q.x), r2(q.y)}));
  return a;
}

struct Picture {
  json j;
  int images = 0;
  std::string warning;
};

// The picture scene's data: the scene (with its cameras) where it loads, and a scorer (the
// results' own, else built from the scene); why there are no images when there are none.
struct PictureInputs {
  std::optional<scene::Scene> scene;
  std::shared_ptr<const eval::SceneScorer> scorer;
  std::string why_no_images, warning;
};

PictureInputs picture_inputs(size_t i, const ReportInput& in) {
  PictureInputs p;
  if (in.load_scene) {
    try {
      p.scene = in.load_scene(i);
    } catch (const std::exception& e) {
      p.why_no_images = std::string("scene could not be loaded: ") + e.what();
    }
  } else {
    p.why_no_images = "this run keeps no camera images";
  }
  for (auto& a : in.agents)
    if ((*a.results)[i].scorer) {
      p.scorer = (*a.results)[i].scorer;
      break;
    }
  if (!p.scorer && p.scene) {
    try {
      p.scorer = std::make_shared<eval::SceneScorer>(*p.scene, in.version);
    } catch (const std::exception& e) {
      p.warning = std::string("scorer: ") + e.what();
    }
  }
  return p;
}

// The BEV's map layers in the ego frame, clipped and simplified: from the scene's map, else the
// scorer's drivable area.
json bev_map_json(const scene::Scene* sc, const eval::SceneScorer* scorer, const Pose2& ego) {
  json map = json::array();
  auto add = [&](const char* layer, const std::vector<Vec2>& g, bool closed = true) {
    if (g.size() < 2) return;
    std::vector<Vec2> local;
    for (auto& p : g) local.push_back(geom::to_local(ego, p));
    if (closed) {
      auto r = simplified(clip_ring(local));
      if (r.size() >= 3) map.push_back({{"l", layer}, {"p", coarse(r)}, {"c", true}});
    } else {
      for (auto& part : clip_line(local)) map.push_back({{"l", layer}, {"p", coarse(simplified(part))}, {"c", false}});
    }
  };
  if (sc) {
    const auto& m = sc->map;
    for (auto& a : m.carparks) add("carpark", a.polygon);
    for (auto& r : m.roadblocks) add("road", r.polygon);
    for (auto& r : m.roadblock_connectors) add("road", r.polygon);
    for (auto& a : m.intersections) add("intersection", a.polygon);
    for (auto& a : m.walkways) add("walkway", a.polygon);
    for (auto& a : m.crosswalks) add("crosswalk", a.polygon);
    for (auto& l : m.lanes) add("lane", l.centerline, false);
    for (auto& l : m.lane_connectors) add("lane", l.centerline, false);
    for (auto& k : m.markings) add(k.yellow ? "marking_yellow" : "marking", k.line, false);
  }
  if (map.empty() && scorer)
    for (auto& p : scorer->cache().drivable.polygons)
      add(p.layer == eval::MapLayer::Carpark ? "carpark"
          : p.layer == eval::MapLayer::Intersection ? "intersection"
          : (p.layer == eval::MapLayer::Lane || p.layer == eval::MapLayer::LaneConnector) ? "lane_area" : "road",
          p.ring);
  return map;
}

// What the scorer knows: the route (a point every 2 m), the objects at t = 0 with the path of
// their centres over the scored 4 s, and PDM-Closed's states.
void add_scorer_layers(json& bev, const eval::SceneScorer& scorer, const Pose2& ego) {
  const auto& c = scorer.cache();
  json route = json::array();
  double last = -1e9;
  for (size_t k = 0; k < c.centerline.states.size(); ++k)
    if (k + 1 == c.centerline.states.size() || c.centerline.progress[k] - last >= 2.0) {
      route.push_back(pt(geom::to_local(ego, Vec2{c.centerline.states[k].x, c.centerline.states[k].y})));
      last = c.centerline.progress[k];
    }
  bev["route"] = route;
  const auto& obs = c.observation;
  json objs = json::array();
  if (obs.num_steps() > 0)
    for (auto& o : obs.at(0)) {
      json f = json::array();
      for (int t = 0; t <= std::min(40, obs.num_steps() - 1); t += 5)
        for (auto& q : obs.at(t))
          if (q.token == o.token) f.push_back(pt(geom::to_local(ego, q.centroid)));
      objs.push_back({{"id", o.token},
                      {"type", o.red_light ? std::string("red_light") : std::string(scene::agent_type_name(o.type))},
                      {"p", ring_json(o.ring, ego)},
                      {"f", f}});
    }
  bev["objects"] = objs;
  json pdm = json::array();
  for (auto& s : scorer.pdm_states()) pdm.push_back(pt(geom::to_local(ego, Vec2{s.x, s.y})));
  bev["pdm"] = pdm;
}

// One agent on the picture scene: its simulated path, its plan (replanned where the agent can,
// else read off the simulated path) and its failures with the ego box (and object) at that step.
json agent_json(const AgentRun& a, size_t i, const ReportInput& in, const PictureInputs& pin, const Pose2& ego,
                std::vector<Pose2>* plan_out) {
  const auto& r = (*a.results)[i];
  json aj;
  aj["name"] = a.name;
  if (!r.valid) {
    aj["invalid"] = r.error;
    return aj;
  }
  json sim = json::array();
  for (auto& s : r.simulated) sim.push_back(pt(geom::to_local(ego, Vec2{s.x, s.y})));
  aj["sim"] = sim;
  std::vector<Pose2> plan;
  bool replanned = false;
  if (a.plan && pin.scene && pin.scorer) {
    try {
      plan = a.plan(*pin.scene, *pin.scorer);
      replanned = true;
    } catch (const std::exception&) {
    }
  }
  if (!replanned) plan = plan_from_simulated(r.simulated, ego);
  aj["plan"] = poses_json(plan);
  aj["plan_source"] = replanned ? "planned" : "simulated";
  *plan_out = plan;
  json fl = json::array();
  const eval::SceneScorer* scorer = pin.scorer.get();
  for (auto& f : failures(r.row, in.version, scorer, &r.simulated)) {
    json fj{{"m", f.metric}, {"text", f.text}, {"step", f.step}};
    if (f.step >= 0 && f.step < (int)r.simulated.size()) {
      const auto& s = r.simulated[f.step];
      auto e = eval::ego_coords(s.x, s.y, s.heading);
      fj["ego"] = ring_json({e.c[0], e.c[1], e.c[2], e.c[3]}, ego);
      const std::string tok = f.metric == "NC" ? r.row.collision_token : f.metric == "TTC" ? r.row.ttc_token : "";
      if (scorer && !tok.empty() && f.step < scorer->cache().observation.num_steps())
        for (auto& o : scorer->cache().observation.at(f.step))
          if (o.token == tok) fj["obj"] = ring_json(o.ring, ego);
    }
    fl.push_back(fj);
  }
  aj["failures"] = fl;
  return aj;
}

// The cameras, resized to max_image_width and written as JPEGs beside the page, with the expert's
// and each plan's line on each.
json cameras_json(const scene::Scene& sc, size_t i, const ReportOptions& opt, const std::string& files_dir,
                  const std::string& files_rel, const std::vector<Pose2>& expert,
                  const std::vector<std::pair<std::string, std::vector<Pose2>>>& plans, int* images) {
  json cams = json::array();
  for (auto& c : sc.cameras) {
    if (c.image_rgb.empty() || c.width <= 0 || c.height <= 0 || c.image_rgb.size() != (size_t)c.width * c.height * 3) continue;
    const double scale = std::min(1.0, (double)opt.max_image_width / c.width);
    const int w = std::max(1, (int)std::lround(c.width * scale)), h = std::max(1, (int)std::lround(c.height * scale));
    cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.image_rgb.data())), bgr, small;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    if (scale < 1.0)
      cv::resize(bgr, small, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    else
      small = bgr;
    const std::string name = "s" + std::to_string(i) + "_" + c.name + ".jpg";
    write_file_atomic(files_dir + "/" + name, encode_jpeg(small.data, small.cols, small.rows, 3, small.step[0], opt.jpeg_quality, name));
    ++*images;
    json cj{{"name", c.name}, {"src", files_rel + "/" + name}, {"w", w}, {"h", h}};
    json lines;
    if (!expert.empty()) lines["expert"] = camera_lines(c, expert, scale);
    for (auto& [name_, p] : plans) lines[name_] = camera_lines(c, p, scale);
    cj["lines"] = lines;
    cams.push_back(cj);
  }
  return cams;
}

// Everything the scene view draws for one picture scene.
Picture picture_scene(size_t i, const ReportInput& in, const ReportOptions& opt, const std::string& files_dir,
                      const std::string& files_rel) {
  Picture out;
  json& j = out.j;
  PictureInputs pin = picture_inputs(i, in);
  out.warning = pin.warning;
  const auto& sc = pin.scene;
  const auto& scorer = pin.scorer;
  if (!sc && !scorer) {
    j["error"] = pin.why_no_images.empty() ? "no scene data" : pin.why_no_images;
    out.warning = j["error"];
    return out;
  }
  const Pose2 ego = sc ? sc->current().rear_axle : scorer->cache().ego.rear_axle;
  json bev;
  bev["map"] = bev_map_json(sc ? &*sc : nullptr, scorer.get(), ego);
  if (scorer) add_scorer_layers(bev, *scorer, ego);
  std::vector<Pose2> expert;
  if (sc && sc->ego.size() >= (size_t)sc->current_index + 9) expert = sc->future_trajectory(8);
  bev["expert"] = poses_json(expert);
  {
    auto e = geom::box_corners(geom::ego_box(Pose2{0, 0, 0}));
    bev["ego"] = json::array({pt(e[0]), pt(e[1]), pt(e[2]), pt(e[3])});
  }
  json agents = json::array();
  std::vector<std::pair<std::string, std::vector<Pose2>>> plans;
  for (auto& a : in.agents) {
    std::vector<Pose2> plan;
    json aj = agent_json(a, i, in, pin, ego, &plan);
    if (!aj.contains("invalid")) plans.emplace_back(a.name, plan);
    agents.push_back(aj);
  }
  bev["agents"] = agents;
  j["bev"] = bev;
  json cams = sc ? cameras_json(*sc, i, opt, files_dir, files_rel, expert, plans, &out.images) : json::array();
  std::string why_no_images = pin.why_no_images;
  if (sc && cams.empty()) why_no_images = "this scene carries none";
  j["cameras"] = cams;
  if (cams.empty()) j["no_images"] = why_no_images;
  return out;
}

// Means per agent over a subset of scenes, by the one aggregation (eval::summarize).
json summary_json(const std::vector<eval::SceneResult>& res, const std::vector<size_t>* subset, eval::ScorerVersion v) {
  eval::ScoreSummary s;
  if (subset) {
    std::vector<eval::SceneResult> part;
    part.reserve(subset->size());
    for (size_t i : *subset) {
      eval::SceneResult t;  // only what summarize reads
      t.valid = res[i].valid;
      t.row = res[i].row;
      t.row.off_road.clear(), t.row.collided.clear();
      part.push_back(std::move(t));
    }
    s = eval::summarize(part, v);
  } else {
    s = eval::summarize(res, v);
  }
  json j;
  j["score"] = number(s.score);
  j["valid"] = s.valid;
  j["invalid"] = s.invalid;
  for (auto& [k, x] : s.metrics) j["metrics"][k] = number(x);
  return j;
}

std::string replace_once(std::string s, const std::string& key, const std::string& value) {
  auto p = s.find(key);
  if (p == std::string::npos) throw Error("report template has no " + key);
  return s.replace(p, key.size(), value);
}
}  // namespace

namespace {
// The page's metadata rows.
json meta_json(const ReportInput& in, size_t n, bool v2) {
  json meta = json::array();
  meta.push_back({"metric", std::string(v2 ? "EPDMS" : "PDMS")});
  meta.push_back({"scorer version", std::string(v2 ? "navsim-v2.2" : "navsim-v1.1")});
  for (auto& [k, v] : in.meta) meta.push_back({k, v});
  meta.push_back({"scenes", std::to_string(n)});
  meta.push_back({"prix", prix_version()});
  meta.push_back({"date", utc_now()});
  return meta;
}

// Per agent: the summary, every scene's score, metrics, failed-metric mask and first reason, and
// the summaries per scenario kind.
json agent_table_json(const AgentRun& a, size_t n, const std::map<std::string, std::vector<size_t>>& by_kind,
                      eval::ScorerVersion version) {
  const auto& names = metric_names(version);
  const auto& res = *a.results;
  json aj;
  aj["name"] = a.name;
  aj["summary"] = summary_json(res, nullptr, version);
  json valid = json::array(), score = json::array(), pdm = json::array(), ep_raw = json::array(), failed = json::array(),
       reason = json::array();
  std::map<std::string, json> cols;
  for (auto& c : names) cols[c] = json::array();
  for (size_t i = 0; i < n; ++i) {
    const auto& r = res[i];
    valid.push_back(r.valid ? 1 : 0);
    if (!r.valid) {
      score.push_back(nullptr), pdm.push_back(nullptr), ep_raw.push_back(nullptr), failed.push_back(0);
      for (auto& c : names) cols[c].push_back(nullptr);
      reason.push_back("invalid: " + r.error);
      continue;
    }
    score.push_back(number(r.row.score));
    pdm.push_back(number(r.pdm_row.score));
    ep_raw.push_back(number(r.row.progress_raw));
    for (auto& c : names) cols[c].push_back(number(metric_value(r.row, c)));
    auto fl = failures(r.row, version, r.scorer.get(), &r.simulated);
    int mask = 0;
    for (auto& f : fl)
      for (size_t m = 0; m < names.size(); ++m)
        if (names[m] == f.metric) mask |= 1 << m;
    failed.push_back(mask);
    reason.push_back(fl.empty() ? std::string() : fl.front().metric + ": " + fl.front().text);
  }
  aj["valid"] = valid;
  aj["score"] = score;
  aj["pdm"] = pdm;
  aj["ep_raw"] = ep_raw;
  for (auto& c : names) aj["m"][c] = cols[c];
  aj["failed"] = failed;
  aj["reason"] = reason;
  json kinds;
  for (auto& [k, idx] : by_kind) kinds[k] = summary_json(res, &idx, version);
  aj["by_kind"] = kinds;
  return aj;
}

// The picture scenes: the first agent's worst `worst_images` valid scenes (lowest score first),
// then a seeded sample of `sample_images` others in scene order. Returns the rule in words.
std::string picture_picks(const ReportInput& in, size_t n, const ReportOptions& opt, std::vector<size_t>& pick, size_t& n_worst) {
  const auto& res = *in.agents[0].results;
  std::vector<size_t> order;
  for (size_t i = 0; i < n; ++i)
    if (res[i].valid) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const double sa = std::isfinite(res[a].row.score) ? res[a].row.score : -1, sb = std::isfinite(res[b].row.score) ? res[b].row.score : -1;
    return sa < sb;
  });
  std::vector<char> taken(n, 0);
  for (size_t k = 0; k < order.size() && (int)pick.size() < std::max(0, opt.worst_images); ++k) pick.push_back(order[k]), taken[order[k]] = 1;
  n_worst = pick.size();
  std::vector<size_t> rest;
  for (size_t i = 0; i < n; ++i)
    if (!taken[i]) rest.push_back(i);
  uint64_t s = opt.seed ^ 0x5052495852505254ull;
  for (size_t k = rest.size(); k > 1; --k) std::swap(rest[k - 1], rest[splitmix(s) % k]);
  const size_t m = std::min(rest.size(), (size_t)std::max(0, opt.sample_images));
  std::vector<size_t> sample(rest.begin(), rest.begin() + m);
  std::sort(sample.begin(), sample.end());
  for (size_t i : sample) pick.push_back(i);
  return "pictures for the " + std::to_string(std::min<size_t>(order.size(), std::max(0, opt.worst_images))) + " lowest " +
         in.agents[0].name + " scores and a sample of " + std::to_string(m) + " other scenes (seed " + std::to_string(opt.seed) + ")";
}

json charts_json(const std::vector<Chart>& in_charts) {
  json charts = json::array();
  for (auto& c : in_charts) {
    json cj{{"title", c.title}, {"x", c.x_label}, {"y", c.y_label}, {"log_y", c.log_y}};
    json ser = json::array();
    for (auto& s : c.series) {
      json pts = json::array();
      for (auto& [x, y] : s.points)
        if (std::isfinite(x) && std::isfinite(y) && (!c.log_y || y > 0)) pts.push_back(json::array({x, y}));
      if (!pts.empty()) ser.push_back({{"name", s.name}, {"p", pts}});
    }
    cj["series"] = ser;
    charts.push_back(cj);
  }
  return charts;
}

// The page: the template with the data, scripts, styles and the escaped title put in.
std::string page_html(const json& d, const ReportInput& in) {
  const std::string data = json_for_script(d.dump(-1, ' ', false, json::error_handler_t::replace));
  std::string html = assets::kTemplate;
  std::string title = in.title;
  for (auto& [k, v] : in.meta)
    if (k == "agent" || k == "dataset") title += " · " + v;
  std::string esc;
  for (char c : title) esc += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  // Last placeholder first: each is found at its template position before anything inserted
  // after it, so a name holding "{{DATA}}" cannot take the data's place.
  html = replace_once(html, "{{JS}}", assets::kJs);
  html = replace_once(html, "{{DATA}}", data);
  html = replace_once(html, "{{CSS}}", assets::kCss);
  html = replace_once(html, "{{TITLE}}", esc);
  return html;
}
}  // namespace

ReportStats write_html_report(const std::string& dir, const ReportInput& in, const ReportOptions& opt) {
  if (in.agents.empty()) throw Error("report: no agents");
  const size_t n = in.agents[0].results ? in.agents[0].results->size() : 0;
  for (auto& a : in.agents)
    if (!a.results || a.results->size() != n)
      throw Error("report: agent '" + a.name + "' has " + std::to_string(a.results ? a.results->size() : 0) +
                  " scenes, the first agent " + std::to_string(n));
  if (!in.scenes.empty() && in.scenes.size() != n)
    throw Error("report: " + std::to_string(in.scenes.size()) + " scene infos for " + std::to_string(n) + " scenes");
  ReportStats st;
  st.scenes = n;
  make_dirs(dir);
  const std::string files_rel = "report_files";
  const std::string files_dir = dir + "/" + files_rel;
  fs::remove_all(files_dir);
  make_dirs(files_dir);
  const bool v2 = in.version == eval::ScorerVersion::V2_2;

  json d;
  d["format"] = "prix-report/1";
  d["title"] = in.title;
  d["score_name"] = v2 ? "EPDMS" : "PDMS";
  d["metrics"] = metric_names(in.version);
  d["meta"] = meta_json(in, n, v2);

  json tok = json::array(), kind = json::array(), weather = json::array();
  std::map<std::string, std::vector<size_t>> by_kind;
  for (size_t i = 0; i < n; ++i) {
    const auto& r0 = (*in.agents[0].results)[i];
    std::string k = !in.scenes.empty() && !in.scenes[i].kind.empty() ? in.scenes[i].kind : r0.name;
    if (k.empty()) k = "n/a";
    tok.push_back(r0.token);
    kind.push_back(k);
    weather.push_back(in.scenes.empty() ? std::string() : in.scenes[i].weather);
    by_kind[k].push_back(i);
  }
  d["scenes"] = {{"token", tok}, {"kind", kind}, {"weather", weather}};

  json agents = json::array();
  for (auto& a : in.agents) agents.push_back(agent_table_json(a, n, by_kind, in.version));
  d["agents"] = agents;

  std::vector<size_t> pick;
  size_t n_worst = 0;
  d["picture_rule"] = picture_picks(in, n, opt, pick, n_worst);
  json details = json::object();
  for (size_t k = 0; k < pick.size(); ++k) {
    const size_t i = pick[k];
    Picture p;
    try {
      p = picture_scene(i, in, opt, files_dir, files_rel);
    } catch (const std::exception& e) {
      p.j = json{{"error", std::string("could not draw this scene: ") + e.what()}};
      p.warning = p.j["error"];
    }
    p.j["worst"] = k < n_worst;
    st.images += p.images;
    if (!p.warning.empty()) st.warnings.push_back((*in.agents[0].results)[i].token + ": " + p.warning);
    details[std::to_string(i)] = p.j;
  }
  st.picture_scenes = pick.size();
  d["details"] = details;
  d["charts"] = charts_json(in.charts);
  const std::string html = page_html(d, in);
  write_file_atomic(dir + "/report.html", html);
  st.html_bytes = html.size();
  return st;
}

std::string json_for_script(const std::string& dumped) {
  // Outside strings JSON holds none of these characters, so replacing bytes keeps the value.
  std::string out;
  out.reserve(dumped.size() + dumped.size() / 16);
  for (size_t i = 0; i < dumped.size(); ++i) {
    const char c = dumped[i];
    if (c == '<') out += "\\u003c";
    else if (c == '>') out += "\\u003e";
    else if (c == '&') out += "\\u0026";
    else if (c == '\xe2' && i + 2 < dumped.size() && dumped[i + 1] == '\x80' && (dumped[i + 2] == '\xa8' || dumped[i + 2] == '\xa9')) {
      out += dumped[i + 2] == '\xa8' ? "\\u2028" : "\\u2029";  // line / paragraph separators
      i += 2;
    } else {
      out += c;
    }
  }
  return out;
}

std::vector<Chart> training_charts(const std::string& run_dir, const std::string& run_name) {
  std::vector<Chart> out;
  const std::string m = run_dir + "/" + train::run_folder::kMetrics, v = run_dir + "/" + train::run_folder::kValidation;
  auto convert = [](const std::vector<viz::Series>& s, double scale) {
    std::vector<ChartSeries> o;
    for (auto& x : s) {
      ChartSeries c{x.name, {}};
      for (auto [a, b] : x.points) c.points.push_back({a, b * scale});
      o.push_back(std::move(c));
    }
    return o;
  };
  if (file_exists(m)) {
    Chart c{run_name + ": training losses", "step", "loss", true, {}};
    c.series = convert(viz::series_from_csv(m, "step", {}, {"epoch", "lr", "samples_per_s"}), 1.0);
    out.push_back(std::move(c));
  }
  if (file_exists(v)) {
    Chart c{run_name + ": validation PDMS", "epoch", "0-100", false, {}};
    c.series = convert(viz::series_from_csv(v, "epoch", {}, {"scenes"}), 100.0);
    out.push_back(std::move(c));
  }
  return out;
}

std::string prix_version() {
  const std::string rev = build_git_revision();
  return std::string(PRIX_VERSION_STRING) + (rev == "unknown" ? "" : " (git " + rev.substr(0, 12) + (rev.find("+dirty") != std::string::npos ? "+dirty" : "") + ")");
}

}  // namespace prix::report
