// NAVSIM's trajectory -> 10 Hz reference states (navsim-scoring spec §1.3) and its LQR tracker +
// kinematic bicycle model (§1.4). All float64, evaluation order as in the spec. Global frame,
// rear axle; vx, vy, ax, ay in the ego frame. Torch-free.
#pragma once
#include <cstdint>
#include <vector>

#include "prix/geom/types.h"
#include "prix/scene/scene.h"

namespace prix::eval {

constexpr int kSimSteps = 40;       // 40 steps of 0.1 s -> 41 states
constexpr int kNumStates = kSimSteps + 1;
constexpr double kDt = 0.1;

// nuPlan EgoState in PDM's array layout (StateIndex).
struct SimState {
  double x = 0, y = 0, heading = 0;
  double vx = 0, vy = 0, ax = 0, ay = 0;
  double steering = 0, steering_rate = 0, yaw_rate = 0, yaw_accel = 0;
};
using States = std::vector<SimState>;

// nuPlan principal_value: ((a + pi) mod 2pi) - pi, numpy mod semantics, result in [-pi, pi).
double principal_value(double a);
// numpy.unwrap (discont pi, period 2pi) in place.
void np_unwrap(std::vector<double>& a);

// The cached initial ego state: rear-axle pose, ego-frame velocity/acceleration rounded to
// float32 (NAVSIM stores them as float32), steering/yaw fields 0.
SimState initial_sim_state(const scene::EgoState& ego);

// A timed pose knot (µs) of an interpolated trajectory.
struct TimedPose {
  int64_t time_us = 0;
  double x = 0, y = 0, heading = 0;
  double vx = 0, vy = 0, ax = 0, ay = 0;  // interpolated but unused downstream
};
// A logged ego state as a knot: its pose and motion as initial_sim_state caches them (float32
// velocity / acceleration), at its time.
TimedPose knot_from_ego(const scene::EgoState& ego);

// Agent trajectory (ego frame at t=0, poses at interval_s, 2*interval_s, ...) -> the 41 reference
// states at 10 Hz (global), exactly as pdm_score.py builds them. Throws on non-finite poses.
std::vector<TimedPose> reference_from_local(const scene::EgoState& ego, const std::vector<geom::Pose2>& poses,
                                            double interval_s, double horizon_s = 4.0);
// 51 global states at t0 + k*0.1 s (PDM-Closed output) -> 41 reference states (same sampling).
std::vector<TimedPose> reference_from_global(const scene::EgoState& ego, const std::vector<TimedPose>& knots);

// LQR tracker + kinematic bicycle: 40 steps from `init` tracking the 41 reference poses.
States simulate(const SimState& init, const std::vector<TimedPose>& reference);
States simulate(const SimState& init, const std::vector<geom::Pose2>& reference);

}  // namespace prix::eval
