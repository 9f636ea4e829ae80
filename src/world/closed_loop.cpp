#include "prix/world/closed_loop.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

#include "episode.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/geom/se2.h"
#include "sim.h"

namespace prix::world {

const char* traffic_mode_name(TrafficMode m) { return m == TrafficMode::Reactive ? "reactive" : "log-replay"; }

TrafficMode parse_traffic_mode(const std::string& s) {
  if (s == "reactive") return TrafficMode::Reactive;
  if (s == "log-replay") return TrafficMode::LogReplay;
  throw Error("unknown --traffic '" + s + "': use reactive (the world's IDM vehicles react to the ego) or log-replay");
}

uint64_t world_seed_of_token(const std::string& token) {
  if (token.size() != 16 || token.find_first_not_of("0123456789abcdef") != std::string::npos)
    throw Error("'" + token + "' is not a world scene token (16 lower-case hex digits, the scene's seed)");
  return std::stoull(token, nullptr, 16);
}

namespace {
constexpr int kForecastSteps = 50;  // a scene's 10 future frames at 2 Hz

// The camera images as the dataset stores them: JPEG at the world's quality, decoded strictly,
// so an agent sees in closed loop what it sees reading the dataset folder.
void jpeg_round_trip(scene::Scene& s, int quality) {
  for (auto& c : s.cameras) {
    if (c.image_rgb.empty()) continue;
    cv::Mat rgb(c.height, c.width, CV_8UC3, c.image_rgb.data()), bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    const std::string bytes = encode_jpeg(bgr.data, bgr.cols, bgr.rows, 3, bgr.step[0], quality, c.name);
    c.image_rgb = decode_jpeg_strict(bytes, c.name).rgb;
  }
}
}  // namespace

struct WorldRollout::Impl {
  WorldConfig cfg;
  uint64_t seed = 0;
  RolloutOptions opt;
  AcceptedSetup acc;
  geom::Pose2 placement;              // local -> global
  std::vector<Actor> actors;          // the driven world: actors[0] is the driven ego
  std::vector<Actor> expert_actors;   // the expert's world (log replay reads its traffic)
  std::vector<Actor> actors_t0;       // both at t = 0
  std::vector<StepRecord> rec;        // steps 0..current of the driven world
  int current = kCurrentStep;         // absolute simulation step of "now"
  scene::Scene scene0;                // the step-0 scene without cameras (map, route, token)

  double t_abs() const { return kT0 + current * kDt; }

  geom::Pose2 to_local(const geom::Pose2& g) const { return geom::to_local(placement, g); }
  geom::Pose2 to_global(const geom::Pose2& l) const { return geom::to_global(placement, l); }

  scene::Scene assemble(bool cameras) const {
    // History from the driven records, future from a fork of the world in which the expert
    // drives on from where the ego is (at step 0: exactly the logged run).
    std::vector<Actor> fork = actors;
    if (current > kCurrentStep) snap_ego_to_path(fork[0]);
    std::vector<StepRecord> future = simulate(fork, acc.setup.net, acc.setup.lights, current, current + kForecastSteps);
    std::vector<StepRecord> all(rec.begin(), rec.end());
    all.insert(all.end(), future.begin() + 1, future.end());
    const Run run{&acc.setup, &all, 0};
    scene::Scene s = assemble_scene(cfg, run, current, seed, hex_token(seed), acc.kind, acc.weather);
    GenerateOptions go;
    go.render = cameras;
    go.hide_hazards = opt.hide_hazards;
    const int step = current - kCurrentStep;
    finish_scene(s, cfg, acc.setup, go, seed, step == 0 ? acc.render_seed : mix_seed(acc.render_seed, 1000 + (uint64_t)step));
    if (cameras) jpeg_round_trip(s, cfg.jpeg_quality);
    for (auto& c : s.cameras) c.image_path.clear();
    return s;
  }
};

WorldRollout::WorldRollout(const WorldConfig& cfg, uint64_t seed, const RolloutOptions& opt) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.cfg = cfg;
  m.cfg.two_stage.enabled = false;  // the scene alone (generate_scene)
  m.seed = seed;
  m.opt = opt;
  GenerateOptions go;
  go.hide_hazards = opt.hide_hazards;
  m.acc = accepted_setup(m.cfg, seed, go);
  m.placement = episode_placement(seed);
  m.actors = m.acc.initial_actors;
  std::vector<StepRecord> head = simulate(m.actors, m.acc.setup.net, m.acc.setup.lights, 0, kCurrentStep);
  m.rec = std::move(head);
  m.actors_t0 = m.actors;
  m.expert_actors = m.actors;
  m.scene0 = m.assemble(false);
}

WorldRollout::~WorldRollout() = default;

int WorldRollout::step() const { return impl_->current - kCurrentStep; }

scene::Scene WorldRollout::observe(bool cameras) const { return impl_->assemble(cameras); }

scene::EgoState WorldRollout::ego() const {
  const Impl& m = *impl_;
  const StepRecord& r = m.rec.back();
  scene::EgoState e;
  e.rear_axle = m.to_global(r.ego_rear);
  if (r.driven) {
    e.vx = r.ego_vx, e.vy = r.ego_vy, e.ax = r.ego_ax, e.ay = r.ego_ay;
  } else {
    e.vx = r.ego_v, e.ax = r.ego_a, e.ay = r.ego_v * r.ego_v * r.ego_kappa;
  }
  e.time_us = m.scene0.current().time_us + (int64_t)step() * 100000;
  return e;
}

void WorldRollout::advance(const scene::EgoState& next) {
  Impl& m = *impl_;
  const double t = m.t_abs();
  if (m.opt.traffic == TrafficMode::Reactive) {
    advance_actors(m.actors, m.acc.setup.net, m.acc.setup.lights, t, true);
  } else {  // the others as in the expert's run, whatever the ego does
    advance_actors(m.expert_actors, m.acc.setup.net, m.acc.setup.lights, t, false);
    for (size_t i = 1; i < m.actors.size(); ++i) {
      Actor& a = m.actors[i];
      const Actor& e = m.expert_actors[i];
      a.s = e.s, a.v = e.v, a.a = e.a, a.committed = e.committed;
      a.center = e.center, a.vx = e.vx, a.vy = e.vy, a.kappa = e.kappa;
    }
  }
  const geom::Pose2 local = m.to_local(next.rear_axle);
  place_ego(m.actors[0], local, std::hypot(next.vx, next.vy), next.ax);
  StepRecord r = record_step(m.actors);
  r.ego_rear = local;
  r.driven = true;
  r.ego_vx = next.vx, r.ego_vy = next.vy, r.ego_ax = next.ax, r.ego_ay = next.ay;
  m.rec.push_back(std::move(r));
  ++m.current;
}

std::vector<scene::Agent> WorldRollout::agents_now() const {
  const Impl& m = *impl_;
  const StepRecord& r = m.rec.back();
  std::vector<scene::Agent> out;
  for (size_t j = 1; j < m.actors.size(); ++j) {
    const Actor& a = m.actors[j];
    scene::Agent ag;
    ag.token = a.token;
    ag.type = a.type;
    ag.box = {m.to_global(r.center[j]), a.length, a.width};
    ag.height = a.height;
    const geom::Vec2 v = scene::is_static_type(a.type) ? geom::Vec2{0, 0} : geom::rotate_to_global(m.placement, {r.vx[j], r.vy[j]});
    ag.vx = v.x, ag.vy = v.y;
    out.push_back(ag);
  }
  return out;
}

std::vector<scene::TrafficLight> WorldRollout::lights_now() const {
  const Impl& m = *impl_;
  std::vector<scene::TrafficLight> out;
  for (auto& [id, ph] : m.acc.setup.net.phase) out.push_back({id, m.acc.setup.lights.red(ph, 0.1 * step())});
  return out;
}

std::vector<geom::Pose2> WorldRollout::expert_run(int steps) const {
  const Impl& m = *impl_;
  std::vector<Actor> a = m.actors_t0;
  std::vector<StepRecord> r = simulate(a, m.acc.setup.net, m.acc.setup.lights, kCurrentStep, kCurrentStep + steps);
  std::vector<geom::Pose2> out;
  for (auto& x : r) out.push_back(m.to_global(x.ego_rear));
  return out;
}

const scene::Map& WorldRollout::map() const { return impl_->scene0.map; }
const geom::Polyline& WorldRollout::route() const { return impl_->scene0.route_centerline; }
const std::vector<std::string>& WorldRollout::route_roadblock_ids() const { return impl_->scene0.route_roadblock_ids; }
const std::string& WorldRollout::scenario() const { return impl_->scene0.scenario; }
const std::string& WorldRollout::token() const { return impl_->scene0.token; }

}  // namespace prix::world
