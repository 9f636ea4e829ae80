// Process-wide runtime setup: seeds and thread counts. Debian's LibTorch defaults to one
// intra-op thread, so every entry point calls set_threads explicitly (default = all cores).
#pragma once
#include <cstdint>

namespace prix {

// Seeds torch's CPU (and CUDA, if present) generators. Logged by callers.
void seed_everything(uint64_t seed);

// n <= 0 means all cores. Sets torch's intra-op pool and the BLAS pool to the same size.
// Returns the count in effect.
int set_threads(int n);

// Keeps freed memory in the process (glibc mallopt) so repeated same-size tensor allocations
// do not go back to the kernel each iteration. Call once at process start.
void tune_allocator();
int hardware_threads();

}  // namespace prix
