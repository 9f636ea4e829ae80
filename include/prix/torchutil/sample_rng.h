// Per-sample random streams for training, so that a sample's diffusion timestep, noise and
// dropout masks depend on (seed, epoch, sample) only — not on which process or which batch
// position it landed in. With them, 2 processes x batch B/2 draw exactly what 1 process x batch B
// draws (torch's global generator would give rank 0 and rank 1 the same numbers, and one
// process different numbers again).
//
// Inside a SampleRngScope every draw below takes a tensor whose leading dimension is the batch
// (or a batch-major multiple of it, e.g. [B·heads, ...]) and fills sample b's slice from its own
// generator, seeded by (key_b, n) where n counts the draws made in the scope. Every process runs
// the same code, so the n-th draw is the same draw everywhere. Outside a scope (inference, tests,
// the faithful official path) the functions are torch's: torch::randn / randint / dropout on the
// global generator.
//
// The scope is per thread (the forward runs on the calling thread; intra-op workers draw
// nothing).
#pragma once
#include <ATen/core/TensorBody.h>
#include <c10/core/TensorOptions.h>

#include <cstdint>
#include <vector>

namespace prix::torchutil {

class SampleRngScope {
 public:
  explicit SampleRngScope(std::vector<uint64_t> sample_keys);
  ~SampleRngScope();
  SampleRngScope(const SampleRngScope&) = delete;
  SampleRngScope& operator=(const SampleRngScope&) = delete;

 private:
  std::vector<uint64_t> saved_keys_;
  uint64_t saved_draws_;
  bool saved_active_;
};

// The key of one training sample (splitmix64 over the three values).
uint64_t sample_key(uint64_t seed, int64_t epoch, uint64_t sample_index);

bool sample_rng_active();

// Standard normal of `sizes`.
at::Tensor randn(at::IntArrayRef sizes, const c10::TensorOptions& options);
// Integers in [0, high) of `sizes`.
at::Tensor randint(int64_t high, at::IntArrayRef sizes, const c10::TensorOptions& options);
// Inverted dropout: zeroes each element with probability p and scales the rest by 1/(1-p), as
// torch::dropout; the identity when !train or p == 0.
at::Tensor dropout(const at::Tensor& x, double p, bool train);

}  // namespace prix::torchutil
