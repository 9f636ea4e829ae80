#include "prix/torchutil/runtime.h"

#include <torch/torch.h>

#include <thread>

namespace prix {

void seed_everything(uint64_t seed) { torch::manual_seed(seed); }

int hardware_threads() {
  unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : (int)n;
}

int set_threads(int n) {
  if (n <= 0) n = hardware_threads();
  torch::set_num_threads(n);
  return n;
}

}  // namespace prix
