// `planner: transformer` (PRIX-t; design ours, docs/planner-heads.md): T learned pose queries
// decode (2 post-norm layers) against [ego query, agent queries, G pooled to 16x16 + learned
// position]; Linear E->3 per pose, one trajectory [B,1,T,3].
#pragma once
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "prix/model/layers.h"
#include "prix/model/planner_head.h"

namespace prix::model {

class TransformerPlannerHeadImpl : public SingleModePlannerHead {
 public:
  explicit TransformerPlannerHeadImpl(const ModelConfig& cfg);
  HeadOutput plan(const HeadInputs& in, const HeadOptions& opt) override;
  torch::nn::Embedding pose_queries{nullptr}, grid_pos{nullptr};
  TransformerDecoder decoder{nullptr};
  torch::nn::Linear out{nullptr};
  int64_t T, pooled = 16;
};
TORCH_MODULE(TransformerPlannerHead);

}  // namespace prix::model
