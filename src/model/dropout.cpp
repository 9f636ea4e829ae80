#include "prix/model/dropout.h"

#include "prix/torchutil/sample_rng.h"

namespace prix::model {

torch::Tensor DropoutImpl::forward(const torch::Tensor& x) { return torchutil::dropout(x, p, is_training()); }

}  // namespace prix::model
