// `prix bench`: latency of the planner runtime (tensors in -> trajectory out, after warm-up,
// camera preprocessing not included), FLOPs, and the machine's matrix-product peak.
#pragma once
#include <string>
#include <vector>

#include "prix/infer/planner.h"

namespace prix::infer {

struct BenchResult {
  std::string model, device, precision;
  int threads = 0, batch = 0, iters = 0, warmup = 0;
  int64_t params = 0;
  double gflops = 0;             // per forward of `batch` frames
  double gflops_per_frame = 0;
  double min_ms = 0, p50_ms = 0, p90_ms = 0, mean_ms = 0;
  double fps = 0;                // frames per second at p50
  double achieved_gflops_s = 0;  // gflops / p50
  double peak_gflops_s = 0;      // float32 matrix product at the same thread count
  std::vector<std::pair<std::string, double>> stage_ms;  // with --profile: median per stage
  std::string timed;             // what the timing covers, in words
  std::string to_json() const;
};

// Median GFLOP/s of an n x n float32 matrix product on the current thread count.
double measure_matmul_peak(int n = 2048, int reps = 6);

BenchResult run_benchmark(Planner& planner, int batch, int iters, int warmup, bool profile);

}  // namespace prix::infer
