// The world run on past a scene's current frame, for closed-loop driving (`prix drive`): the ego
// is driven from outside (the closed loop's tracker follows the agent's plans), the traffic
// answers — the world's IDM vehicles reacting to where the ego actually is, or replaying the run
// in which the expert drove — lights keep cycling, pedestrians keep walking, and every moment can
// be observed as a Scene with cameras rendered from the ego's actual pose. Torch-free.
//
// Frames: everything public is in the dataset scene's global frame (the frame its scene.json
// holds); internally the world runs in the episode's local frame, as generation does.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "prix/scene/scene.h"
#include "prix/world/world.h"

namespace prix::world {

enum class TrafficMode { Reactive, LogReplay };
const char* traffic_mode_name(TrafficMode m);           // "reactive" | "log-replay"
TrafficMode parse_traffic_mode(const std::string& s);   // throws prix::Error listing both

struct RolloutOptions {
  TrafficMode traffic = TrafficMode::Reactive;
  // Render without the scenario's hazard (GenerateOptions::hide_hazards): the closed-loop probe
  // of how much of the driving the cameras carry. The world itself keeps the hazard.
  bool hide_hazards = false;
};

class WorldRollout {
 public:
  // `cfg`: the dataset's world config (its manifest); `seed`: the scene's seed (its token is the
  // seed's 16 hex digits). Rebuilds exactly the episode generate_scene built.
  WorldRollout(const WorldConfig& cfg, uint64_t seed, const RolloutOptions& opt = {});
  ~WorldRollout();
  WorldRollout(const WorldRollout&) = delete;
  WorldRollout& operator=(const WorldRollout&) = delete;

  int step() const;                            // 10 Hz steps since the scene's current frame
  double time_s() const { return 0.1 * step(); }

  // The moment as a Scene: current frame now; 4 history frames from the driven past (before t = 0
  // the logged expert's); agents within 100 m; lights; map; route; command from the route and the
  // ego's actual pose; cameras rendered from that pose when `cameras` (same rig, weather,
  // resolution, JPEG-coded at the world's quality as the dataset stores them); 10 future frames
  // holding the world's forecast (the expert driver continuing from the ego's state on its path,
  // the traffic reacting to it) for privileged agents. At step 0 this is generate_scene's scene.
  scene::Scene observe(bool cameras) const;

  scene::EgoState ego() const;                 // the ego now (rear axle, ego-frame v / a)
  // One 0.1 s step: the traffic moves (reacting to the ego where it is now, or replaying the
  // expert's run), then the ego is put at `next` (the state the tracker reached), global frame.
  void advance(const scene::EgoState& next);

  // What the metrics check at the current step (global): every other object (vehicles,
  // pedestrians, static objects) with its box, global velocity, type and token.
  std::vector<scene::Agent> agents_now() const;
  std::vector<scene::TrafficLight> lights_now() const;
  // The expert's own run (reactive traffic among itself) from t = 0: rear-axle poses at steps
  // 0..steps, global — the route progress reference.
  std::vector<geom::Pose2> expert_run(int steps) const;

  const scene::Map& map() const;               // the scene's map (global, as the dataset holds it)
  const geom::Polyline& route() const;         // the route centreline (global)
  const std::vector<std::string>& route_roadblock_ids() const;
  const std::string& scenario() const;
  const std::string& token() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The seed of a world scene token (16 hex digits); throws prix::Error for anything else.
uint64_t world_seed_of_token(const std::string& token);

}  // namespace prix::world
