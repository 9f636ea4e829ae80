// The extra training moments of a train scene (WorldConfig::later_frames, ::perturbed_starts):
// states a closed-loop ego reaches that an open-loop dataset of t = 0 scenes never shows — later
// in the episode (slower, stopped behind the hazard, waiting at the light), and off its path
// (beside the lane centre, pointing away from it) with a future that steers back.
#include <cmath>
#include <memory>
#include <optional>

#include "episode.h"
#include "prix/world/world.h"
#include "sim.h"

namespace prix::world {

namespace {
// The kept later frames of an episode: (offset index, current step) whose expert run passes.
std::vector<std::pair<int, int>> kept_later_frames(const WorldConfig& cfg, uint64_t seed, const AcceptedSetup& acc,
                                                   std::vector<StepRecord>& rec) {
  std::vector<std::pair<int, int>> out;
  if (!cfg.later_frames.enabled) return out;
  int last = kCurrentStep;
  std::vector<std::pair<int, int>> cand;
  for (size_t i = 0; i < cfg.later_frames.offsets_s.size(); ++i) {
    Rng pick(mix_seed(seed ^ 0x1A7E5F5A3E5ull, i));
    if (pick.u() >= cfg.later_frames.probability) continue;
    const int cur = kCurrentStep + (int)std::lround(cfg.later_frames.offsets_s[i] * 10);
    cand.push_back({(int)i, cur});
    last = std::max(last, cur + 50);
  }
  if (cand.empty()) return out;
  std::vector<Actor> actors = acc.initial_actors;
  rec = simulate(actors, acc.setup.net, acc.setup.lights, 0, last);
  const geom::Prepared drivable = drivable_area(acc.setup);
  for (auto& [i, cur] : cand) {
    const std::vector<StepRecord> part(rec.begin(), rec.begin() + cur + 51);
    if (check_run(acc.setup, part, drivable).ok) out.push_back({i, cur});
  }
  return out;
}
std::string later_token(uint64_t seed, int i) { return hex_token(seed, ("l" + std::to_string(i)).c_str()); }

constexpr double kMinPerturbSpeed = 2.0;  // m/s: slower, the ego cannot steer back within the plan

// The run `rec` with the ego displaced at step `current` by `lateral` metres (left +) and turned by
// `heading` radians, over the scene window around it (4 history + 10 future frames): before
// `current` the ego approaches the displaced pose in a straight line along its turned heading;
// after it, the lateral offset l(s) follows the cubic Hermite from (lateral, tan(heading)) to
// (0, 0) over the distance the ego covers in `recovery_s` (at least 5 m), and each pose is turned
// by atan(dl/ds). The path's poses are its tangent frames, so the offset is along each pose's
// normal. Empty when the ego is too slow, or the displaced run leaves the drivable area or
// touches another actor (the world's own check of the window).
std::vector<StepRecord> perturbed_run(const Setup& su, const std::vector<StepRecord>& rec, int current, double lateral,
                                      double heading, double recovery_s, const geom::Prepared& drivable) {
  const int k0 = current - 15, k1 = std::min<int>(current + 50, (int)rec.size() - 1);
  if (rec[current].ego_v < kMinPerturbSpeed) return {};
  std::vector<double> s(rec.size(), 0.0);  // arc length from the current pose, along the ego's run
  for (int k = current + 1; k <= k1; ++k) s[k] = s[k - 1] + std::hypot(rec[k].ego_rear.x - rec[k - 1].ego_rear.x, rec[k].ego_rear.y - rec[k - 1].ego_rear.y);
  for (int k = current - 1; k >= k0; --k) s[k] = s[k + 1] - std::hypot(rec[k].ego_rear.x - rec[k + 1].ego_rear.x, rec[k].ego_rear.y - rec[k + 1].ego_rear.y);
  const double reach = std::max(5.0, rec[current].ego_v * recovery_s), slope0 = std::tan(heading);
  std::vector<StepRecord> out = rec;
  for (int k = k0; k <= k1; ++k) {
    double l = 0, dl = 0;
    if (k <= current) {
      l = lateral + slope0 * s[k], dl = slope0;
    } else if (const double u = s[k] / reach; u < 1) {
      l = lateral * (2 * u * u * u - 3 * u * u + 1) + reach * slope0 * (u * u * u - 2 * u * u + u);
      dl = (lateral * (6 * u * u - 6 * u) + reach * slope0 * (3 * u * u - 4 * u + 1)) / reach;
    }
    geom::Pose2& p = out[k].ego_rear;
    p = {p.x - l * std::sin(p.heading), p.y + l * std::cos(p.heading), geom::wrap_angle(p.heading + std::atan(dl))};
  }
  const std::vector<StepRecord> window(out.begin() + k0, out.begin() + k1 + 1);
  if (!check_run(su, window, drivable).ok) return {};
  return out;
}

// One training moment of an episode: its run, current step, token and render seed.
struct Moment {
  const std::vector<StepRecord>* rec;
  int current;
  std::string token;
  uint64_t render_seed;
  int index;  // 0 = the scene itself (t = 0), 1 + i = later frame i: the perturbation draw's key
};

// The perturbed copy of moment m (cfg.perturbed_starts), or nothing (not drawn, or refused).
std::optional<std::pair<std::vector<StepRecord>, std::string>> perturbed_moment(const WorldConfig& cfg, uint64_t seed,
                                                                                const AcceptedSetup& acc, const Moment& m,
                                                                                const geom::Prepared& drivable) {
  const auto& ps = cfg.perturbed_starts;
  if (!ps.enabled) return std::nullopt;
  Rng draw(mix_seed(seed ^ 0xD71F7ED5EEDull, (uint64_t)m.index));
  if (draw.u() >= ps.probability) return std::nullopt;
  const double lateral = draw.u(-ps.lateral_m, ps.lateral_m), heading = draw.u(-ps.heading_rad, ps.heading_rad);
  std::vector<StepRecord> run = perturbed_run(acc.setup, *m.rec, m.current, lateral, heading, ps.recovery_s, drivable);
  if (run.empty()) return std::nullopt;
  return std::make_pair(std::move(run), hex_token(seed, ("d" + std::to_string(m.index)).c_str()));
}

// Every extra moment of the scene of `seed`, in token order; `emit(run, current, token, render
// seed)` is called for each (the caller assembles, renders or only lists it).
template <class Emit>
void for_each_training_moment(const WorldConfig& cfg, uint64_t seed, const AcceptedSetup& acc, Emit&& emit) {
  std::vector<StepRecord> later_rec;
  std::vector<Moment> moments{{&acc.rec, kCurrentStep, hex_token(seed), acc.render_seed, 0}};
  for (auto& [i, cur] : kept_later_frames(cfg, seed, acc, later_rec))
    moments.push_back({&later_rec, cur, later_token(seed, i), mix_seed(acc.render_seed, 300 + (uint64_t)i), 1 + i});
  std::unique_ptr<const geom::Prepared> drivable;  // (Prepared does not move)
  if (cfg.perturbed_starts.enabled) drivable.reset(new geom::Prepared(drivable_area(acc.setup)));
  for (const Moment& m : moments) {
    if (m.index > 0) emit(*m.rec, m.current, m.token, m.render_seed);
    if (!drivable) continue;
    if (auto p = perturbed_moment(cfg, seed, acc, m, *drivable))
      emit(p->first, m.current, p->second, mix_seed(acc.render_seed, 500 + (uint64_t)m.index));
  }
}

WorldConfig single_frame(const WorldConfig& cfg) {
  WorldConfig one = cfg;
  one.two_stage.enabled = false;
  return one;
}
}  // namespace

std::vector<scene::Scene> training_moments(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt) {
  if (!cfg.later_frames.enabled && !cfg.perturbed_starts.enabled) return {};
  const WorldConfig one = single_frame(cfg);
  const AcceptedSetup acc = accepted_setup(one, seed, opt);
  std::vector<scene::Scene> out;
  for_each_training_moment(one, seed, acc, [&](const std::vector<StepRecord>& rec, int current, const std::string& token,
                                               uint64_t render_seed) {
    const Run run{&acc.setup, &rec, 0};
    scene::Scene s = assemble_scene(one, run, current, seed, token, acc.kind, acc.weather);
    finish_scene(s, one, acc.setup, opt, seed, render_seed);
    out.push_back(std::move(s));
  });
  return out;
}

std::vector<std::string> training_moment_tokens(const WorldConfig& cfg, uint64_t seed) {
  if (!cfg.later_frames.enabled && !cfg.perturbed_starts.enabled) return {};
  const WorldConfig one = single_frame(cfg);
  const AcceptedSetup acc = accepted_setup(one, seed, {});
  std::vector<std::string> out;
  for_each_training_moment(one, seed, acc, [&](const std::vector<StepRecord>&, int, const std::string& token, uint64_t) {
    out.push_back(token);
  });
  return out;
}

std::vector<scene::Scene> later_frames(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt) {
  WorldConfig only = cfg;
  only.perturbed_starts.enabled = false;
  return cfg.later_frames.enabled ? training_moments(only, seed, opt) : std::vector<scene::Scene>{};
}

std::vector<std::string> later_frame_tokens(const WorldConfig& cfg, uint64_t seed) {
  WorldConfig only = cfg;
  only.perturbed_starts.enabled = false;
  return cfg.later_frames.enabled ? training_moment_tokens(only, seed) : std::vector<std::string>{};
}

}  // namespace prix::world
