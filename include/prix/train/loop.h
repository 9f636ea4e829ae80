// The training loop, independent of the model and the data: epochs over a DistributedSampler,
// gradient accumulation, gradient all-reduce, clipping, per-epoch LR schedule, logging of every
// named loss term (metrics.csv), progress, checkpoints and resume. The caller supplies the
// forward + loss of a micro-batch given its sample indices.
//
// Run folder (written by rank 0 only):
//   train_config.yaml, model_config.yaml   effective configs (when given)
//   metrics.csv                            epoch,step,lr,samples_per_s,<term>... every
//                                          log_every_steps optimizer steps (window means,
//                                          averaged over ranks)
//   checkpoints/step_<S>.safetensors (+ .optim.safetensors)   the latest full checkpoint
//   checkpoints/latest                     name of that file, replaced atomically after both
//                                          files are complete (older pairs are removed)
//   checkpoints/epoch_<E>.safetensors      weights after epoch E (if keep_epoch_weights)
//
// Resume (`resume` true, and a checkpoint exists): weights, AdamW state, CPU RNG state and the
// position (epoch, batch within the epoch) are restored and the sampler order is regenerated,
// so on CPU the run continues bit-exactly as if it had never stopped — including after kill -9,
// because every file is written atomically and `latest` moves only after a complete pair.
// With several processes the run folder must be visible to every rank (all ranks load it).
#pragma once
#include <torch/nn/module.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "prix/train/distributed.h"
#include "prix/train/losses.h"
#include "prix/train/optim.h"

namespace prix::train {

struct LoopOptions {
  std::string run_dir;
  size_t dataset_size = 0;
  int epochs = 1;
  int batch_size = 1;  // per process, per micro-batch
  uint64_t seed = 0;   // sampler shuffle seed and the per-sample random streams' seed
  bool shuffle = true;
  // Each micro-batch's forward draws its noise, timesteps and dropout masks per sample, keyed
  // by (seed, epoch, sample index) (torchutil/sample_rng.h), so the draws of a sample do not
  // depend on the process count or its batch position. false: torch's global generator.
  bool per_sample_rng = true;
  int checkpoint_every_epochs = 1;
  int checkpoint_every_steps = 0;  // 0 = only at epoch ends
  bool keep_epoch_weights = true;
  int log_every_steps = 10;
  int max_steps_per_epoch = 0;  // micro-batches per epoch cap (0 = whole split)
  bool resume = false;
  bool progress = true;
  std::string config_yaml, model_config_yaml;  // stored in checkpoints and the run folder
  // Test/diagnostic hook after each optimizer step: (epoch, optimizer steps so far).
  std::function<void(int, int64_t)> after_step;
};

struct LoopHooks {
  // Forward + loss of one micro-batch; the loop back-propagates terms.total. Required.
  std::function<LossTerms(const std::vector<size_t>& indices)> compute;
  // Optional: the next micro-batch's indices, announced before `compute` of the current one.
  std::function<void(const std::vector<size_t>& indices)> prefetch;
  // Optional: after each epoch's last step and checkpoint (on every rank), e.g. validation.
  std::function<void(int epoch)> end_of_epoch;
};

struct LoopResult {
  int epochs_done = 0;
  int64_t steps = 0;
  double samples_per_s = 0;  // all ranks together, this session
  bool resumed = false;
  // Mean of every named term over the last epoch (this rank's micro-batches, averaged over ranks).
  std::vector<std::pair<std::string, double>> last_epoch_means;
};

LoopResult train_loop(torch::nn::Module& model, TrainOptimizer& opt, Distributed& dist, const LoopOptions& o,
                      const LoopHooks& hooks);

// Path of the latest complete checkpoint in run_dir ("" if none).
std::string latest_checkpoint(const std::string& run_dir);

}  // namespace prix::train
