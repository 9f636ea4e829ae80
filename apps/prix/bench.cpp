// `prix bench`: planner latency, FLOPs and the machine's matrix-product peak.
#include <cstdio>

#include "common.h"
#include "prix/infer/benchmark.h"
#include "prix/train/train_bench.h"
#include "prix/torchutil/runtime.h"
#include "verb.h"

namespace {
struct Opts {
  std::string model = "prix", weights, precision = "fp32", device = "cpu";
  int threads = 0, batch = 1, iters = 20, warmup = 3;
  bool json = false, profile = false, faithful = false, train = false;
};
prix::app::Verb v("bench", prix::app::tensor_verb_help("bench"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--model", o->model, "model config or preset")->capture_default_str();
  sub.add_option("--weights", o->weights, "weights (default: fresh initialisation; speed does not depend on values)");
  prix::app::add_threads_option(sub, o->threads, "intra-op threads (default: all cores)");
  sub.add_option("--batch", o->batch, "frames per forward")->capture_default_str()->check(CLI::Range(1, 1024));
  sub.add_option("--iters", o->iters, "timed iterations")->capture_default_str()->check(CLI::Range(1, 100000));
  sub.add_option("--warmup", o->warmup, "untimed warm-up iterations")->capture_default_str()->check(CLI::Range(0, 1000));
  sub.add_option("--precision", o->precision, "fp32 | fp16 | bf16")->check(CLI::IsMember({"fp32", "fp16", "bf16"}))->capture_default_str();
  sub.add_option("--device", o->device, "cpu | cuda")->check(CLI::IsMember({"cpu", "cuda"}))->capture_default_str();
  sub.add_flag("--faithful", o->faithful, "time the plain eval-mode model (every runtime optimisation off)");
  sub.add_flag("--profile", o->profile, "also time the stages separately");
  sub.add_flag("--json", o->json, "print one JSON object");
  sub.add_flag("--train", o->train, "time training steps instead (forward + losses + backward + AdamW, random in-memory batches)");
  return std::function<int()>([o]() -> int {
    using namespace prix;
    infer::PlannerOptions po = o->faithful ? infer::PlannerOptions::faithful() : infer::PlannerOptions();
    po.threads = o->threads;
    po.precision = o->precision;
    po.device = o->device;
    if (o->faithful) po.aux_heads = false;
    seed_everything(0);
    if (o->train) {
      set_threads(o->threads);
      auto m = app::make_model(o->model, o->weights, nullptr);
      auto r = train::benchmark_train_step(m, o->batch, o->iters, o->warmup, o->precision);
      if (o->json)
        std::printf("{\"model\": \"%s\", \"mode\": \"train\", \"precision\": \"%s\", \"batch\": %d, \"threads\": %d, \"step_ms\": {\"min\": %.3f, \"p50\": %.3f}, \"samples_per_s\": %.3f}\n",
                    m->config().name.c_str(), o->precision.c_str(), r.batch, torch::get_num_threads(), r.min_ms, r.p50_ms, r.samples_per_s);
      else
        std::printf("train step of %s, %s, batch %d, %d threads: min %.1f ms, p50 %.1f ms, %.2f samples/s (random in-memory batches, no data loading)\n",
                    m->config().name.c_str(), o->precision.c_str(), r.batch, torch::get_num_threads(), r.min_ms, r.p50_ms, r.samples_per_s);
      return 0;
    }
    infer::Planner planner(app::make_model(o->model, o->weights, nullptr), po);
    auto r = infer::run_benchmark(planner, o->batch, o->iters, o->warmup, o->profile);
    if (o->json) {
      std::printf("%s\n", r.to_json().c_str());
      return 0;
    }
    std::printf("model        %s (%lld parameters)\n", r.model.c_str(), (long long)r.params);
    std::printf("device       %s, %s, %d threads, batch %d%s\n", r.device.c_str(), r.precision.c_str(), r.threads, r.batch,
                o->faithful ? ", faithful path" : ", optimised runtime");
    std::printf("timed        %s\n", r.timed.c_str());
    std::printf("GFLOPs       %.2f per frame (counted)\n", r.gflops_per_frame);
    std::printf("latency      min %.1f ms  p50 %.1f ms  p90 %.1f ms  (%d iterations)\n", r.min_ms, r.p50_ms, r.p90_ms, r.iters);
    std::printf("FPS          %.2f\n", r.fps);
    std::printf("achieved     %.1f GFLOP/s", r.achieved_gflops_s);
    if (r.peak_gflops_s > 0)
      std::printf("  = %.0f%% of the measured %.1f GFLOP/s float32 matrix-product peak", 100 * r.achieved_gflops_s / r.peak_gflops_s,
                  r.peak_gflops_s);
    std::printf("\n");
    for (auto& [k, ms] : r.stage_ms) std::printf("  stage %-42s %8.1f ms\n", k.c_str(), ms);
    return 0;
  });
});
}  // namespace
