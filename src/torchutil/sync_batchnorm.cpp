#include "prix/torchutil/sync_batchnorm.h"

#include <torch/autograd.h>
#include <torch/nn/functional/batchnorm.h>

#include <memory>
#include <mutex>

namespace prix::torchutil {
namespace {

std::shared_ptr<BatchStatSum> g_sum;  // read at every forward and backward of a synced BN
std::mutex g_mutex;

std::shared_ptr<BatchStatSum> current_sum() {
  std::lock_guard<std::mutex> lock(g_mutex);
  return g_sum;
}

// y = Σ_processes x; dL/dx = Σ_processes dL/dy (each process's loss depends on every x through y).
struct ProcessSum : torch::autograd::Function<ProcessSum> {
  static at::Tensor forward(torch::autograd::AutogradContext*, const at::Tensor& x) {
    auto y = x.detach().to(at::kCPU).clone();
    (*current_sum())(y);
    return y.to(x.device());
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext*,
                                                 torch::autograd::variable_list g) {
    auto y = g[0].detach().to(at::kCPU).contiguous().clone();
    (*current_sum())(y);
    return {y.to(g[0].device())};
  }
};

}  // namespace

void set_batch_stat_sum(BatchStatSum sum) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_sum = sum ? std::make_shared<BatchStatSum>(std::move(sum)) : nullptr;
}

bool batch_stats_synchronised() { return current_sum() != nullptr; }

at::Tensor batch_norm(torch::nn::BatchNorm2d& bn, const at::Tensor& x) {
  if (!bn->is_training() || !batch_stats_synchronised()) return bn->forward(x);
  TORCH_CHECK(x.dim() == 4, "batch_norm: expects [N,C,H,W], got ", x.sizes());
  const auto& o = bn->options;
  const auto xf = x.to(at::kFloat);
  const int64_t C = xf.size(1);
  const double n_local = static_cast<double>(xf.numel() / C);
  // Count and sum together, then the centred second moment: as accurate as one process's
  // two-pass variance, two small collectives per layer.
  auto s1 = ProcessSum::apply(at::cat({xf.sum({0, 2, 3}), at::full({1}, n_local, xf.options())}));
  const auto n = s1.index({C}).detach();
  const auto mean = s1.slice(0, 0, C) / n;
  const auto centred = xf - mean.view({1, C, 1, 1});
  const auto var = ProcessSum::apply(centred.pow(2).sum({0, 2, 3})) / n;  // biased, for normalising
  auto y = centred * at::rsqrt(var + o.eps()).view({1, C, 1, 1});
  if (o.affine()) y = y * bn->weight.view({1, C, 1, 1}) + bn->bias.view({1, C, 1, 1});
  if (o.track_running_stats()) {
    torch::NoGradGuard ng;
    const double m = o.momentum().value_or(0.1);
    const double total = n.item<double>();
    bn->running_mean.mul_(1 - m).add_(mean.detach(), m);
    bn->running_var.mul_(1 - m).add_(var.detach() * (total / std::max(total - 1, 1.0)), m);
    bn->num_batches_tracked.add_(1);
  }
  return y.to(x.scalar_type());
}

}  // namespace prix::torchutil
