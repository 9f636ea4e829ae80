// PDM scorer: the sub-metrics of NAVSIM v1.1 (PDMS) and v2.2 (EPDMS) on simulated ego states
// (navsim-scoring spec §1.5-1.12, §2.2-2.5), plus the Savitzky-Golay comfort machinery
// (Appendix A). Torch-free.
#pragma once
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "prix/eval/metric_cache.h"
#include "prix/eval/simulation.h"

namespace prix::eval {

// ---- numerics shared with the tests ----
// scipy.signal.savgol_filter, mode "interp" (Appendix A). window is clipped to y.size().
std::vector<double> savgol(const std::vector<double>& y, int window, int polyorder, int deriv = 0,
                           double delta = 1.0);
// numpy.round(x, 8).
double np_round8(double x);
// numpy pairwise summation (float64, contiguous).
double np_sum(const double* a, size_t n);

// The six comfort checks of §1.11 (v1: windows 41 on 41 samples) on states with spacing from
// time_s; order lon_accel, lat_accel, jerk_magnitude, lon_jerk, yaw_accel, yaw_rate.
std::array<bool, 6> comfort_v1(const States& s, const std::vector<double>& time_s);
// v2 history comfort (HC) variant on [past ++ simulated] states (§2.3).
std::array<bool, 6> comfort_v2(const States& s, const std::vector<double>& time_s);
// v2 extended comfort (EC) between the current and previous scene's simulated agent states.
struct EcResult {
  double ec = 1.0;
  double rms_acc = 0, rms_jerk = 0, rms_yaw_rate = 0, rms_yaw_accel = 0;
};
EcResult extended_comfort(const States& current, const States& previous, double delta_t_s);

// Per-proposal metric row. Values are NaN where a metric does not exist in that version.
struct MetricRow {
  double nc = 1, dac = 1, ddc = 1, tlc = 1, ep = 1, ttc = 1, c = 1, lk = 1, hc = 1;
  double ec = std::numeric_limits<double>::quiet_NaN();
  double progress_raw = 0;
  double multiplicative = 1;
  double pdm_score = 0;  // v1: the PDMS; v2: product * (5EP+5TTC+2LK+2HC)/14
  double score = 0;      // final per-scene score (v2: with EC if defined)
  std::array<bool, 6> comfort_checks{{true, true, true, true, true, true}};
  // infraction reasons (step = 10 Hz index, -1 = none)
  int collision_step = -1;
  std::string collision_token, collision_kind;
  int ttc_step = -1;
  std::string ttc_token;
  int dac_step = -1, dac_corner = -1;
  int ddc_step = -1;
  double ddc_max_m = 0;
  int tlc_step = -1;
  std::string tlc_token;
  std::vector<int> tlc_hit_steps;  // every step whose footprint touches a red connector
  int lk_step = -1;
  // per-step flags for drawing
  std::vector<unsigned char> off_road, collided;
};

struct ScoringContext {
  const Observation* observation = nullptr;
  const PdmPath* centerline = nullptr;
  const std::vector<std::string>* route_lane_ids = nullptr;
  const DrivableMap* drivable = nullptr;
  ScorerVersion version = ScorerVersion::V1_1;
  const std::vector<SimState>* past = nullptr;  // v2 HC history (null -> HC = 1)
};

// Sub-score names of a scorer version in report order (scenes.csv, summary.json, report.html)
// and a row's value by name (NaN for a name the row does not have).
const std::vector<std::string>& metric_names(ScorerVersion version);
double metric_value(const MetricRow& row, const std::string& name);

// Last simulation step TTC looks at: 40 (v1), 31 (v2).
inline int ttc_last_step(ScorerVersion v) { return v == ScorerVersion::V2_2 ? 31 : 40; }

// Everything except EP normalisation and the final aggregation.
MetricRow score_proposal(const States& states, const ScoringContext& ctx);
// EP normalisation over the batch and the aggregate scores (v1 §1.9/1.12, v2 §2.3/2.4).
void aggregate_batch(std::vector<MetricRow>& rows, ScorerVersion version);
// v2 human penalty filter (§2.5) applied to an agent row given the human's row.
void apply_human_filter(MetricRow& agent, const MetricRow& human);
// v2 final score with EC (NaN EC -> dropped from the weights).
double epdms_final(const MetricRow& r);

}  // namespace prix::eval
