// The synthetic driving world: scenario catalogue, traffic + expert simulation, and the entry
// point that turns a seed into a complete scene::Scene (map, 4 history + 10 future frames at
// 2 Hz, agents, traffic lights, route, command, rendered cameras). Torch-free.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "prix/core/config.h"
#include "prix/scene/scene.h"

namespace prix::world {

struct WorldConfig {
  // Scenario kind -> relative weight (names: scenario_kinds()). Zero disables a kind.
  std::vector<std::pair<std::string, double>> scenario_weights;
  std::vector<std::pair<std::string, double>> weather_weights;
  int camera_width = 480, camera_height = 270;  // per camera; 16:9, scaled nuPlan rig
  int jpeg_quality = 90;
  double val_fraction = 0.1, test_fraction = 0.1;
  int max_attempts = 30;  // rejection sampling of scenes whose expert run fails validation
  int agents_hz = 2;      // agent track frames: 2 (one per ego frame, NAVSIM) or 10 (every sim step)
  bool render = true;
  // Curation, as NAVSIM curates navtrain/navtest (its paper, section 4): a generated scene is
  // kept only when the constant-velocity agent fails it (PDMS below `constant_velocity_below`)
  // and the logged expert passes it (PDMS at least `expert_at_least`); NAVSIM uses 0.8 for both.
  // The world cannot score: generate_dataset asks DatasetOptions::filter (eval/curation.h).
  struct Curation {
    bool enabled = false;
    double constant_velocity_below = 0.8;
    double expert_at_least = 0.8;
    int max_candidates_per_scene = 50;  // give up (error) after scenes x this many candidates
  } curation;
  // NAVSIM v2.2's two-stage pseudo-simulation (spec navsim-scoring.md 2.7) on world scenes, for
  // `prix eval --two-stage`: each scene also gets its frame 0.5 s earlier (same log, so EC pairs
  // them) and, per offset, a synthetic follow-up pair (now at t = 4.0 s, previous at 3.5 s) from a
  // run in which the ego was moved along its path by that offset at t = 2.0 s. Our construction:
  // NAVSIM renders its follow-ups from perturbed human end states (docs/eval.md).
  struct TwoStage {
    bool enabled = false;
    std::vector<double> followup_offsets_m{-2.0, 0.0, 2.0};
  } two_stage;
  // Extra training moments for closed-loop driving (docs/closed-loop.md, "Training for the closed
  // loop"): each train-split scene also gets the same episode's frames `offsets_s` later (the
  // expert driving on, the traffic as it went), each kept with `probability` (a hash of seed and
  // offset decides). These are the states an ego reaches after a scene's t = 0 — slower, closer to
  // the hazard, stopped behind it or at the light — that t = 0 scenes never show, so an open-loop
  // trained planner has no plan for them. Off by default (the world stays as it was); a frame
  // whose expert run fails the world's check is left out. Tokens: the scene's + "l<i>".
  struct LaterFrames {
    bool enabled = false;
    std::vector<double> offsets_s{2.5, 5.0};
    double probability = 1.0;
  } later_frames;
  // Perturbed starts for closed-loop driving (docs/closed-loop.md): each training moment (the
  // train scene's t = 0 and its kept later frames) also gets, with `probability`, a copy whose ego
  // is displaced sideways by up to `lateral_m` and turned by up to `heading_rad` (uniform draws),
  // with a future that steers back onto the path within `recovery_s` (a cubic in arc length; the
  // past approaches the displaced pose along its heading). These are the states a planner's own
  // drift reaches — off the lane centre, pointing away from it — that the expert never shows, and
  // that only the cameras reveal (the ego status is unchanged), the augmentation of ChauffeurNet
  // and DAgger-style training. A copy whose ego would leave the drivable area or touch another
  // agent is left out, as is one whose ego moves slower than 2 m/s (it cannot steer back). Off by
  // default. Tokens: the moment's token + "d".
  struct PerturbedStarts {
    bool enabled = false;
    double probability = 0.5;
    double lateral_m = 1.0;
    double heading_rad = 0.1;
    double recovery_s = 2.5;
  } perturbed_starts;
  WorldConfig();
};

const std::vector<std::string>& scenario_kinds();
const std::vector<std::string>& weather_kinds();

WorldConfig load_world_config(const std::string& path);      // throws ConfigError / FileError
WorldConfig world_config_from(ConfigReader& r);               // consumes + finish()
std::string world_config_yaml(const WorldConfig& c);          // effective config, for manifests

struct GenerateOptions {
  std::string scenario;   // force a kind ("" = draw by weight)
  std::string weather;    // force a weather ("" = draw by weight)
  bool render = true;     // render the three cameras
  // Probe of what the cameras carry: render the images without the scenario's hazard (the
  // stopped queue, the red-light queue and the red lights shown green, the crossing
  // pedestrians). Everything else, the scene data and the expert included, is unchanged, so a
  // planner that relies on seeing the hazard plans differently on such images.
  bool hide_hazards = false;
};

// One scene from a seed: same seed + config -> same scene (bit for bit), two_stage or not.
scene::Scene generate_scene(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt = {});

// A scene with what NAVSIM's second stage scores beside it (cfg.two_stage; empty without it). All
// frames of an episode share one log and one placement in the global frame.
struct Episode {
  scene::Scene scene;                     // = generate_scene(cfg, seed, opt), token: 16 hex digits
  std::optional<scene::Scene> previous;   // the same log 0.5 s earlier (16 hex digits)
  // Synthetic follow-ups, (now at t = 4.0 s, its previous frame at 3.5 s); 17-character tokens
  // (NAVSIM tells synthetic scenes by the token's length). Runs the expert check refuses are left out.
  std::vector<std::pair<scene::Scene, scene::Scene>> followups;
};
Episode generate_episode(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt = {});

// The extra training moments of the train scene of `seed` (world/training_moments.cpp): its later
// frames (cfg.later_frames: scenes whose current frame is each kept offset later) and the
// perturbed copies (cfg.perturbed_starts) of it and of them, in the global frame of the scene,
// with cameras when opt.render; empty when both are off. The *_tokens functions give their tokens
// without rendering (the split files), in the same order.
std::vector<scene::Scene> later_frames(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt = {});
std::vector<std::string> later_frame_tokens(const WorldConfig& cfg, uint64_t seed);
std::vector<scene::Scene> training_moments(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt = {});
std::vector<std::string> training_moment_tokens(const WorldConfig& cfg, uint64_t seed);

// NAVSIM driving command from a route centreline and the current rear-axle pose (spec §3.2):
// lateral offset of the centreline point 20 m further along, in the frame of the projected
// point: >= 2 m left, <= -2 m right, else straight; unknown for an empty route.
scene::DrivingCommand driving_command(const geom::Polyline& route, const geom::Pose2& ego);

// Result of checking an expert run (used by the generator's rejection sampling and by tests).
struct ExpertCheck {
  bool ok = true;
  std::string why;
};

}  // namespace prix::world
