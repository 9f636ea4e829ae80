// `planner: lstm` (PRIX-ls; design ours, docs/planner-heads.md): context = Linear([ego query |
// mean-pooled G]); a 2-layer LSTM over T steps with input context + step embedding; Linear E->3
// per step, one trajectory [B,1,T,3].
#pragma once
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/rnn.h>
#include <torch/nn/pimpl.h>

#include "prix/model/planner_head.h"

namespace prix::model {

class LstmPlannerHeadImpl : public SingleModePlannerHead {
 public:
  explicit LstmPlannerHeadImpl(const ModelConfig& cfg);
  HeadOutput plan(const HeadInputs& in, const HeadOptions& opt) override;
  torch::nn::Linear context{nullptr}, out{nullptr};
  torch::nn::Embedding step_embedding{nullptr};
  torch::nn::LSTM lstm{nullptr};
  int64_t T;
};
TORCH_MODULE(LstmPlannerHead);

}  // namespace prix::model
