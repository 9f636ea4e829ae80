// Synchronised batch normalisation (as torch.nn.SyncBatchNorm): in training, the statistics of a
// BatchNorm2d are taken over the batch of every process together, so that P processes x batch
// B/P normalise (and update running_mean / running_var) exactly as one process x batch B.
//
// The trainer installs the cross-process sum once (set_batch_stat_sum); without one — a single
// process, inference, or a recipe with sync_batchnorm off — batch_norm() is the module's own
// forward (torch's kernel, the official behaviour). The sum is differentiable: its backward sums
// the gradients over the processes, which is what the chain rule through statistics shared by
// every process needs.
#pragma once
#include <torch/nn/modules/batchnorm.h>

#include <functional>

namespace prix::torchutil {

// In-place sum over the processes of a CPU float tensor (every process calls it in the same
// order with the same shape).
using BatchStatSum = std::function<void(at::Tensor&)>;
// Installs (or, with an empty function, removes) the cross-process sum.
void set_batch_stat_sum(BatchStatSum sum);
bool batch_stats_synchronised();

// bn(x) for [N,C,H,W] x, with statistics over every process's batch when a sum is installed and
// bn is in training mode (two passes: the mean, then the centred second moment, in float32).
at::Tensor batch_norm(torch::nn::BatchNorm2d& bn, const at::Tensor& x);

// RAII: installs the sum for a scope (the trainer's run), removes it on exit.
class BatchStatSumScope {
 public:
  explicit BatchStatSumScope(BatchStatSum sum) { set_batch_stat_sum(std::move(sum)); }
  ~BatchStatSumScope() { set_batch_stat_sum({}); }
  BatchStatSumScope(const BatchStatSumScope&) = delete;
  BatchStatSumScope& operator=(const BatchStatSumScope&) = delete;
};

}  // namespace prix::torchutil
