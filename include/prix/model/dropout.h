// Dropout whose masks come from torchutil::dropout: torch's own dropout on the global generator,
// except inside the trainer's per-sample random scope (torchutil/sample_rng.h), where each
// sample's mask is drawn from that sample's stream so the mask does not depend on the process
// count. No parameters or buffers: state-dict names and counts are those of nn.Dropout.
#pragma once
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

namespace prix::model {

class DropoutImpl : public torch::nn::Cloneable<DropoutImpl> {
 public:
  explicit DropoutImpl(double p = 0.5) : p(p) {}
  void reset() override {}
  torch::Tensor forward(const torch::Tensor& x);
  double p;
};
TORCH_MODULE(Dropout);

}  // namespace prix::model
