// Optimiser and learning-rate schedules (spec §7).
//
// * AdamW (torch defaults β (0.9, 0.999), ε 1e-8) with two parameter groups: the image encoder
//   (parameter names starting with `encoder_prefix`, default "_backbone.encoder.") at
//   lr·encoder_lr_mult, everything else at lr. Unlike the official code, the multiplier really
//   applies (there it matched no parameter). `lr_mults` adds groups by name prefix. Frozen
//   parameters (requires_grad false, e.g. `plan_anchor`) are left out. Weight decay is decoupled (AdamW) and applies to every group.
// * Schedules, stepped per epoch (epoch e counts from 0 and uses lr(e)):
//   - "warmup_cos" (official WarmupCosLR): lr(e) = base·(e+1)/W for e < W, else
//     min_lr + ½(base − min_lr)(1 + cos(π(e − W)/(E − W))), W = warmup_epochs, E = cosine_epochs
//     (0 means the training epochs). Official: W 3, E 100, min_lr 1e-6.
//   - "multistep" (paper): lr(e) = base·γ^(number of milestones ≤ e). Paper: [70], γ 0.1.
//   - "constant": lr(e) = base.
//   Each group gets lr(e)·its multiplier.
// * Gradient accumulation: step_micro() after each micro-batch's backward; every
//   grad_accum_steps calls the summed gradients are divided by grad_accum_steps (so the update
//   uses the mean of the micro-batch losses), the hook runs (distributed all-reduce), gradients
//   are clipped to grad_clip_norm (global L2, 0 = off), AdamW steps and gradients are zeroed.
#pragma once
#include <torch/nn/module.h>
#include <torch/optim/adamw.h>

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace prix::train {

struct OptimConfig {
  double lr = 6e-4;
  double weight_decay = 1e-4;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double encoder_lr_mult = 1.0;
  std::string encoder_prefix = "_backbone.encoder.";
  // Further groups: parameter-name prefix -> lr multiplier (each its own AdamW group; a parameter
  // goes to the first prefix in sorted order that matches, before the encoder group).
  std::map<std::string, double> lr_mults;
  double grad_clip_norm = 0.0;  // 0 = no clipping
  int grad_accum_steps = 1;
};

struct ScheduleConfig {
  std::string type = "warmup_cos";  // warmup_cos | multistep | constant
  int warmup_epochs = 3;
  int cosine_epochs = 0;  // 0 = the training epochs
  double min_lr = 1e-6;
  std::vector<int> milestones = {70};
  double gamma = 0.1;
};

const std::vector<std::string>& schedule_types();

// The schedule's learning rate for `epoch` (0-based); total_epochs fills cosine_epochs == 0.
// Throws prix::Error on an unknown type or inconsistent values.
double schedule_lr(const ScheduleConfig& s, double base_lr, int epoch, int total_epochs);

class TrainOptimizer {
 public:
  TrainOptimizer(torch::nn::Module& model, const OptimConfig& opt, const ScheduleConfig& sched, int total_epochs);

  // Sets every group's lr for this epoch.
  void set_epoch(int epoch);
  int epoch() const { return epoch_; }
  // Current lr of group 0 (non-encoder) / the encoder group (= group 0's when it is empty).
  double lr() const;
  double encoder_lr() const;
  size_t num_encoder_params() const { return n_encoder_; }

  // See the header comment. Returns true when an optimizer step happened.
  bool step_micro(const std::function<void()>& before_update = {});
  void zero_grad();
  // Drops gradients of an unfinished accumulation group (micro_count() > 0), e.g. at epoch end.
  void discard_partial();
  int64_t steps() const { return steps_; }          // optimizer updates so far
  int micro_count() const { return micro_; }         // micro-batches since the last update
  double last_grad_norm() const { return grad_norm_; }  // before clipping; −1 if not computed

  torch::optim::AdamW& adamw() { return *adamw_; }
  // Trainable parameters by name (the order of model.named_parameters()).
  const std::vector<std::pair<std::string, torch::Tensor>>& params() const { return params_; }

  // AdamW state by parameter name: "<name>.exp_avg", "<name>.exp_avg_sq", "<name>.step" (int64
  // [1]), plus counters in "__optim__.counters" (int64 [3]: steps, micro, epoch). Parameters
  // that never stepped have no entries.
  std::vector<std::pair<std::string, torch::Tensor>> state_tensors() const;
  // Restores exactly what state_tensors() wrote (throws prix::Error on unknown names or shapes).
  void load_state_tensors(const std::vector<std::pair<std::string, torch::Tensor>>& state);

 private:
  OptimConfig opt_;
  ScheduleConfig sched_;
  int total_epochs_;
  int epoch_ = 0;
  int64_t steps_ = 0;
  int micro_ = 0;
  double grad_norm_ = -1.0;
  size_t n_encoder_ = 0;
  std::vector<std::pair<std::string, torch::Tensor>> params_;
  std::vector<double> group_mult_;
  int encoder_group_ = -1;
  std::unique_ptr<torch::optim::AdamW> adamw_;
};

}  // namespace prix::train
