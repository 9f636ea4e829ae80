#include "prix/train/train_config.h"

#include <yaml-cpp/yaml.h>

#include <limits>

#include "prix/data/features.h"

namespace prix::train {

TrainConfig TrainConfig::from_reader(ConfigReader& r) {
  TrainConfig c;
  const int imax = std::numeric_limits<int>::max();
  r.get("epochs", c.epochs, 1, 100000);
  r.get("batch_size", c.batch_size, 1, 1 << 20);
  r.get("seed", c.seed);
  r.get("val_every_epochs", c.val_every_epochs, 0, imax);
  r.get("checkpoint_every_epochs", c.checkpoint_every_epochs, 1, imax);
  r.get("log_every_steps", c.log_every_steps, 1, imax);
  r.get("max_steps_per_epoch", c.max_steps_per_epoch, 0, imax);
  r.get("mixed_precision", c.mixed_precision);
  r.get("sync_batchnorm", c.sync_batchnorm);
  r.get("per_sample_rng", c.per_sample_rng);
  r.get("diffusion_t_max", c.diffusion_t_max, 1, 1000);
  r.get("diffusion_noise_scale", c.diffusion_noise_scale, 0.0, 10.0);
  r.get("anchors", c.anchors);
  r.get("encoder_weights", c.encoder_weights);
  {
    ConfigReader o = r.child("optimizer");
    auto& p = c.optim;
    o.get("lr", p.lr, 0.0, 10.0);
    o.get("weight_decay", p.weight_decay, 0.0, 10.0);
    if (o.has("betas")) {
      std::vector<double> b;
      o.get("betas", b);
      if (b.size() != 2 || !(b[0] >= 0 && b[0] < 1) || !(b[1] >= 0 && b[1] < 1))
        throw ConfigError(o.source(), o.field("betas"), "expected two values in [0, 1)");
      p.beta1 = b[0];
      p.beta2 = b[1];
    }
    o.get("eps", p.eps, 0.0, 1.0);
    // AdamW divides by sqrt(v) + eps: eps 0 gives 0/0 = NaN on the first step for any weight
    // whose gradient is zero.
    if (!(p.eps > 0)) throw ConfigError(o.source(), o.field("eps"), "must be > 0 (AdamW divides by sqrt(v) + eps)");
    o.get("encoder_lr_mult", p.encoder_lr_mult, 0.0, 100.0);
    o.get("encoder_prefix", p.encoder_prefix);
    o.get("lr_mults", p.lr_mults);
    for (auto& [prefix, mult] : p.lr_mults)
      if (prefix.empty() || !(mult >= 0.0 && mult <= 100.0))
        throw ConfigError(o.source(), o.field("lr_mults"), "expected name prefix -> multiplier in [0, 100], got '" + prefix + "'");
    o.get("grad_clip_norm", p.grad_clip_norm, 0.0, 1e12);
    o.get("grad_accum_steps", p.grad_accum_steps, 1, 1 << 20);
    o.finish();
  }
  {
    ConfigReader s = r.child("schedule");
    auto& p = c.schedule;
    s.get_choice("type", p.type, schedule_types());
    s.get("warmup_epochs", p.warmup_epochs, 0, 100000);
    s.get("cosine_epochs", p.cosine_epochs, 0, 100000);
    s.get("min_lr", p.min_lr, 0.0, 10.0);
    s.get("milestones", p.milestones);
    for (size_t i = 0; i < p.milestones.size(); ++i)
      if (p.milestones[i] < 0 || (i > 0 && p.milestones[i] <= p.milestones[i - 1]))
        throw ConfigError(s.source(), s.field("milestones"), "must be increasing, non-negative epochs");
    s.get("gamma", p.gamma, 0.0, 1.0);
    s.finish();
    if (p.type == "warmup_cos") {
      const int e = p.cosine_epochs > 0 ? p.cosine_epochs : c.epochs;
      if (e <= p.warmup_epochs)
        throw ConfigError(s.source(), s.field("warmup_epochs"),
                          "warm-up (" + std::to_string(p.warmup_epochs) + ") must be shorter than the cosine (" +
                              std::to_string(e) + " epochs)");
      if (p.warmup_epochs == 0)
        throw ConfigError(s.source(), s.field("warmup_epochs"), "warmup_cos needs at least 1 warm-up epoch");
    }
  }
  {
    ConfigReader l = r.child("loss");
    auto& p = c.loss;
    l.get("trajectory_weight", p.trajectory_weight, 0.0, 1e6);
    l.get("agent_class_weight", p.agent_class_weight, 0.0, 1e6);
    l.get("agent_box_weight", p.agent_box_weight, 0.0, 1e6);
    l.get("bev_semantic_weight", p.bev_semantic_weight, 0.0, 1e6);
    l.get("trajectory_cls_weight", p.trajectory_cls_weight, 0.0, 1e6);
    l.get("trajectory_reg_weight", p.trajectory_reg_weight, 0.0, 1e6);
    l.get("focal_gamma", p.focal_gamma, 0.0, 10.0);
    l.get("focal_alpha", p.focal_alpha, 0.0, 1.0);
    l.get("trajectory_cls_soft_m", p.trajectory_cls_soft_m, 0.0, 100.0);
    l.finish();
  }
  {
    ConfigReader d = r.child("data");
    d.get("num_workers", c.data.num_workers, 0, 256);
    d.get("prefetch_batches", c.data.prefetch_batches, 0, 1);  // the loader prefetches at most the next batch
    d.get("feature_cache", c.data.feature_cache);
    d.get("command_repeats", c.data.command_repeats);
    const std::string problem = data::command_repeats_problem(c.data.command_repeats);
    if (!problem.empty()) throw ConfigError(d.source(), d.field("command_repeats"), problem);
    d.get("mirror_probability", c.data.mirror_probability, 0.0, 1.0);
    d.finish();
  }
  r.finish();
  return c;
}

std::string override_epochs(TrainConfig& c, int epochs, const std::string& source) {
  if (epochs < 1) throw Error(source + ": --epochs " + std::to_string(epochs) + " must be at least 1");
  c.epochs = epochs;
  std::string note;
  auto& s = c.schedule;
  if (s.type == "warmup_cos" && s.cosine_epochs == 0 && epochs <= s.warmup_epochs) {
    const int was = s.warmup_epochs;
    if (epochs >= 2) {
      s.warmup_epochs = epochs - 1;
      note = "--epochs " + std::to_string(epochs) + ": warm-up shortened from " + std::to_string(was) + " to " +
             std::to_string(s.warmup_epochs) + " epoch(s) to fit the run";
    } else {
      s.type = "constant";
      s.warmup_epochs = 0;
      note = "--epochs 1: a one-epoch smoke run: no warm-up (the recipe's is " + std::to_string(was) +
             " epoch(s)), constant learning rate at the recipe's base";
    }
  }
  c = TrainConfig::from_string(c.to_yaml(), source);  // the recipe's own checks, on the result
  return note;
}

TrainConfig TrainConfig::from_file(const std::string& path) {
  ConfigReader r = ConfigReader::from_file(path);
  return from_reader(r);
}

TrainConfig TrainConfig::from_string(const std::string& yaml, const std::string& source) {
  ConfigReader r = ConfigReader::from_string(yaml, source);
  return from_reader(r);
}

std::string TrainConfig::to_yaml() const {
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  e << YAML::BeginMap;
  e << YAML::Key << "epochs" << YAML::Value << epochs;
  e << YAML::Key << "batch_size" << YAML::Value << batch_size;
  e << YAML::Key << "seed" << YAML::Value << seed;
  e << YAML::Key << "val_every_epochs" << YAML::Value << val_every_epochs;
  e << YAML::Key << "checkpoint_every_epochs" << YAML::Value << checkpoint_every_epochs;
  e << YAML::Key << "log_every_steps" << YAML::Value << log_every_steps;
  e << YAML::Key << "max_steps_per_epoch" << YAML::Value << max_steps_per_epoch;
  e << YAML::Key << "mixed_precision" << YAML::Value << mixed_precision;
  e << YAML::Key << "sync_batchnorm" << YAML::Value << sync_batchnorm;
  e << YAML::Key << "per_sample_rng" << YAML::Value << per_sample_rng;
  e << YAML::Key << "diffusion_t_max" << YAML::Value << diffusion_t_max;
  e << YAML::Key << "diffusion_noise_scale" << YAML::Value << diffusion_noise_scale;
  e << YAML::Key << "anchors" << YAML::Value << anchors;
  e << YAML::Key << "encoder_weights" << YAML::Value << encoder_weights;
  e << YAML::Key << "optimizer" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "lr" << YAML::Value << optim.lr;
  e << YAML::Key << "weight_decay" << YAML::Value << optim.weight_decay;
  e << YAML::Key << "betas" << YAML::Value << YAML::Flow << std::vector<double>{optim.beta1, optim.beta2};
  e << YAML::Key << "eps" << YAML::Value << optim.eps;
  e << YAML::Key << "encoder_lr_mult" << YAML::Value << optim.encoder_lr_mult;
  e << YAML::Key << "encoder_prefix" << YAML::Value << optim.encoder_prefix;
  if (!optim.lr_mults.empty()) {
    e << YAML::Key << "lr_mults" << YAML::Value << YAML::BeginMap;
    for (auto& [prefix, mult] : optim.lr_mults) e << YAML::Key << prefix << YAML::Value << mult;
    e << YAML::EndMap;
  }
  e << YAML::Key << "grad_clip_norm" << YAML::Value << optim.grad_clip_norm;
  e << YAML::Key << "grad_accum_steps" << YAML::Value << optim.grad_accum_steps;
  e << YAML::EndMap;
  e << YAML::Key << "schedule" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "type" << YAML::Value << schedule.type;
  e << YAML::Key << "warmup_epochs" << YAML::Value << schedule.warmup_epochs;
  e << YAML::Key << "cosine_epochs" << YAML::Value << schedule.cosine_epochs;
  e << YAML::Key << "min_lr" << YAML::Value << schedule.min_lr;
  e << YAML::Key << "milestones" << YAML::Value << YAML::Flow << schedule.milestones;
  e << YAML::Key << "gamma" << YAML::Value << schedule.gamma;
  e << YAML::EndMap;
  e << YAML::Key << "loss" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "trajectory_weight" << YAML::Value << loss.trajectory_weight;
  e << YAML::Key << "agent_class_weight" << YAML::Value << loss.agent_class_weight;
  e << YAML::Key << "agent_box_weight" << YAML::Value << loss.agent_box_weight;
  e << YAML::Key << "bev_semantic_weight" << YAML::Value << loss.bev_semantic_weight;
  e << YAML::Key << "trajectory_cls_weight" << YAML::Value << loss.trajectory_cls_weight;
  e << YAML::Key << "trajectory_reg_weight" << YAML::Value << loss.trajectory_reg_weight;
  e << YAML::Key << "focal_gamma" << YAML::Value << loss.focal_gamma;
  e << YAML::Key << "focal_alpha" << YAML::Value << loss.focal_alpha;
  e << YAML::Key << "trajectory_cls_soft_m" << YAML::Value << loss.trajectory_cls_soft_m;
  e << YAML::EndMap;
  e << YAML::Key << "data" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "num_workers" << YAML::Value << data.num_workers;
  e << YAML::Key << "prefetch_batches" << YAML::Value << data.prefetch_batches;
  e << YAML::Key << "feature_cache" << YAML::Value << data.feature_cache;
  e << YAML::Key << "command_repeats" << YAML::Value << YAML::Flow << data.command_repeats;
  e << YAML::Key << "mirror_probability" << YAML::Value << data.mirror_probability;
  e << YAML::EndMap;
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace prix::train
