// Training-step throughput (forward + losses + backward + AdamW step) on in-memory random
// batches: the `prix bench --train` figure. Data loading is not included (see --data-rate).
#pragma once
#include <string>

#include "prix/model/driving_model.h"

namespace prix::train {

struct TrainBenchResult {
  double min_ms = 0, p50_ms = 0, samples_per_s = 0;
  int batch = 0, iters = 0;
};

// precision: fp32, or bf16 / fp16 autocast for the forward (as `mixed_precision: true` trains).
TrainBenchResult benchmark_train_step(model::DrivingModel m, int batch, int iters, int warmup,
                                      const std::string& precision = "fp32");

}  // namespace prix::train
