#include "prix/infer/benchmark.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

#include "prix/infer/flops.h"
#include "prix/model/prix_model.h"

namespace prix::infer {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }
double pct(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t i = (size_t)pos;
  return i + 1 < v.size() ? v[i] + (pos - i) * (v[i + 1] - v[i]) : v[i];
}
}  // namespace

double measure_matmul_peak(int n, int reps) {
  torch::InferenceMode g;
  auto a = torch::randn({n, n}), b = torch::randn({n, n}), c = torch::empty({n, n});
  torch::mm_out(c, a, b);  // warm-up
  std::vector<double> gf;
  for (int i = 0; i < reps; ++i) {
    auto t = Clock::now();
    torch::mm_out(c, a, b);
    gf.push_back(2.0 * n * n * (double)n / (ms_since(t) * 1e6));
  }
  return pct(gf, 0.5);
}

BenchResult run_benchmark(Planner& planner, int batch, int iters, int warmup, bool profile) {
  const auto& cfg = planner.config();
  const auto& o = planner.options();
  BenchResult r;
  r.model = cfg.name;
  r.device = o.device == "cuda" ? "cuda" : "cpu";
  r.precision = o.precision;
  r.threads = torch::get_num_threads();
  r.batch = batch, r.iters = iters, r.warmup = warmup;
  r.params = model::count_parameters(*planner.model());
  r.gflops = count_flops(cfg, batch, o.cache_value_proj, o.aux_heads).total() / 1e9;
  r.gflops_per_frame = r.gflops / batch;
  r.timed = "tensors in -> trajectory out (camera_feature [B,3,H,W] + status [B,8] to trajectory [B,8,3] on the host), "
            "after " + std::to_string(warmup) + " warm-up runs, camera preprocessing not included";
  torch::manual_seed(0);
  auto cam = torch::rand({batch, 3, cfg.image_h, cfg.image_w});
  auto st = torch::zeros({batch, cfg.status_dim});
  st.index_put_({torch::indexing::Slice(), 1}, 1.0);
  st.index_put_({torch::indexing::Slice(), 4}, 8.0);
  for (int i = 0; i < warmup; ++i) planner.plan(cam, st);
  std::vector<double> lat;
  for (int i = 0; i < iters; ++i) {
    auto t = Clock::now();
    auto res = planner.plan(cam, st);
    (void)res.trajectory.data_ptr<float>();  // on the host: nothing left pending
    lat.push_back(ms_since(t));
  }
  r.min_ms = *std::min_element(lat.begin(), lat.end());
  r.p50_ms = pct(lat, 0.5);
  r.p90_ms = pct(lat, 0.9);
  double s = 0;
  for (double v : lat) s += v;
  r.mean_ms = s / lat.size();
  r.fps = 1000.0 * batch / r.p50_ms;
  r.achieved_gflops_s = r.gflops / (r.p50_ms / 1000.0);
  if (r.device == "cpu") r.peak_gflops_s = measure_matmul_peak();
  // Stages of the PRIX network (the blind MLP has none).
  auto* network = planner.model()->as<model::PrixModelImpl>();
  if (profile && r.device == "cpu" && network) {
    // Median time of each stage, run in isolation on the same inputs.
    auto& m = *network;
    torch::InferenceMode g;
    std::vector<double> tb, te, tall;
    for (int i = 0; i < std::max(3, iters / 2); ++i) {
      auto t = Clock::now();
      auto bb = m._backbone(cam);
      tb.push_back(ms_since(t));
      t = Clock::now();
      auto e = m.encode(cam, st);
      te.push_back(ms_since(t));
      t = Clock::now();
      planner.plan(cam, st);
      tall.push_back(ms_since(t));
    }
    const double b = pct(tb, 0.5), e = pct(te, 0.5), a = pct(tall, 0.5);
    r.stage_ms = {{"backbone (ResNet + CaRT + FPN)", b},
                  {"token memory + planner grid + decoder", std::max(0.0, e - b)},
                  {"planner head (+ aux heads if on)", std::max(0.0, a - e)}};
  }
  return r;
}

std::string BenchResult::to_json() const {
  nlohmann::ordered_json j;
  j["model"] = model;
  j["params"] = params;
  j["gflops"] = gflops_per_frame;
  j["gflops_batch"] = gflops;
  j["latency_ms"] = {{"min", min_ms}, {"p50", p50_ms}, {"p90", p90_ms}, {"mean", mean_ms}};
  j["fps"] = fps;
  j["achieved_gflops_per_s"] = achieved_gflops_s;
  j["peak_matmul_gflops_per_s"] = peak_gflops_s;
  j["fraction_of_peak"] = peak_gflops_s > 0 ? achieved_gflops_s / peak_gflops_s : 0.0;
  j["threads"] = threads;
  j["device"] = device;
  j["precision"] = precision;
  j["batch"] = batch;
  j["iters"] = iters;
  j["warmup"] = warmup;
  j["timed"] = timed;
  if (!stage_ms.empty()) {
    nlohmann::ordered_json s;
    for (auto& [k, v] : stage_ms) s[k] = v;
    j["stage_ms"] = s;
  }
  return j.dump(2);
}

}  // namespace prix::infer
