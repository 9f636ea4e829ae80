#include "prix/torchutil/runtime.h"

#include <dlfcn.h>
#include <malloc.h>

#include <torch/torch.h>

#include <thread>

namespace prix {

void seed_everything(uint64_t seed) { torch::manual_seed(seed); }

int hardware_threads() {
  unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : (int)n;
}

// Debian's LibTorch calls the system BLAS (OpenBLAS, pthread build) for matrix products. That
// BLAS keeps its own pool of one thread per core, independent of torch's, and its idle workers
// spin on sched_yield for ~2^28 cycles after every call: with torch's threads and the data
// loader on the same 2 cores, perf showed 45% of a prix-tiny training step in sched_yield.
// Size the pool like torch's. Looked up at run time so another BLAS (or none) is fine.
static void set_blas_threads(int n) {
  using SetThreads = void (*)(int);
  if (auto fn = (SetThreads)::dlsym(RTLD_DEFAULT, "openblas_set_num_threads")) fn(n);
}

int set_threads(int n) {
  if (n <= 0) n = hardware_threads();
  torch::set_num_threads(n);
  set_blas_threads(n);
  return n;
}

void tune_allocator() {
  // glibc serves blocks above a (dynamic) threshold with mmap and returns them with munmap, and
  // trims the heap top on free: a training step allocates and frees the same activation buffers
  // every iteration, so each step paid page faults and zeroing for all of them (sys time was 40%
  // of the run). Keep freed memory in the process instead: the largest mmap threshold glibc
  // accepts (32 MiB on 64-bit) and no trimming below 1 GiB. Measured +35% training samples/s.
  ::mallopt(M_MMAP_THRESHOLD, 32 << 20);
  ::mallopt(M_TRIM_THRESHOLD, 1 << 30);
  ::mallopt(M_TOP_PAD, 64 << 20);
}

}  // namespace prix
