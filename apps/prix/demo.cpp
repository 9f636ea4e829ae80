// `prix demo` (placeholder until the full demo lands): runs prix on a synthetic input and prints
// the planned trajectory.
#include <cstdio>

#include "common.h"
#include "prix/torchutil/runtime.h"
#include "verb.h"

namespace {
struct Opts {
  std::string model = "prix";
  uint64_t seed = 0;
  int threads = 0;
};
prix::app::Verb v("demo", "run the planner end to end on the built-in synthetic world", [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--model", o->model, "model config or preset")->capture_default_str();
  sub.add_option("--seed", o->seed, "seed")->capture_default_str();
  sub.add_option("--threads", o->threads, "threads (default: all cores)");
  return std::function<int()>([o]() -> int {
    using namespace prix;
    int th = app::setup_threads(o->threads);
    seed_everything(o->seed);
    model::ModelConfig cfg;
    auto m = app::make_model(o->model, "", &cfg);
    auto cam = torch::rand({1, 3, cfg.image_h, cfg.image_w});
    auto st = torch::tensor({0.f, 1.f, 0.f, 0.f, 8.f, 0.f, 0.f, 0.f}).view({1, 8});
    torch::InferenceMode g;
    auto out = m->forward(cam, st);
    std::printf("model %s (%lld parameters, seed %llu, %d threads), untrained, synthetic input:\n", cfg.name.c_str(),
                (long long)model::count_parameters(*m), (unsigned long long)o->seed, th);
    for (int i = 0; i < cfg.num_poses; ++i)
      std::printf("  t=%.1fs  x=%8.3f  y=%8.3f  heading=%7.4f\n", 0.5 * (i + 1), out.trajectory[0][i][0].item<float>(),
                  out.trajectory[0][i][1].item<float>(), out.trajectory[0][i][2].item<float>());
    return 0;
  });
});
}  // namespace
