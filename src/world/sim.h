// Internal: actors, lights and the joint 10 Hz simulation of traffic + expert.
#pragma once
#include <set>
#include <string>
#include <vector>

#include "prix/world/network.h"

namespace prix::world {

struct Lights {
  double g0 = -100, g1 = 100;  // phase 0 green in [g0, g1); phase 1 green when t < g0-2 or t >= g1+2
  double ego_reaction_s = 0.6;  // the expert leaves a stop line this long after green
  bool cross_red_throughout = false;  // phase 1 red at every time (the ego's light turns green later)
  bool red(int phase, double t) const {
    if (phase == 0) return !(t >= g0 && t < g1);
    return cross_red_throughout || !(t < g0 - 2 || t >= g1 + 2);
  }
};

struct Actor {
  enum Kind { Ego, Car, Ped, Static } kind = Car;
  scene::AgentType type = scene::AgentType::Vehicle;
  std::string token;
  Path path;
  bool has_path = false;
  double s = 0, v = 0, a = 0;
  double length = 4.6, width = 1.9, height = 1.6;
  // IDM
  double v0 = 12, T = 1.4, amax = 1.6, b = 2.0, s0 = 2.5, alat = 2.5;
  double brake_t = 1e9, brake_decel = 0, brake_v = 0;
  double start_t = -1e9;   // pedestrians wait until then
  // The scenario's hazard (stopped lead, red-light queue, crossing pedestrians). The expert ego
  // ignores hazards, and red lights, before its `aware_t`: a driver notices them late rather than
  // braking from 60 m out, so the ego status at the current frame (t = 0) does not already show
  // the reaction that only the cameras can justify (issue 3: a blind planner must not solve it).
  bool hazard = false;
  double aware_t = -1e9;   // ego only
  double v0_before_aware = -1;  // ego only: when >= 0, its desired speed before aware_t (holds a creep)
  geom::Pose2 pose;        // static objects: centre
  std::set<std::string> committed;
  // derived each step
  geom::Pose2 center;
  double vx = 0, vy = 0;
  double kappa = 0;
  bool moving() const { return kind != Static && v > 0.05; }
};

struct StepRecord {
  std::vector<geom::Pose2> center;
  std::vector<double> vx, vy;
  geom::Pose2 ego_rear;
  double ego_v = 0, ego_a = 0, ego_kappa = 0;
  // A closed-loop step: the ego's state came from the tracker (ego frame), not from its path.
  bool driven = false;
  double ego_vx = 0, ego_vy = 0, ego_ax = 0, ego_ay = 0;
};

constexpr double kDt = 0.1;
constexpr int kSteps = 65;           // t = -1.5 ... 5.0: one scene's 4 history + 10 future frames
constexpr int kFollowupSteps = 105;  // t = ... 9.0: two-stage follow-ups start at t = 4.0 (dataset two_stage)
constexpr double kT0 = -1.5;

// The actors' state as one record (the ego's rear axle from its path position).
StepRecord record_step(const std::vector<Actor>& actors);
// One 0.1 s step at time t of every actor (IDM cars, walking pedestrians, the expert ego), all
// reacting to each other's state at t. With `ego_external` actors[0] is not moved: its pose and
// speed are set from outside (place_ego: the closed loop's driven ego) and the others react to it.
void advance_actors(std::vector<Actor>& actors, const Net& net, const Lights& lights, double t, bool ego_external);
// Puts the ego actor where a driven ego is (local frame rear axle, speed, acceleration): its
// box for the other actors' reactions, its path position (projection) for an expert fork.
void place_ego(Actor& ego, const geom::Pose2& rear_axle, double v, double a);
// Moves the ego's box back onto its path at its path position (an expert fork starts there).
void snap_ego_to_path(Actor& ego);

// Runs the simulation from step `first` (t = kT0 + first * kDt, the actors in their state at that
// time) to step `last`, and returns the records of steps first..last; the actors are left in their
// state at `last`, so simulate(a, .., 0, m) then simulate(a, .., m, n) records what one run
// 0..n does (step m twice). actors[0] is the ego (its path point is the rear axle).
std::vector<StepRecord> simulate(std::vector<Actor>& actors, const Net& net, const Lights& lights, int first = 0,
                                 int last = kSteps);

}  // namespace prix::world
