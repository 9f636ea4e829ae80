#include "prix/torchutil/sample_rng.h"

#include "prix/core/hash.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/dropout.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randint.h>
#include <ATen/ops/randn.h>

#include <utility>

#include "prix/core/error.h"

namespace prix::torchutil {
namespace {

struct State {
  bool active = false;
  std::vector<uint64_t> keys;
  uint64_t draws = 0;
};
thread_local State g_state;


// Draws `sizes` sample by sample: slice b (leading rows [b·m, (b+1)·m)) from sample b's
// generator for this draw. `fill(shape, gen)` makes one slice on the CPU.
template <class Fill>
at::Tensor per_sample(at::IntArrayRef sizes, const c10::TensorOptions& options, const char* what, Fill fill) {
  State& s = g_state;
  const int64_t B = static_cast<int64_t>(s.keys.size());
  if (sizes.empty() || B == 0 || sizes[0] % B != 0)
    throw Error(std::string("per-sample random ") + what + ": leading dimension of [" +
                c10::str(sizes) + "] is not a multiple of the batch of " + std::to_string(B));
  const uint64_t draw = s.draws++;
  std::vector<int64_t> shape(sizes.begin(), sizes.end());
  shape[0] /= B;
  std::vector<at::Tensor> parts;
  parts.reserve(B);
  for (int64_t b = 0; b < B; ++b) {
    at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(splitmix64(s.keys[b] ^ splitmix64(draw)));
    parts.push_back(fill(at::IntArrayRef(shape), gen));
  }
  return at::cat(parts, 0).to(options.device());
}

}  // namespace

SampleRngScope::SampleRngScope(std::vector<uint64_t> sample_keys)
    : saved_keys_(std::move(g_state.keys)), saved_draws_(g_state.draws), saved_active_(g_state.active) {
  g_state.keys = std::move(sample_keys);
  g_state.draws = 0;
  g_state.active = true;
}

SampleRngScope::~SampleRngScope() {
  g_state.keys = std::move(saved_keys_);
  g_state.draws = saved_draws_;
  g_state.active = saved_active_;
}

uint64_t sample_key(uint64_t seed, int64_t epoch, uint64_t sample_index) {
  return splitmix64(splitmix64(splitmix64(seed) ^ static_cast<uint64_t>(epoch)) ^ sample_index);
}

bool sample_rng_active() { return g_state.active; }

at::Tensor randn(at::IntArrayRef sizes, const c10::TensorOptions& options) {
  if (!g_state.active) return at::randn(sizes, options);
  const auto cpu = c10::TensorOptions().dtype(options.dtype());
  return per_sample(sizes, options, "normal", [&](at::IntArrayRef shape, at::Generator& g) {
    return at::randn(shape, g, cpu);
  });
}

at::Tensor randint(int64_t high, at::IntArrayRef sizes, const c10::TensorOptions& options) {
  if (!g_state.active) return at::randint(high, sizes, options);
  const auto cpu = c10::TensorOptions().dtype(options.dtype());
  return per_sample(sizes, options, "integers", [&](at::IntArrayRef shape, at::Generator& g) {
    return at::randint(high, shape, g, cpu);
  });
}

at::Tensor dropout(const at::Tensor& x, double p, bool train) {
  if (!train || p == 0.0) return x;
  if (!g_state.active) return at::dropout(x, p, train);
  if (p >= 1.0) return x * 0;
  const auto cpu = c10::TensorOptions().dtype(at::kFloat);
  const auto keep = per_sample(x.sizes(), x.options(), "dropout mask", [&](at::IntArrayRef shape, at::Generator& g) {
    return at::rand(shape, g, cpu) < (1.0 - p);
  });
  return x * (keep.to(x.scalar_type()) * (1.0 / (1.0 - p)));
}

}  // namespace prix::torchutil
