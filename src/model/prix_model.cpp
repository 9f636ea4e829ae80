#include "prix/model/prix_model.h"

#include <torch/nn/functional/upsampling.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/modules/upsampling.h>
#include <torch/torch.h>

#include <cmath>

#include "prix/core/error.h"

namespace prix::model {

namespace F = torch::nn::functional;
using torch::indexing::Slice;

AgentHeadImpl::AgentHeadImpl(int64_t d, int64_t hidden, int64_t) {
  _mlp_states = register_module("_mlp_states", torch::nn::Sequential(torch::nn::Linear(d, hidden), torch::nn::ReLU(),
                                                                     torch::nn::Linear(hidden, 5)));
  _mlp_label = register_module("_mlp_label", torch::nn::Sequential(torch::nn::Linear(d, 1)));
}

std::pair<torch::Tensor, torch::Tensor> AgentHeadImpl::forward(const torch::Tensor& q) {
  auto s = _mlp_states->forward(q);
  auto xy = torch::tanh(s.index({"...", Slice(0, 2)})) * 32.0;
  auto h = torch::tanh(s.index({"...", Slice(2, 3)})) * M_PI;
  auto states = torch::cat({xy, h, s.index({"...", Slice(3, 5)})}, -1);
  return {states, _mlp_label->forward(q).squeeze(-1)};
}

PrixModelImpl::PrixModelImpl(const ModelConfig& c) : DrivingModelImpl(c) {
  if (c.architecture != "prix")
    throw ConfigError("model config " + c.name, "architecture",
                      "PrixModel is architecture prix, not " + c.architecture + " (create_model builds either)");
  const int64_t E = c.d_model, slots = c.num_tokens() + 1;
  _backbone = register_module("_backbone", Backbone(c));
  _keyval_embedding = register_module("_keyval_embedding", torch::nn::Embedding(slots, E));
  _query_embedding = register_module("_query_embedding", torch::nn::Embedding(1 + c.num_agents, E));
  _bev_downscale = register_module("_bev_downscale", torch::nn::Conv2d(torch::nn::Conv2dOptions(c.c5_channels(), E, 1)));
  _status_encoding = register_module("_status_encoding", torch::nn::Linear(c.status_dim, E));
  _bev_semantic_head = register_module(
      "_bev_semantic_head",
      torch::nn::Sequential(torch::nn::Conv2d(torch::nn::Conv2dOptions(c.fpn_dim, c.fpn_dim, 3).padding(1)),
                            torch::nn::ReLU(), torch::nn::Conv2d(torch::nn::Conv2dOptions(c.fpn_dim, c.bev_classes, 1)),
                            torch::nn::Upsample(torch::nn::UpsampleOptions()
                                                    .size(std::vector<int64_t>{c.bev_h, c.bev_w})
                                                    .mode(torch::kBilinear)
                                                    .align_corners(false))));
  _tf_decoder = register_module("_tf_decoder", TransformerDecoder(c.tf_layers, E, c.tf_heads, c.tf_ffn));
  _agent_head = register_module("_agent_head", AgentHead(E, c.agent_mlp_hidden, c.num_agents));
  _trajectory_head = register_module("_trajectory_head", make_planner_head(c.planner, c));
  bev_proj = register_module("bev_proj", torch::nn::Sequential(torch::nn::Linear(E + c.fpn_dim, E), torch::nn::ReLU(),
                                                               torch::nn::LayerNorm(torch::nn::LayerNormOptions({E}))));
}

void PrixModelImpl::fold_status_scale() { fold_status_scale_into(_status_encoding->weight); }

void PrixModelImpl::fold_batchnorm() { _backbone->encoder->fold_batchnorm(); }

PrixModelImpl::Encoded PrixModelImpl::encode(const torch::Tensor& camera, const torch::Tensor& status) {
  check_status(status);
  TORCH_CHECK(camera.size(0) == status.size(0), "camera_feature and status_feature batch sizes differ: ",
              camera.size(0), " vs ", status.size(0));
  const int64_t B = status.size(0);
  Encoded e;
  auto bb = _backbone(camera);
  e.p3 = bb.p3;
  e.c5 = bb.c5;
  const int64_t h5 = bb.c5.size(2), w5 = bb.c5.size(3);
  auto tokens = _bev_downscale(bb.c5).flatten(2).permute({0, 2, 1});  // [B,h5*w5,E]
  auto st = _status_encoding(scaled_status(status));
  e.keyval = torch::cat({tokens, st.unsqueeze(1)}, 1) + _keyval_embedding->weight.unsqueeze(0);
  // Fold the visual tokens (index embedding included) back to a map, upsample to P3, fuse.
  auto folded = e.keyval.index({Slice(), Slice(0, -1)}).permute({0, 2, 1}).contiguous().view({B, -1, h5, w5});
  folded = F::interpolate(folded, F::InterpolateFuncOptions()
                                      .size(std::vector<int64_t>{bb.p3.size(2), bb.p3.size(3)})
                                      .mode(torch::kBilinear)
                                      .align_corners(false));
  auto g = torch::cat({folded, bb.p3}, 1).flatten(2).permute({0, 2, 1});
  g = bev_proj->forward(g);
  e.grid = g.permute({0, 2, 1}).contiguous().view({B, -1, bb.p3.size(2), bb.p3.size(3)});
  auto q = _query_embedding->weight.unsqueeze(0).repeat({B, 1, 1});
  auto qo = _tf_decoder(q, e.keyval);
  e.traj_query = qo.index({Slice(), Slice(0, 1)});
  e.agents_query = qo.index({Slice(), Slice(1, torch::indexing::None)});
  return e;
}

PrixOutputs PrixModelImpl::forward(const torch::Tensor& camera, const torch::Tensor& status, const ForwardOptions& opt) {
  PrixOutputs out;
  auto e = encode(camera, status);
  HeadOutput h = _trajectory_head->plan(HeadInputs{e.grid, e.agents_query, e.traj_query}, opt);
  out.trajectory = h.trajectory;
  out.trajectory_modes = h.modes;
  out.trajectory_scores = h.scores;
  if (is_training()) {
    out.layer_trajectories = h.layer_trajectories;
    out.layer_scores = h.layer_scores;
  }
  if (opt.aux_heads || is_training()) {
    std::tie(out.agent_states, out.agent_labels) = _agent_head(e.agents_query);
    out.bev_semantic_map = _bev_semantic_head->forward(e.p3);
  }
  return out;
}

}  // namespace prix::model
