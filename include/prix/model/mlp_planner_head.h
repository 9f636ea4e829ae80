// `planner: mlp` (PRIX-mlp; the paper gives its size and score only, the design is ours,
// docs/planner-heads.md): [ego query | mean-pooled G] -> Linear 2E->1024, ReLU, Linear 1024->3T,
// one trajectory [B,1,T,3].
#pragma once
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include "prix/model/planner_head.h"

namespace prix::model {

class MlpPlannerHeadImpl : public SingleModePlannerHead {
 public:
  explicit MlpPlannerHeadImpl(const ModelConfig& cfg);
  HeadOutput plan(const HeadInputs& in, const HeadOptions& opt) override;
  torch::nn::Sequential mlp{nullptr};
  int64_t T;
};
TORCH_MODULE(MlpPlannerHead);

}  // namespace prix::model
