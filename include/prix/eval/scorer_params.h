// Every constant of the PDM scorer in one documented parameter set, named as NAVSIM's
// `PDMScorerConfig` (navsim/planning/simulation/planner/pdm_planner/scoring/pdm_scorer.py,
// v1.1 and v2.2) and nuPlan's metric constants name them (navsim-scoring spec §1.6-1.12,
// §2.2-2.4). The defaults are NAVSIM's; a golden mismatch points at one metric function and one
// named constant here. Torch-free.
#pragma once

namespace prix::eval {

// Comfort bounds of nuPlan's ego_is_comfortable (spec §1.11), inclusive.
struct ComfortBounds {
  double min_lon_accel = -4.05, max_lon_accel = 2.40;  // m/s^2
  double max_abs_lat_accel = 4.89;                      // m/s^2
  double max_abs_jerk = 8.37;                           // m/s^3 (magnitude)
  double max_abs_lon_jerk = 4.13;                       // m/s^3
  double max_abs_yaw_accel = 1.93;                      // rad/s^2
  double max_abs_yaw_rate = 0.95;                       // rad/s
};

// v2.2 two-frame extended comfort thresholds (scene_aggregator.py), RMS over the overlap.
struct ExtendedComfortBounds {
  double max_rms_accel = 0.7;      // m/s^2
  double max_rms_jerk = 0.5;       // m/s^3
  double max_rms_yaw_rate = 0.1;   // rad/s
  double max_rms_yaw_accel = 0.1;  // rad/s^2
};

struct ScorerParams {
  // NC: an ego at or below this speed is "stopped" and not at fault (nuPlan's collision rule).
  double stopped_ego_collision_speed_mps = 5e-2;
  // TTC: a stopped ego has no time to collision (stopped_speed_threshold).
  double ttc_stopped_speed_mps = 5e-3;
  // TTC: the ego box is projected at 0, 0.3, 0.6 and 0.9 s (future_collision_horizon_window).
  double ttc_horizon_s = 1.0;
  double ttc_projection_step_s = 0.3;
  // TTC: an object is ahead within 30 deg of the heading, behind beyond 150 deg.
  double ahead_angle_deg = 30.0, behind_angle_deg = 150.0;
  // DDC: oncoming distance over a 1 s window; <= 2 m complies, < 6 m half, else violation.
  double driving_direction_horizon_s = 1.0;
  double driving_direction_compliance_m = 2.0;
  double driving_direction_violation_m = 6.0;
  // EP: progress normalised only when the best multiplied progress exceeds this.
  double progress_distance_threshold_m = 5.0;
  // LK (v2): more than 0.5 m off the centreline for 2 s in a row fails.
  double lane_keeping_deviation_m = 0.5;
  double lane_keeping_horizon_s = 2.0;
  // Weights of the weighted average. v1.1: EP, TTC, comfort (DDC weight 0). v2.2: EP, TTC, LK,
  // HC, EC (EC's weight leaves the denominator where EC is undefined).
  double w_progress = 5.0, w_ttc = 5.0;
  double w_comfort_v1 = 2.0, w_ddc_v1 = 0.0;
  double w_lane_keeping = 2.0, w_history_comfort = 2.0, w_extended_comfort = 2.0;
  ComfortBounds comfort;
  ExtendedComfortBounds extended_comfort;
};

// NAVSIM's defaults (the only set used for scoring; a const reference, shared by threads).
const ScorerParams& navsim_scorer_params();

}  // namespace prix::eval
