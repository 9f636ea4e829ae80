#include "prix/train/train_bench.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "prix/torchutil/autocast.h"
#include "prix/train/losses.h"
#include "prix/train/optim.h"

namespace prix::train {

TrainBenchResult benchmark_train_step(model::DrivingModel m, int batch, int iters, int warmup, const std::string& precision) {
  const auto& c = m->config();
  torch::manual_seed(0);
  auto cam = torch::rand({batch, 3, c.image_h, c.image_w});
  auto st = torch::randn({batch, c.status_dim});
  model::PrixTargets t;
  t.trajectory = torch::randn({batch, c.num_poses, 3}) * 5;
  t.agent_states = torch::randn({batch, c.num_agents, 5});
  t.agent_labels = torch::rand({batch, c.num_agents}) > 0.7;
  t.bev_semantic_map = torch::randint(0, c.bev_classes, {batch, c.bev_h, c.bev_w}, torch::kLong);
  OptimConfig oc;
  ScheduleConfig sc;
  sc.type = "constant";
  TrainOptimizer opt(*m, oc, sc, 1);
  LossConfig lc;
  m->train();
  std::vector<double> ms;
  for (int i = 0; i < warmup + iters; ++i) {
    using C = std::chrono::steady_clock;
    auto ms_since = [](C::time_point a) { return std::chrono::duration<double, std::milli>(C::now() - a).count(); };
    auto t0 = C::now();
    model::PrixOutputs out;
    {
      AutocastScope amp(cam.device(), precision);
      out = m->forward(cam, st);
    }
    const double f = ms_since(t0);
    auto terms = compute_losses(out, t, m->anchors(), lc);
    const double l = ms_since(t0) - f;
    terms.total.backward();
    const double b = ms_since(t0) - f - l;
    opt.step_micro();
    double d = ms_since(t0);
    if (std::getenv("PRIX_BENCH_VERBOSE"))
      std::fprintf(stderr, "step %d: forward %.1f ms, losses %.1f ms, backward %.1f ms, optimizer %.1f ms\n", i, f, l, b, d - f - l - b);
    if (i >= warmup) ms.push_back(d);
  }
  std::sort(ms.begin(), ms.end());
  TrainBenchResult r;
  r.batch = batch, r.iters = iters;
  r.min_ms = ms.front();
  r.p50_ms = ms[ms.size() / 2];
  r.samples_per_s = 1000.0 * batch / r.p50_ms;
  return r;
}

}  // namespace prix::train
