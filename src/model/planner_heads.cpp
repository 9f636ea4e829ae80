#include "prix/model/planner_heads.h"

#include <torch/nn/modules/activation.h>
#include <torch/torch.h>

#include <cmath>

namespace prix::model {

using torch::indexing::Slice;

namespace {
torch::Tensor finish_poses(const torch::Tensor& raw) {  // [...,3]: heading = pi tanh
  return torch::cat({raw.index({"...", Slice(0, 2)}), torch::tanh(raw.index({"...", Slice(2, 3)})) * M_PI}, -1);
}
HeadOutput single_mode(const torch::Tensor& traj) {  // traj [B,T,3]
  HeadOutput o;
  o.trajectory = traj;
  o.modes = traj.unsqueeze(1);
  o.scores = torch::zeros({traj.size(0), 1}, traj.options());
  o.layer_trajectories = {o.modes};
  o.layer_scores = {o.scores};
  return o;
}
torch::Tensor context_vector(const HeadInputs& in) {  // [B, 2E]
  return torch::cat({in.ego_query.squeeze(1), in.grid.mean({2, 3})}, -1);
}
}  // namespace

MlpPlannerHeadImpl::MlpPlannerHeadImpl(const ModelConfig& c) : T(c.num_poses) {
  mlp = register_module("mlp", torch::nn::Sequential(torch::nn::Linear(2 * c.d_model, 1024), torch::nn::ReLU(),
                                                     torch::nn::Linear(1024, 3 * c.num_poses)));
}
HeadOutput MlpPlannerHeadImpl::forward(const HeadInputs& in) {
  auto raw = mlp->forward(context_vector(in)).view({-1, T, 3});
  return single_mode(finish_poses(raw));
}

TransformerPlannerHeadImpl::TransformerPlannerHeadImpl(const ModelConfig& c) : T(c.num_poses) {
  pose_queries = register_module("pose_queries", torch::nn::Embedding(c.num_poses, c.d_model));
  grid_pos = register_module("grid_pos", torch::nn::Embedding(pooled * pooled, c.d_model));
  decoder = register_module("decoder", TransformerDecoder(2, c.d_model, c.tf_heads, c.tf_ffn));
  out = register_module("out", torch::nn::Linear(c.d_model, 3));
}
HeadOutput TransformerPlannerHeadImpl::forward(const HeadInputs& in) {
  const int64_t B = in.grid.size(0);
  auto g = torch::adaptive_avg_pool2d(in.grid, {pooled, pooled}).flatten(2).transpose(1, 2) + grid_pos->weight.unsqueeze(0);
  auto memory = torch::cat({in.ego_query, in.agents_query, g}, 1);
  auto q = pose_queries->weight.unsqueeze(0).expand({B, T, -1});
  return single_mode(finish_poses(out(decoder(q, memory))));
}

LstmPlannerHeadImpl::LstmPlannerHeadImpl(const ModelConfig& c) : T(c.num_poses) {
  context = register_module("context", torch::nn::Linear(2 * c.d_model, c.d_model));
  step_embedding = register_module("step_embedding", torch::nn::Embedding(c.num_poses, c.d_model));
  lstm = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(c.d_model, c.d_model).num_layers(2).batch_first(true)));
  out = register_module("out", torch::nn::Linear(c.d_model, 3));
}
HeadOutput LstmPlannerHeadImpl::forward(const HeadInputs& in) {
  const int64_t B = in.grid.size(0);
  auto ctx = context(context_vector(in)).unsqueeze(1);                 // [B,1,E]
  auto seq = ctx + step_embedding->weight.unsqueeze(0).expand({B, T, -1});  // [B,T,E]
  auto h = std::get<0>(lstm->forward(seq));
  return single_mode(finish_poses(out(h)));
}

}  // namespace prix::model
