// Procedural road networks of the synthetic world, built in a local frame (metres): straight and
// curved roads with 1-3 lanes each way, parking strips, walkways, crosswalks, and junctions
// (T or 4-way) with left/straight/right lane connectors grouped into roadblock connectors.
// Everything lands in a scene::Map plus the lane graph needed to build driving paths.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "prix/core/hash.h"
#include "prix/geom/polyline.h"
#include "prix/scene/scene.h"

namespace prix::world {

// Deterministic RNG (core/hash.h splitmix64), portable across standard libraries.
struct Rng {
  uint64_t state;
  explicit Rng(uint64_t seed) : state(seed) {}
  uint64_t next() { return splitmix64_next(state); }
  double u() { return (next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double u(double a, double b) { return a + (b - a) * u(); }
  int i(int a, int b) { return a + (int)(next() % (uint64_t)(b - a + 1)); }  // inclusive
  bool p(double prob) { return u() < prob; }
  // Index drawn with the given (non-negative) weights.
  size_t pick(const std::vector<double>& w);
};
uint64_t mix_seed(uint64_t a, uint64_t b);

// Roadside geometry used only by the renderer.
struct Solid {
  geom::OrientedBox box;   // footprint, local frame
  double z0 = 0, z1 = 1;
  uint8_t rgb[3] = {128, 128, 128};
  int kind = 0;            // 0 plain, 1 building (floors), 2 tree crown, 3 lamp head
};
struct SignalHead {
  geom::Vec2 pos;          // local frame
  double z = 5.0;          // centre height
  double facing = 0;       // direction the lamps face (towards the approaching drivers)
  std::vector<std::string> connector_ids;  // red if any of these is red
};

struct Net {
  scene::Map map;
  std::map<std::string, std::vector<std::string>> succ;   // lane/connector -> successors
  std::map<std::string, geom::Polyline> center;           // lane/connector -> dense centreline
  std::map<std::string, double> speed;                    // lane/connector -> speed limit
  std::map<std::string, int> phase;                       // connector -> traffic-light phase (0/1)
  std::vector<geom::Polyline> kerbs;                      // road edges next to raised walkways
  std::vector<Solid> solids;
  std::vector<SignalHead> signals;
  int counter = 0;
  std::string new_id(const char* prefix) { return std::string(prefix) + std::to_string(counter++); }
};

struct RoadOpts {
  int nf = 1, nb = 1;        // lanes in the reference direction / against it
  double lane_w = 3.5;
  double speed_mps = 13.0;
  bool parking_right = false, parking_left = false;
  bool walk_left = true, walk_right = true;
  double walk_w = 3.0;
};

struct Road {
  std::vector<std::string> fwd, bwd;   // lane ids, leftmost first in their driving direction
  std::string rb_fwd, rb_bwd;
  geom::Polyline ref;                  // reference (median) line, forward direction
  RoadOpts opts;
  double right_w = 0, left_w = 0;      // distance from ref to the road edges (incl. parking)
};

// Reference line from a start pose and (length, curvature) pieces; curvature ramps linearly
// over `ramp_m` between pieces (clothoid-like), sampled every `step` metres.
geom::Polyline make_reference(const geom::Pose2& start, const std::vector<std::pair<double, double>>& pieces,
                              double ramp_m = 15.0, double step = 1.0);

Road add_road(Net& net, const geom::Polyline& ref, const RoadOpts& o, Rng& rng, bool roadside = true);

struct Junction {
  std::string id;
  geom::Vec2 center;
  double mouth = 0;                     // distance from the centre to the stop lines
  std::vector<bool> present;            // arm exists (4 arms: 0 east, 1 north, 2 west, 3 south)
  std::vector<double> heading;          // outward heading of each arm
  std::vector<Road> arms;
  // (arm_in, incoming lane index, arm_out) -> lane connector id
  std::map<std::tuple<int, int, int>, std::string> conn;
};

struct JunctionOpts {
  int main_lanes = 1, cross_lanes = 1;
  double lane_w = 3.5, speed_mps = 12.0, arm_len = 160.0, jitter_deg = 8.0;
  int missing_arm = -1;                 // -1 = 4-way, else the arm left out (T junction)
};
Junction add_junction(Net& net, const geom::Vec2& center, const JunctionOpts& o, Rng& rng);

// Connector id for a movement; empty if absent.
std::string junction_connector(const Junction& j, int arm_in, int lane_in, int arm_out);

// A drivable path along a sequence of lanes/connectors, resampled every metre.
struct Path {
  geom::Polyline line;
  std::vector<double> s;          // arc length per vertex
  std::vector<double> heading;    // per vertex
  std::vector<double> kappa;      // curvature per vertex
  std::vector<std::pair<double, std::string>> pieces;  // (start s, lane/connector id)
  double length = 0;
  geom::Pose2 pose(double s) const;
  double curvature(double s) const;
  geom::Projection project(const geom::Vec2& p) const;  // coarse-to-fine nearest point
  const std::string& piece_at(double s) const;
};
Path make_path(const Net& net, const std::vector<std::string>& ids);
Path path_from_line(const geom::Polyline& line);
// Path following `a`, moving over to `b` between arc lengths s0 and s0 + len (smoothstep).
Path blend_paths(const Path& a, const Path& b, double s0, double len);

}  // namespace prix::world
