// `prix train` as a library call (the demo runs it in-process): model + recipe + world dataset
// -> a run folder with effective configs, metrics.csv, loss curves, validation PDMS,
// checkpoints (train/loop.h), resumable bit-exactly on CPU.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "prix/eval/scorer.h"
#include "prix/train/dist_env.h"
#include "prix/scene/source.h"

namespace prix::train {

struct TrainRunOptions {
  std::string model_config;  // YAML path
  std::string train_config;  // YAML path
  std::string data;  // --data SPEC (data/source_spec.h): world:DIR, a bare DIR, ...
  std::string out_dir;
  std::string train_split = "train", val_split = "val";
  bool resume = false;
  bool has_seed = false;
  uint64_t seed = 0;         // overrides the recipe's seed when has_seed
  int threads = 0;           // torch intra-op threads (0 = all cores)
  int epochs = 0;            // > 0 overrides the recipe
  std::string anchors;       // non-empty overrides the recipe's anchors (prix anchors output)
  bool progress = true;
  // --resume with a recipe or model config different from the run's: refused unless forced (the
  // change is then recorded in the run folder's forced_resumes.log).
  bool force = false;
  // Distributed rendezvous timeout (WORLD_SIZE > 1): how long ranks wait for each other at start.
  double dist_timeout_s = 300;
  // Rank and group of this process; unset = from the environment (torchrun's variables). Set by
  // run_training_local (train/local_ranks.h) for the rank it runs in-process.
  std::optional<DistEnv> dist;
};

struct ValidationScore {
  int epoch = 0;
  double pdms = 0;  // 0..1
  std::map<std::string, double> sub;  // NC, DAC, TTC, EP, C means
  int scenes = 0, invalid = 0;
};

struct TrainRunResult {
  std::string final_weights;  // run/checkpoints/final.safetensors
  int epochs = 0;
  int64_t steps = 0;
  double samples_per_s = 0;
  double wall_s = 0;
  std::vector<std::pair<std::string, double>> last_epoch_losses;
  std::vector<ValidationScore> validation;
};

TrainRunResult run_training(const TrainRunOptions& opt);

// PDMS (NAVSIM v1.1) of token -> trajectory on scenes of a source.
ValidationScore score_split(const scene::SceneSource& source, const std::vector<std::string>& tokens,
                            const std::map<std::string, std::vector<geom::Pose2>>& traj, int threads, bool progress);

// Loss curves of a run folder's metrics.csv -> run/loss_curves.png (+ lr.png).
void plot_run_curves(const std::string& run_dir);

}  // namespace prix::train
