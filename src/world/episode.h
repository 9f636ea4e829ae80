// Internal to the world area: the pieces of one episode that generate_episode assembles into
// scenes and the closed loop (closed_loop.cpp) runs on past the scene's current frame.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "prix/geom/polygon.h"
#include "prix/world/world.h"
#include "sim.h"

namespace prix::world {

struct Setup {
  Net net;
  std::vector<Actor> actors;  // [0] = ego
  Lights lights;
  std::vector<std::string> route_ids;
  int next_token = 0;
};

constexpr int kCurrentStep = 15;        // t = 0
constexpr int kFollowupStep = 55;       // t = 4.0: the first stage's 4 s horizon
constexpr int kPerturbStep = 35;        // t = 2.0: first history frame of the follow-ups' previous frames

std::string hex_token(uint64_t v, const char* suffix = "");

// The attempt generate_episode accepts for a seed: the scenario set-up with its actors in their
// state at step 0, the recorded expert run of steps 0..kSteps, the drivable area, the render seed.
struct AcceptedSetup {
  Setup setup;
  std::vector<Actor> initial_actors;  // at step 0 (setup.actors is left at kSteps)
  std::vector<StepRecord> rec;        // steps 0..kSteps
  std::string kind, weather;
  uint64_t render_seed = 0;
};
AcceptedSetup accepted_setup(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt);

// Drivable area = roadblocks + roadblock connectors + intersections + car parks.
geom::Prepared drivable_area(const Setup& su);
// The world's check of a recorded run: the ego inside the drivable area, touching no other actor,
// within the jerk and comfort limits, at every step of `rec`.
ExpertCheck check_run(const Setup& su, const std::vector<StepRecord>& rec, const geom::Prepared& drivable);

// One simulated episode: the scenario set-up and the recorded steps rec[k] = step first + k.
struct Run {
  const Setup* su = nullptr;
  const std::vector<StepRecord>* rec = nullptr;
  int first = 0;
};

// The scene whose current frame is simulation step `current`, in the episode's local frame,
// without cameras: 4 history + 10 future frames at 2 Hz (fewer future frames where rec ends).
scene::Scene assemble_scene(const WorldConfig& cfg, const Run& run, int current, uint64_t seed, const std::string& token,
                            const std::string& kind, const std::string& weather);
// Cameras, thinned polylines, the episode's placement in the global frame, millimetre snapping.
void finish_scene(scene::Scene& s, const WorldConfig& cfg, const Setup& su, const GenerateOptions& opt, uint64_t seed,
                  uint64_t render_seed);
// The episode's placement in the global frame (one per seed): local -> global.
geom::Pose2 episode_placement(uint64_t seed);

}  // namespace prix::world
