// `prix anchors`: k-means trajectory anchors (plan_anchor [K, 8, 2]) from a data set's split.
#include <cstdio>

#include "prix/core/error.h"
#include "prix/torchutil/runtime.h"
#include "prix/train/anchors.h"
#include "prix/train/checkpoint.h"
#include "prix/data/source_spec.h"
#include "verb.h"

namespace {
struct Opts {
  std::string data, split = "train", out;
  int k = 20, restarts = 10, max_iter = 300, threads = 0;
  uint64_t seed = 0;
};

prix::app::Verb v("anchors", prix::app::tensor_verb_help("anchors"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--data", o->data, "scene source: world:DIR (or a dataset folder), navsim:ROOT[,split=,filter=,maps=] or nuscenes:ROOT[,version=]")->required();
  sub.add_option("--split", o->split, "split to read")->capture_default_str();
  sub.add_option("--k", o->k, "number of anchors")->capture_default_str()->check(CLI::Range(1, 100000));
  sub.add_option("--seed", o->seed, "k-means seed")->capture_default_str();
  sub.add_option("--restarts", o->restarts, "k-means++ restarts (best inertia wins)")
      ->capture_default_str()->check(CLI::Range(1, 1000));
  sub.add_option("--max-iter", o->max_iter, "Lloyd iterations per restart")->capture_default_str()->check(CLI::Range(1, 100000));
  sub.add_option("--out", o->out, "output anchors .safetensors")->required();
  return std::function<int()>([o]() -> int {
    using namespace prix;
    std::fprintf(stderr, "anchors: seed %llu\n", (unsigned long long)o->seed);
    const auto source = data::open_scene_source(o->data);
    const torch::Tensor traj = train::load_trajectories(*source, o->split);
    if (traj.dim() != 3 || traj.size(0) == 0)
      throw Error(o->data + ": split '" + o->split + "' has no trajectories");
    train::KMeansOptions km;
    km.k = o->k;
    km.seed = o->seed;
    km.restarts = o->restarts;
    km.max_iter = o->max_iter;
    train::KMeansResult info;
    const torch::Tensor a = train::compute_anchors(traj, km, &info);
    train::save_anchors(o->out, a,
                        {{"data", source->name()},
                         {"split", o->split},
                         {"k", std::to_string(o->k)},
                         {"seed", std::to_string(o->seed)},
                         {"restarts", std::to_string(o->restarts)},
                         {"trajectories", std::to_string(traj.size(0))},
                         {"inertia", std::to_string(info.inertia)},
                         {"git_revision", train::git_revision()}});
    std::printf("wrote %s: plan_anchor [%d, %lld, 2] from %lld trajectories, mean squared error %.4f m^2 per waypoint\n",
                o->out.c_str(), o->k, (long long)a.size(1), (long long)traj.size(0),
                info.inertia / static_cast<double>(traj.size(0) * a.size(1)));
    return 0;
  });
});
}  // namespace
