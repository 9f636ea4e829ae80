// Alternative planner heads (PRIX-mlp, PRIX-t, PRIX-ls). The paper gives only their sizes
// (33M, 35M, 34M) and scores; no code was released. Our designs (docs/planner-heads.md) all read
// the trajectory (ego) query and the planner grid G, and predict one trajectory [B,1,T,3]:
//  * mlp:         [ego query | mean-pooled G] -> Linear 2E->1024, ReLU, Linear 1024->3T
//  * transformer: T learned pose queries decode (2 post-norm layers) against
//                 [ego query, agent queries, G pooled to 16x16 + learned position]; Linear E->3
//  * lstm:        context = Linear([ego query | mean-pooled G]); 2-layer LSTM over T steps with
//                 input context + step embedding; Linear E->3 per step
// In each, heading = pi * tanh(raw) as in the diffusion head.
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/rnn.h>
#include <torch/nn/pimpl.h>

#include "prix/model/config.h"
#include "prix/model/layers.h"
#include "prix/model/trajectory_head.h"

namespace prix::model {

class MlpPlannerHeadImpl : public torch::nn::Module {
 public:
  explicit MlpPlannerHeadImpl(const ModelConfig& cfg);
  HeadOutput forward(const HeadInputs& in);
  torch::nn::Sequential mlp{nullptr};
  int64_t T;
};
TORCH_MODULE(MlpPlannerHead);

class TransformerPlannerHeadImpl : public torch::nn::Module {
 public:
  explicit TransformerPlannerHeadImpl(const ModelConfig& cfg);
  HeadOutput forward(const HeadInputs& in);
  torch::nn::Embedding pose_queries{nullptr}, grid_pos{nullptr};
  TransformerDecoder decoder{nullptr};
  torch::nn::Linear out{nullptr};
  int64_t T, pooled = 16;
};
TORCH_MODULE(TransformerPlannerHead);

class LstmPlannerHeadImpl : public torch::nn::Module {
 public:
  explicit LstmPlannerHeadImpl(const ModelConfig& cfg);
  HeadOutput forward(const HeadInputs& in);
  torch::nn::Linear context{nullptr}, out{nullptr};
  torch::nn::Embedding step_embedding{nullptr};
  torch::nn::LSTM lstm{nullptr};
  int64_t T;
};
TORCH_MODULE(LstmPlannerHead);

}  // namespace prix::model
