// The training recipe (configs/train/*.yaml), loaded in one place through ConfigReader: unknown
// keys and out-of-range values are errors. Layout:
//
//   epochs, batch_size (per process), seed, val_every_epochs, checkpoint_every_epochs,
//   log_every_steps, max_steps_per_epoch (0 = all), mixed_precision, anchors (path or ""),
//   encoder_weights (ImageNet ResNet file or "", docs/weights.md), diffusion_t_max, diffusion_noise_scale
//   optimizer: {lr, weight_decay, betas: [b1, b2], eps, encoder_lr_mult, encoder_prefix,
//               grad_clip_norm, grad_accum_steps}
//   schedule:  {type: warmup_cos|multistep|constant, warmup_epochs, cosine_epochs, min_lr,
//               milestones: [..], gamma}
//   loss:      {trajectory_weight, agent_class_weight, agent_box_weight, bev_semantic_weight,
//               trajectory_cls_weight, trajectory_reg_weight, focal_gamma, focal_alpha}
//   data:      {num_workers, prefetch_batches, feature_cache (path or ""),
//               command_repeats: [left, straight, right, unknown], mirror_probability}
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "prix/core/config.h"
#include "prix/train/losses.h"
#include "prix/train/optim.h"

namespace prix::train {

struct DataLoaderConfig {
  int num_workers = 2;
  int prefetch_batches = 1;  // 0 = build each batch when needed, 1 = the next one in the background
  std::string feature_cache;  // "" = no cache
  // Times each training scene is seen per epoch, by its driving command (left, straight, right,
  // unknown): class-balanced sampling (SceneDataset::repeat_by_command). [1, 1, 1, 1] = the
  // split as it is (the official training).
  std::vector<int> command_repeats = {1, 1, 1, 1};
  // Probability that a training sample is seen in a left-right mirror (data/mirror.h): an
  // augmentation the official training does not use (0 = off).
  double mirror_probability = 0.0;
};

struct TrainConfig {
  int epochs = 100;
  int batch_size = 64;  // per process; global = batch_size · world_size · grad_accum_steps
  uint64_t seed = 0;
  int val_every_epochs = 1;   // 0 = never
  int checkpoint_every_epochs = 1;
  int log_every_steps = 10;
  int max_steps_per_epoch = 0;  // 0 = the whole split
  bool mixed_precision = false;  // forward under bf16 autocast (CPU or CUDA), losses + AdamW float32
  // Several processes: BatchNorm statistics over every process's batch (torchutil/sync_batchnorm.h)
  // instead of each rank's own (the official DDP default, off). With it and per_sample_rng,
  // P ranks x batch B/P train as one process x batch B.
  bool sync_batchnorm = false;
  // Noise, diffusion timesteps and dropout drawn per sample from (seed, epoch, sample index)
  // (torchutil/sample_rng.h); false: torch's global generator, as the official code (whose DDP
  // ranks then draw each other's numbers).
  bool per_sample_rng = true;
  // Diffusion training noise level: t ~ U{0, ..., diffusion_t_max - 1}. The official head
  // truncates at 50; a smaller value trains on less noisy anchors (a CPU-budget option).
  int diffusion_t_max = 50;
  // Multiplies the Gaussian noise the training forward adds to the anchors (official 1). The
  // timestep label t keeps its range; 0 trains on clean anchors, as inference (NoiseMode::Zero)
  // starts from them. A CPU-budget option.
  double diffusion_noise_scale = 1.0;
  std::string anchors;           // anchors.safetensors for plan_anchor ("" = keep the model's)
  // ImageNet ResNet (timm model.safetensors / torchvision resnet*.pth) for _backbone.encoder
  // before the first step, as the official training starts ("" = random init).
  std::string encoder_weights;
  OptimConfig optim;
  ScheduleConfig schedule;
  LossConfig loss;
  DataLoaderConfig data;

  static TrainConfig from_reader(ConfigReader& r);  // calls r.finish()
  static TrainConfig from_file(const std::string& path);
  static TrainConfig from_string(const std::string& yaml, const std::string& source = "<string>");
  // The effective config, loadable by from_string (written next to every run's outputs).
  std::string to_yaml() const;
};

// `prix train --epochs N` over a recipe: the recipe's checks run again on the result, and a
// warm-up that no longer fits the shorter run (warmup_cos whose cosine is the run's epochs) is
// shortened to N - 1 epochs, or, for a one-epoch smoke run, the constant base rate is used.
// Returns what was changed in words (for a log line), "" when the schedule is kept.
std::string override_epochs(TrainConfig& c, int epochs, const std::string& source);


}  // namespace prix::train
