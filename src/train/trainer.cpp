#include "prix/train/trainer.h"

#include <torch/torch.h>

#include <chrono>
#include <fstream>
#include <optional>

#include "prix/core/atomic_file.h"
#include "prix/core/build_info.h"
#include "prix/core/error.h"
#include "prix/core/log.h"
#include "prix/data/loader.h"
#include "prix/data/mirror.h"
#include "prix/model/feature_spec.h"
#include "prix/model/import.h"
#include "prix/model/prix_model.h"
#include "prix/model/weights.h"
#include "prix/torchutil/autocast.h"
#include "prix/torchutil/runtime.h"
#include "prix/torchutil/sample_rng.h"
#include "prix/torchutil/sync_batchnorm.h"
#include "prix/train/anchors.h"
#include "prix/train/checkpoint.h"
#include "prix/train/loop.h"
#include "prix/train/train_config.h"
#include "prix/train/run_folder.h"

namespace prix::train {

namespace {
void append_line(const std::string& path, const std::string& line) {
  const std::string old = file_exists(path) ? read_file(path) : "";
  write_file_atomic(path, old + line + "\n");
}

struct Recipe {
  model::ModelConfig model;
  TrainConfig train;
};

// The recipe and model config files with the caller's overrides (seed, anchors, epochs), checked
// before any work.
Recipe effective_recipe(const TrainRunOptions& opt) {
  Recipe r{model::load_model_config(opt.model_config), TrainConfig::from_file(opt.train_config)};
  TrainConfig& tcfg = r.train;
  if (opt.has_seed) tcfg.seed = opt.seed;
  if (!opt.anchors.empty()) {
    if (!file_exists(opt.anchors)) throw FileError(opt.anchors, "no such anchors file (--anchors; prix anchors writes one)");
    tcfg.anchors = opt.anchors;  // into the effective recipe the run folder keeps
  }
  if (opt.epochs < 0) throw Error("train: --epochs " + std::to_string(opt.epochs) + " must be positive (0 = the recipe's)");
  if (opt.epochs > 0) {
    // An override goes through the recipe's own checks (schedule vs epochs) before any work.
    const std::string note = override_epochs(tcfg, opt.epochs, opt.train_config + " with --epochs " + std::to_string(opt.epochs));
    if (!note.empty()) log_info("train: " + note);
  }
  if (!(opt.dist_timeout_s > 0) || opt.dist_timeout_s > 86400)
    throw Error("train: --dist-timeout " + std::to_string(opt.dist_timeout_s) + " must be in (0, 86400] seconds");
  if (!opt.source) throw Error("train: no scene source (TrainRunOptions::source: the caller opens --data)");
  return r;
}

// --resume refuses a finished run, and a recipe or model config that differs from the run's
// unless forced (then recorded in the run folder).
void check_resume(const TrainRunOptions& opt, const Recipe& r) {
  if (file_exists(opt.out_dir + "/checkpoints/final.safetensors"))
    throw Error(opt.out_dir + ": this run already finished (checkpoints/final.safetensors); nothing to resume");
  for (auto [file, now] : {std::pair<std::string, std::string>{"train_config.yaml", r.train.to_yaml()}, {"model_config.yaml", r.model.to_yaml()}}) {
    const std::string p = opt.out_dir + "/" + file;
    if (!file_exists(p) || read_file(p) == now) continue;
    if (!opt.force)
      throw Error(p + " differs from the recipe/model given to --resume; resuming would mix two trainings (pass --force to "
                  "resume anyway; it is recorded)");
    append_line(opt.out_dir + "/forced_resumes.log", "resumed with a different " + file + " (--force)");
    log_warn("--resume --force: " + file + " differs from the run's; recorded in forced_resumes.log");
  }
}

// The recipe's encoder weights and anchors into a new model; returns the anchors the losses use.
torch::Tensor prepare_model(model::DrivingModel& m, const TrainConfig& tcfg, bool main) {
  if (!tcfg.encoder_weights.empty()) {
    // Before the broadcast, so every process starts from the same encoder; a resumed checkpoint
    // overwrites it later.
    std::vector<std::string> dropped;
    auto rep = model::init_encoder(*m, tcfg.encoder_weights, &dropped);
    if (main)
      log_info("encoder from " + tcfg.encoder_weights + ": " + std::to_string(rep.filled.size()) + " tensors filled, " +
               std::to_string(dropped.size()) + " classifier tensors dropped");
  }
  torch::Tensor anchors = m->anchors();
  if (!tcfg.anchors.empty()) {
    auto a = load_anchors(tcfg.anchors);
    if (m->anchors().defined()) m->set_anchors(a);
    anchors = a;
    if (main) log_info("anchors: " + tcfg.anchors + " (" + std::to_string(a.size(0)) + " trajectories)");
  } else if (main && anchors.defined()) {
    // Said, not silent: a user who just ran `prix anchors` expects those to be used.
    log_info("anchors: the model's built-in " + std::to_string(anchors.size(0)) +
             " (the recipe names none; pass --anchors FILE from prix anchors, or set anchors: in the recipe)");
  }
  return anchors;
}

// Ranks started with different inputs would train apart (or stop in a collective after an epoch,
// having written a checkpoint as if all were well): refuse before the first one.
void check_ranks_agree(Distributed& dist, const Recipe& r, const torch::Tensor& anchors, bool resume) {
  std::string anchor_bytes = "none";
  if (anchors.defined()) {
    auto a = anchors.contiguous().to(torch::kCPU);
    anchor_bytes.assign(static_cast<const char*>(a.data_ptr()), a.nbytes());
  }
  dist.check_same({{"training recipe", r.train.to_yaml()},
                   {"model config", r.model.to_yaml()},
                   {"anchors", anchor_bytes},
                   {"prix build (git revision)", build_git_revision()},
                   {"resume", resume ? "yes" : "no"}});
}

struct Datasets {
  std::unique_ptr<data::SceneDataset> train, val;
};

// The training split (refused when incomplete: it would fail mid-epoch, after checkpoints) and,
// when validating, the validation split (a warning when it cannot be opened).
Datasets open_datasets(const TrainRunOptions& opt, const Recipe& r, bool with_camera, Distributed& dist) {
  const auto spec = model::feature_spec_for(r.model);
  const TrainConfig& tcfg = r.train;
  const auto& source = opt.source;
  Datasets d;
  d.train = std::make_unique<data::SceneDataset>(source, opt.train_split, spec, with_camera, tcfg.data.feature_cache);
  if (tcfg.data.command_repeats != std::vector<int>{1, 1, 1, 1}) {
    const size_t scenes = d.train->size();
    d.train->repeat_by_command(tcfg.data.command_repeats);
    if (dist.is_main()) {
      const auto& c = tcfg.data.command_repeats;
      log_info("training split '" + opt.train_split + "': " + std::to_string(scenes) + " scenes, " + std::to_string(d.train->size()) +
               " per epoch (command_repeats left " + std::to_string(c[0]) + ", straight " + std::to_string(c[1]) + ", right " +
               std::to_string(c[2]) + ", unknown " + std::to_string(c[3]) + ")");
    }
  }
  int missing = 0;
  std::string first;
  for (auto& t : d.train->tokens())
    if (!source->has(t) && missing++ == 0) first = t;
  if (missing)
    throw Error(source->name() + ": " + std::to_string(missing) + " of " + std::to_string(d.train->size()) + " scenes of split '" +
                opt.train_split + "' are missing (first: " + first + ")");
  if (tcfg.val_every_epochs > 0 && opt.validate) {
    try {
      d.val = std::make_unique<data::SceneDataset>(source, opt.val_split, spec, with_camera, tcfg.data.feature_cache);
    } catch (const Error& e) {
      log_warn(std::string("no validation: ") + e.what());
    }
  }
  if (dist.active()) {
    auto joined = [](const std::vector<std::string>& v) {
      std::string s = std::to_string(v.size()) + ":";
      for (auto& t : v) s += t + "\n";
      return s;
    };
    dist.check_same({{"training split (" + opt.train_split + ": its scene tokens)", joined(d.train->tokens())},
                     {"validation split (" + opt.val_split + ")", d.val ? joined(d.val->tokens()) : std::string("none")}});
  }
  return d;
}

LoopOptions loop_options(const TrainRunOptions& opt, const Recipe& r, size_t dataset_size, bool main) {
  const TrainConfig& tcfg = r.train;
  LoopOptions lo;
  lo.run_dir = opt.out_dir;
  lo.dataset_size = dataset_size;
  lo.epochs = tcfg.epochs;
  lo.batch_size = tcfg.batch_size;
  lo.seed = tcfg.seed;
  lo.checkpoint_every_epochs = tcfg.checkpoint_every_epochs;
  lo.log_every_steps = tcfg.log_every_steps;
  lo.max_steps_per_epoch = tcfg.max_steps_per_epoch;
  lo.resume = opt.resume;
  lo.per_sample_rng = tcfg.per_sample_rng;
  lo.progress = opt.progress && main;
  lo.config_yaml = tcfg.to_yaml();
  lo.model_config_yaml = r.model.to_yaml();
  return lo;
}

// Forward + losses of one micro-batch: the recipe's mirroring, diffusion timesteps and noise,
// mixed precision (autocast bf16 on CPU, fast where the CPU has AVX-512 BF16, and CUDA; the
// losses, the backward's accumulation and the AdamW update stay float32).
std::function<LossTerms(const std::vector<size_t>&)> loss_hook(model::DrivingModel& m, data::PrefetchLoader& loader,
                                                               const TrainConfig& tcfg, const torch::Tensor& anchors,
                                                               Distributed& dist) {
  const std::string precision = tcfg.mixed_precision ? "bf16" : "fp32";
  if (tcfg.mixed_precision && dist.is_main()) log_info("mixed precision: autocast bf16 for the forward");
  return [&m, &loader, &tcfg, anchors, &dist, precision](const std::vector<size_t>& idx) {
    auto b = loader.get(idx);
    if (tcfg.data.mirror_probability > 0) {
      // Drawn per sample (inside the per-sample RNG scope): the same mirrors at any world size.
      constexpr int64_t kLevels = 1 << 20;
      auto u = torchutil::randint(kLevels, {(int64_t)idx.size()}, torch::kLong);
      data::mirror_samples(b, u < (int64_t)std::llround(tcfg.data.mirror_probability * kLevels));
    }
    m->train();
    model::ForwardOptions fo;
    if (tcfg.diffusion_t_max != 50 && m->uses_diffusion_timesteps())
      fo.timesteps = torchutil::randint(tcfg.diffusion_t_max, {(int64_t)idx.size()}, torch::kLong);
    if (tcfg.diffusion_noise_scale != 1.0 && m->uses_diffusion_timesteps()) {
      const auto a = m->anchors();  // [K, T, 2]
      fo.noise_tensor = torchutil::randn({(int64_t)idx.size(), a.size(0), a.size(1), 2}, a.options()) * tcfg.diffusion_noise_scale;
    }
    model::PrixOutputs out;
    {
      AutocastScope amp(b.camera.device(), precision);
      out = m->forward(b.camera, b.status, fo);
    }
    // The agent box loss divides by the valid GT boxes of the batch: over several ranks, by
    // their mean over ranks (as DETR does), so the sum over ranks is one process's loss.
    double box_normalizer = 0;
    if (dist.active() && b.targets.agent_labels.defined())
      box_normalizer = dist.mean(b.targets.agent_labels.to(torch::kDouble).sum().item<double>());
    return compute_losses(out, b.targets, anchors, tcfg.loss, box_normalizer);
  };
}

std::string validation_csv(const std::vector<ValidationScore>& scores) {
  std::string csv = "epoch,PDMS,NC,DAC,TTC,EP,C,scenes\n";
  for (auto x : scores)
    csv += std::to_string(x.epoch) + "," + std::to_string(x.pdms) + "," + std::to_string(x.sub["NC"]) + "," +
           std::to_string(x.sub["DAC"]) + "," + std::to_string(x.sub["TTC"]) + "," + std::to_string(x.sub["EP"]) + "," +
           std::to_string(x.sub["C"]) + "," + std::to_string(x.scenes) + "\n";
  return csv;
}

// The caller's validation hook every val_every_epochs and after the last epoch (rank 0), into
// res.validation and the run folder's validation.csv.
std::function<void(int)> validation_hook(const TrainRunOptions& opt, const TrainConfig& tcfg, model::DrivingModel& m,
                                         const data::SceneDataset* val, Distributed& dist, TrainRunResult& res) {
  return [&opt, &tcfg, &m, val, &dist, &res](int epoch) {
    if (!val || !opt.validate || !dist.is_main()) return;
    if ((epoch + 1) % tcfg.val_every_epochs != 0 && epoch + 1 != tcfg.epochs) return;
    auto v = opt.validate(m, *val, epoch + 1);
    v.epoch = epoch + 1;
    res.validation.push_back(v);
    log_info("epoch " + std::to_string(epoch + 1) + ": validation PDMS " + std::to_string(100 * v.pdms) + " on " +
             std::to_string(v.scenes) + " scenes");
    write_file_atomic(opt.out_dir + "/" + run_folder::kValidation, validation_csv(res.validation));
  };
}
}  // namespace

TrainRunResult run_training(const TrainRunOptions& opt) {
  auto t_start = std::chrono::steady_clock::now();
  const Recipe recipe = effective_recipe(opt);
  const TrainConfig& tcfg = recipe.train;
  const model::ModelConfig& mcfg = recipe.model;
  const int threads = set_threads(opt.threads);
  auto dist = Distributed::init(opt.dist ? *opt.dist : DistEnv::from_env(),
                                std::chrono::milliseconds(static_cast<int64_t>(opt.dist_timeout_s * 1000)));
  if (opt.resume && dist->is_main()) check_resume(opt, recipe);
  if (dist->is_main())
    log_info("train " + mcfg.name + " for " + std::to_string(tcfg.epochs) + " epochs, batch " + std::to_string(tcfg.batch_size) +
             " x " + std::to_string(dist->world_size()) + " process(es), seed " + std::to_string(tcfg.seed) + ", " +
             std::to_string(threads) + " threads");
  seed_everything(tcfg.seed);
  model::DrivingModel m = model::create_model(mcfg);
  const torch::Tensor anchors = prepare_model(m, tcfg, dist->is_main());
  if (dist->active()) {
    check_ranks_agree(*dist, recipe, anchors, opt.resume);
    dist->broadcast_module(*m);
  }
  const Datasets ds = open_datasets(opt, recipe, m->reads_camera(), *dist);
  make_dirs(opt.out_dir);
  if (dist->is_main()) {
    write_file_atomic(opt.out_dir + "/" + run_folder::kTrainConfig, tcfg.to_yaml());
    write_file_atomic(opt.out_dir + "/" + run_folder::kModelConfig, mcfg.to_yaml());
  }
  TrainOptimizer optim(*m, tcfg.optim, tcfg.schedule, tcfg.epochs);
  data::PrefetchLoader loader(*ds.train, std::max(1, tcfg.data.num_workers));
  TrainRunResult res;
  LoopHooks hooks;
  if (tcfg.data.prefetch_batches > 0) hooks.prefetch = [&](const std::vector<size_t>& idx) { loader.prefetch(idx); };
  hooks.compute = loss_hook(m, loader, tcfg, anchors, *dist);
  hooks.end_of_epoch = validation_hook(opt, tcfg, m, ds.val.get(), *dist, res);
  std::optional<torchutil::BatchStatSumScope> sync_bn;
  if (tcfg.sync_batchnorm && dist->active()) {
    sync_bn.emplace([d = dist.get()](at::Tensor& t) {
      std::vector<torch::Tensor> v = {t};
      d->all_reduce_sum(v);
    });
    if (dist->is_main()) log_info("SyncBN: BatchNorm statistics over all " + std::to_string(dist->world_size()) + " processes");
  }
  auto lr = train_loop(*m, optim, *dist, loop_options(opt, recipe, ds.train->size(), dist->is_main()), hooks);
  sync_bn.reset();
  res.epochs = lr.epochs_done;
  res.steps = lr.steps;
  res.samples_per_s = lr.samples_per_s;
  res.last_epoch_losses = lr.last_epoch_means;
  if (dist->is_main()) {
    res.final_weights = opt.out_dir + "/" + run_folder::kFinalWeights;
    model::save_weights(res.final_weights, *m, mcfg,
                        {{"seed", std::to_string(tcfg.seed)}, {"epochs", std::to_string(res.epochs)},
                         {"git_revision", git_revision()}, {"train_config", tcfg.to_yaml()}});
    if (ds.train->cache_builds() + ds.train->cache_hits() > 0 && !tcfg.data.feature_cache.empty())
      log_info("feature cache " + tcfg.data.feature_cache + "/" + ds.train->fingerprint() + ": " +
               std::to_string(ds.train->cache_hits()) + " hits, " + std::to_string(ds.train->cache_builds()) + " built");
  }
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

}  // namespace prix::train
