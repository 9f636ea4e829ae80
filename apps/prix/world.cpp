// `prix world generate | show`: the synthetic world dataset (docs/world.md); `world show` is
// `prix show` on a dataset folder.
#include <algorithm>
#include <cstdio>
#include <memory>

#include "prix/core/error.h"
#include "prix/core/log.h"
#include "prix/core/run_lock.h"
#include "prix/eval/curation.h"
#include "prix/world/dataset.h"
#include "show.h"
#include "verb.h"

namespace {
struct WorldOpts {
  std::string config, out, dir, scene, picture;
  int scenes = 0, shards = 1, shard = 0, threads = 1;
  uint64_t seed = 0;
  bool no_progress = false, curate = false, hide_hazards = false, two_stage = false;
};
}  // namespace

static prix::app::Verb world_verb("world", "synthetic driving world: generate a dataset | show a scene", [](CLI::App& sub) {
  auto o = std::make_shared<WorldOpts>();
  sub.require_subcommand(1);
  CLI::App* gen = sub.add_subcommand("generate", "generate a dataset (resumable, sharded, deterministic)");
  gen->add_option("--config", o->config, "world config YAML (e.g. configs/world/default.yaml)")->required();
  gen->add_option("--scenes", o->scenes, "number of scenes in the dataset (all splits)")->required();
  gen->add_option("--seed", o->seed, "dataset seed")->required()->check(prix::app::seed_value());
  gen->add_option("--out", o->out, "output directory")->required();
  gen->add_option("--shards", o->shards, "number of generator processes");
  gen->add_option("--shard", o->shard, "index of this process (0-based)");
  prix::app::add_threads_option(*gen, o->threads, "worker threads in this process (default 1)");
  gen->add_flag("--no-progress", o->no_progress, "no progress bar");
  gen->add_flag("--curate", o->curate,
                "keep only scenes that constant velocity fails and the expert passes (NAVSIM's curation; "
                "thresholds in the config's curation: section, default PDMS 0.8); --scenes counts kept scenes");
  gen->add_flag("--two-stage", o->two_stage,
                "also write each scene's frame 0.5 s earlier and its synthetic follow-ups, for `prix eval --two-stage` "
                "(= two_stage.enabled: true in the config)");
  gen->add_flag("--hide-hazards", o->hide_hazards,
                "probe: render the images without the scenario's hazard (same scenes and tokens otherwise), to test "
                "whether a planner sees it");
  CLI::App* show = sub.add_subcommand("show", "draw one scene: stitched cameras above a BEV picture (alias of prix show --data DIR)");
  show->add_option("dir", o->dir, "dataset directory")->required();
  show->add_option("--scene", o->scene, "scene token (or index into the split files)")->required();
  show->add_option("--out", o->picture, "output picture (.png / .jpg)")->required();
  return std::function<int()>([o, gen, show] {
    using namespace prix;
    if (gen->parsed()) {
      world::WorldConfig cfg = world::load_world_config(o->config);
      if (o->curate) cfg.curation.enabled = true;
      if (o->two_stage) cfg.two_stage.enabled = true;
      world::DatasetOptions d;
      if (cfg.curation.enabled) d.filter = eval::curation_filter(cfg.curation);
      d.out = o->out, d.scenes = o->scenes, d.seed = o->seed, d.shards = o->shards, d.shard = o->shard;
      d.threads = o->threads, d.progress = !o->no_progress, d.hide_hazards = o->hide_hazards;
      // Two generators of one shard into one folder would interleave their scenes and manifests.
      RunLock lock(o->out, o->shards > 1 ? ".lock.shard-" + std::to_string(o->shard) + "-of-" + std::to_string(o->shards) : ".lock");
      log_info("world generate: seed " + std::to_string(o->seed) + ", " + std::to_string(o->scenes) + " scenes -> " + o->out);
      auto st = world::generate_dataset(cfg, d);
      char buf[200];
      std::snprintf(buf, sizeof buf, "world generate: %d scenes in this shard, %d written, %d already done, %.1f s (%.1f scenes/s)",
                    st.planned, st.written, st.skipped, st.seconds, st.written / std::max(st.seconds, 1e-9));
      log_info(buf);
      if (cfg.curation.enabled) {
        std::snprintf(buf, sizeof buf, "world generate: curation kept %d of %d candidates (rule and per-kind counts in manifest.json)",
                      st.curation.kept, st.curation.candidates);
        log_info(buf);
      }
      return 0;
    }
    if (show->parsed()) {
      app::show_scene(o->dir, o->scene, o->picture, "world show");
      return 0;
    }
    return 1;
  });
});
