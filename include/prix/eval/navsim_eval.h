// Scoring one scene: the metric cache plus the PDM-Closed (and, v2, human) reference rows, and
// the agent trajectory -> simulated states -> metric row path (navsim-scoring spec §1, §2).
// A SceneScorer is built once per scene (it runs PDM-Closed) and then scores any number of
// trajectories; it is const after construction and safe to use from several threads.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "prix/eval/metric_cache.h"
#include "prix/eval/pdm_closed.h"
#include "prix/eval/reactive_traffic.h"
#include "prix/eval/scorer.h"

namespace prix::eval {

struct ScoredTrajectory {
  MetricRow row;                // agent row after EP normalisation (and v2 human filter)
  MetricRow pdm_row;            // PDM-Closed row of the same batch
  States simulated;             // 41 simulated agent states
  std::vector<TimedPose> reference;  // 41 interpolated reference states
};

// EPDMS traffic: the logged agents replayed (one-stage default) or NAVSIM v2.2's reactive IDM
// vehicles (two-stage default, `traffic_agents: reactive`). v1.1 PDMS is always non-reactive.
enum class Traffic { NonReactive, Reactive };

class SceneScorer {
 public:
  SceneScorer(const scene::Scene& scene, ScorerVersion version, Traffic traffic = Traffic::NonReactive);
  const MetricCache& cache() const { return *cache_; }
  const PdmClosedResult& pdm_closed() const { return pdm_; }
  ScorerVersion version() const { return version_; }
  // Agent trajectory in the ego frame at t = 0 (poses at interval_s, 2 interval_s, ...).
  ScoredTrajectory score(const std::vector<geom::Pose2>& poses, double interval_s) const;
  const States& pdm_states() const { return pdm_states_; }
  const MetricRow& human_row() const { return human_row_; }
  bool has_human() const { return has_human_; }

 private:
  ScoringContext context(bool with_past, const Observation* obs = nullptr) const;
  // Reactive traffic: the observation the IDM vehicles make when the ego drives `states`.
  Observation reacting_to(const States& states) const;
  ScorerVersion version_;
  Traffic traffic_ = Traffic::NonReactive;
  std::shared_ptr<const IdmMap> idm_map_;
  std::shared_ptr<const TrafficFrames> gt_frames_;
  std::shared_ptr<MetricCache> cache_;
  PdmClosedResult pdm_;
  States pdm_states_;
  MetricRow pdm_row_;
  bool has_human_ = false;
  MetricRow human_row_;
  Observation human_obs_;
};

}  // namespace prix::eval
