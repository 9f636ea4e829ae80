// `prix train`: train a model preset on a world dataset split.
#include <cstdio>

#include "common.h"
#include "prix/core/run_lock.h"
#include "prix/data/source_spec.h"
#include "prix/train/dist_env.h"
#include "prix/train/local_ranks.h"
#include "prix/train/trainer.h"
#include "verb.h"

namespace {
prix::app::Verb v("train", prix::app::tensor_verb_help("train"), [](CLI::App& sub) {
  auto o = std::make_shared<prix::train::TrainRunOptions>();
  auto seed = std::make_shared<uint64_t>(0);
  auto procs = std::make_shared<int>(1);
  sub.add_option("--model", o->model_config, "model config YAML or preset name")->required();
  sub.add_option("--train", o->train_config, "training recipe YAML (configs/train/*.yaml)")->required();
  sub.add_option("--data", o->data, "scene source: world:DIR (or a dataset folder), navsim:ROOT[,split=,filter=,maps=] or nuscenes:ROOT[,version=]")->required();
  sub.add_option("--out", o->out_dir, "run directory")->required();
  sub.add_flag("--resume", o->resume, "continue from the run's latest checkpoint (bit-exact on CPU)");
  sub.add_flag("--force", o->force, "with --resume: accept a recipe/model config that differs from the run's (recorded)");
  auto* so = sub.add_option("--seed", *seed, "seed (overrides the recipe's)");
  prix::app::add_threads_option(sub, o->threads, "intra-op threads (default: all cores)");
  sub.add_option("--epochs", o->epochs, "override the recipe's epoch count");
  sub.add_option("--anchors", o->anchors, "trajectory anchors (prix anchors --out FILE), overriding the recipe's anchors:");
  sub.add_option("--train-split", o->train_split, "training split")->capture_default_str();
  sub.add_option("--val-split", o->val_split, "validation split")->capture_default_str();
  sub.add_option("--procs", *procs,
                 "data-parallel processes on this machine, each on --threads threads (rank 0 here, the others as "
                 "children logging to OUT/rankK.log; global batch = procs x the recipe's batch_size)")
      ->capture_default_str();
  sub.add_option("--dist-timeout", o->dist_timeout_s,
                 "seconds ranks wait for each other at start (WORLD_SIZE > 1; then one error line, exit 1)")->capture_default_str();
  return std::function<int()>([o, seed, so, procs]() -> int {
    o->model_config = prix::app::resolve_model_config(o->model_config);
    o->has_seed = so->count() > 0;
    o->seed = *seed;
    o->validate = prix::app::pdms_validation(o->threads);
    // One writer per run folder: rank 0 holds the lock (the other ranks of a group write nothing).
    std::unique_ptr<prix::RunLock> lock;
    if (prix::train::DistEnv::from_env().rank == 0) lock = std::make_unique<prix::RunLock>(o->out_dir);
    o->source = prix::data::open_scene_source(o->data);
    auto r = prix::train::run_training_local(*o, *procs);
    prix::app::plot_run_curves(o->out_dir);
    if (!r.final_weights.empty()) {
      std::printf("trained %d epochs, %lld steps, %.1f samples/s, %.0f s; weights: %s\n", r.epochs, (long long)r.steps,
                  r.samples_per_s, r.wall_s, r.final_weights.c_str());
      for (auto& v : r.validation) std::printf("  epoch %d validation PDMS %.2f\n", v.epoch, 100 * v.pdms);
    }
    return 0;
  });
});
}  // namespace
