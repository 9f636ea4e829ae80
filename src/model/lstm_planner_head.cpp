#include "prix/model/lstm_planner_head.h"

#include <torch/torch.h>

namespace prix::model {

LstmPlannerHeadImpl::LstmPlannerHeadImpl(const ModelConfig& c) : T(c.num_poses) {
  context = register_module("context", torch::nn::Linear(2 * c.d_model, c.d_model));
  step_embedding = register_module("step_embedding", torch::nn::Embedding(c.num_poses, c.d_model));
  lstm = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(c.d_model, c.d_model).num_layers(2).batch_first(true)));
  out = register_module("out", torch::nn::Linear(c.d_model, 3));
}

HeadOutput LstmPlannerHeadImpl::plan(const HeadInputs& in, const HeadOptions&) {
  const int64_t B = in.grid.size(0);
  auto ctx = context(context_vector(in)).unsqueeze(1);                      // [B,1,E]
  auto seq = ctx + step_embedding->weight.unsqueeze(0).expand({B, T, -1});  // [B,T,E]
  auto h = std::get<0>(lstm->forward(seq));
  return single_mode(finish_poses(out(h)));
}

}  // namespace prix::model
