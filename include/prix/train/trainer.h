// `prix train` as a library call (the demo runs it in-process): model + recipe + world dataset
// -> a run folder (train/run_folder.h: effective configs, metrics.csv, validation scores from the
// caller's hook, checkpoints; train/loop.h), resumable bit-exactly on CPU. It only trains: scoring
// (the validation hook) and pictures (the loss curves) are the caller's.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <functional>

#include "prix/data/loader.h"
#include "prix/model/driving_model.h"
#include "prix/scene/source.h"
#include "prix/train/dist_env.h"

namespace prix::train {

struct ValidationScore {
  int epoch = 0;
  double pdms = 0;  // 0..1
  std::map<std::string, double> sub;  // NC, DAC, TTC, EP, C means (eval::metric_names of v1.1 but DDC)
  int scenes = 0, invalid = 0;
};
// Scores the model on the validation split at the end of an epoch (rank 0 only). The trainer only
// trains: how a model is scored (NAVSIM PDMS through the agent interface) is the caller's, e.g.
// app::pdms_validation (apps/prix/common.h). Unset: no validation.
using ValidationHook = std::function<ValidationScore(model::DrivingModel& model, const data::SceneDataset& val, int epoch)>;

struct TrainRunOptions {
  std::string model_config;  // YAML path
  std::string train_config;  // YAML path
  std::string data;  // --data SPEC (data/source_spec.h): what the other ranks of run_training_local open
  // The scenes, opened by the caller from `data` (the trainer parses no source spec). The caller
  // also holds the run folder's RunLock on rank 0 (one writer per run folder): see `prix train`.
  scene::SceneSourcePtr source;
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
  ValidationHook validate;  // see above; unset = no validation even when the recipe asks for it
  // Rank and group of this process; unset = from the environment (torchrun's variables). Set by
  // run_training_local (train/local_ranks.h) for the rank it runs in-process.
  std::optional<DistEnv> dist;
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

}  // namespace prix::train
