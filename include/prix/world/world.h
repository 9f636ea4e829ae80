// The synthetic driving world: scenario catalogue, traffic + expert simulation, and the entry
// point that turns a seed into a complete scene::Scene (map, 4 history + 10 future frames at
// 2 Hz, agents, traffic lights, route, command, rendered cameras). Torch-free.
#pragma once
#include <cstdint>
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
};

// One scene from a seed: same seed + config -> same scene (bit for bit).
scene::Scene generate_scene(const WorldConfig& cfg, uint64_t seed, const GenerateOptions& opt = {});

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
