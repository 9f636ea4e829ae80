// Process runtime setup: thread pools sized together, allocator keeping freed memory.
#include <gtest/gtest.h>
#include <dlfcn.h>
#include <malloc.h>
#include <torch/torch.h>

#include <cstdlib>

#include "prix/torchutil/runtime.h"

TEST(Runtime, SetThreadsSizesTorchAndBlasPools) {
  using GetThreads = int (*)();
  auto blas_threads = (GetThreads)::dlsym(RTLD_DEFAULT, "openblas_get_num_threads");
  for (int n : {1, 2}) {
    EXPECT_EQ(prix::set_threads(n), n);
    EXPECT_EQ(torch::get_num_threads(), n);
    if (blas_threads) {
      EXPECT_EQ(blas_threads(), n) << "OpenBLAS pool not resized";
    }
  }
  EXPECT_EQ(prix::set_threads(0), prix::hardware_threads());
}

TEST(Runtime, TunedAllocatorServesLargeBlocksFromTheHeap) {
  // glibc's default serves a 16 MiB block with mmap (a fresh mapping per allocation, page
  // faults on every reuse); after tune_allocator it comes from the heap, so the count of
  // mmapped blocks does not grow.
  prix::tune_allocator();
  const size_t before = mallinfo2().hblks;
  void* p = std::malloc(16u << 20);
  ASSERT_NE(p, nullptr);
  const size_t during = mallinfo2().hblks;
  std::free(p);
  EXPECT_EQ(during, before);
}
