// SyncBN (torchutil/sync_batchnorm.h) against torch's BatchNorm2d on the whole batch: two
// "processes" (threads meeting in an in-memory sum) each normalise half of a batch; outputs,
// input gradients, the summed weight/bias gradients and the running statistics must equal one
// BatchNorm2d over the whole batch. Without a sum installed, batch_norm is the module's forward.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <condition_variable>
#include <mutex>
#include <thread>

#include "prix/torchutil/sync_batchnorm.h"

namespace {
using namespace prix::torchutil;

// Sum over two threads: each call blocks until the other thread makes its matching call.
struct TwoThreadSum {
  std::mutex m;
  std::condition_variable cv;
  int arrived = 0;
  int64_t generation = 0;
  torch::Tensor acc, result;
  void operator()(at::Tensor& t) {
    std::unique_lock<std::mutex> lk(m);
    const int64_t gen = generation;
    if (arrived == 0) acc = t.clone();
    else acc = acc + t;
    if (++arrived == 2) {
      result = acc;
      arrived = 0;
      ++generation;
      cv.notify_all();
    } else {
      cv.wait(lk, [&] { return generation != gen; });
    }
    t.copy_(result);
  }
};

torch::nn::BatchNorm2d make_bn() {
  torch::nn::BatchNorm2d bn(torch::nn::BatchNorm2dOptions(3));
  torch::NoGradGuard ng;
  bn->weight.copy_(torch::tensor({1.5, 0.5, -1.0}));
  bn->bias.copy_(torch::tensor({0.1, -0.2, 0.3}));
  return bn;
}

TEST(SyncBatchNorm, TwoHalfBatchesNormaliseAsTheWholeBatch) {
  torch::manual_seed(0);
  const auto x = torch::randn({8, 3, 5, 4}) * 3 + 2;
  const auto up = torch::randn({8, 3, 5, 4});  // upstream gradient

  auto ref = make_bn();
  auto xr = x.clone().requires_grad_(true);
  auto yr = ref(xr);
  (yr * up).sum().backward();

  auto sum = std::make_shared<TwoThreadSum>();
  BatchStatSumScope scope([sum](at::Tensor& t) { (*sum)(t); });
  ASSERT_TRUE(batch_stats_synchronised());
  torch::nn::BatchNorm2d halves[2] = {make_bn(), make_bn()};
  torch::Tensor xs[2], ys[2];
  auto run = [&](int r) {
    xs[r] = x.slice(0, 4 * r, 4 * r + 4).clone().requires_grad_(true);
    ys[r] = batch_norm(halves[r], xs[r]);
    (ys[r] * up.slice(0, 4 * r, 4 * r + 4)).sum().backward();
  };
  std::thread t1(run, 1);
  run(0);
  t1.join();

  EXPECT_TRUE(torch::allclose(torch::cat({ys[0], ys[1]}), yr, 1e-5, 1e-5));
  EXPECT_TRUE(torch::allclose(torch::cat({xs[0].grad(), xs[1].grad()}), xr.grad(), 1e-4, 1e-5));
  // Data parallel training sums (then averages) parameter gradients over ranks.
  EXPECT_TRUE(torch::allclose(halves[0]->weight.grad() + halves[1]->weight.grad(), ref->weight.grad(), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(halves[0]->bias.grad() + halves[1]->bias.grad(), ref->bias.grad(), 1e-4, 1e-5));
  for (auto& h : halves) {
    EXPECT_TRUE(torch::allclose(h->running_mean, ref->running_mean, 1e-5, 1e-6));
    EXPECT_TRUE(torch::allclose(h->running_var, ref->running_var, 1e-5, 1e-6));  // unbiased, N = 8·5·4
    EXPECT_EQ(h->num_batches_tracked.item<int64_t>(), 1);
  }
}

TEST(SyncBatchNorm, WithoutASumOrInEvalModeItIsTheModule) {
  ASSERT_FALSE(batch_stats_synchronised());
  torch::manual_seed(1);
  const auto x = torch::randn({2, 3, 4, 4});
  auto a = make_bn(), b = make_bn();
  EXPECT_TRUE(torch::equal(batch_norm(a, x), b(x)));
  EXPECT_TRUE(torch::equal(a->running_mean, b->running_mean));
  BatchStatSumScope scope([](at::Tensor&) { FAIL() << "eval mode must not synchronise"; });
  a->eval();
  b->eval();
  EXPECT_TRUE(torch::equal(batch_norm(a, x), b(x)));
}

}  // namespace
