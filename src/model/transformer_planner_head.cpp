#include "prix/model/transformer_planner_head.h"

#include <torch/torch.h>

namespace prix::model {

TransformerPlannerHeadImpl::TransformerPlannerHeadImpl(const ModelConfig& c) : T(c.num_poses) {
  pose_queries = register_module("pose_queries", torch::nn::Embedding(c.num_poses, c.d_model));
  grid_pos = register_module("grid_pos", torch::nn::Embedding(pooled * pooled, c.d_model));
  decoder = register_module("decoder", TransformerDecoder(2, c.d_model, c.tf_heads, c.tf_ffn));
  out = register_module("out", torch::nn::Linear(c.d_model, 3));
}

HeadOutput TransformerPlannerHeadImpl::plan(const HeadInputs& in, const HeadOptions&) {
  const int64_t B = in.grid.size(0);
  auto g = torch::adaptive_avg_pool2d(in.grid, {pooled, pooled}).flatten(2).transpose(1, 2) + grid_pos->weight.unsqueeze(0);
  auto memory = torch::cat({in.ego_query, in.agents_query, g}, 1);
  auto q = pose_queries->weight.unsqueeze(0).expand({B, T, -1});
  return single_mode(finish_poses(out(decoder(q, memory))));
}

}  // namespace prix::model
