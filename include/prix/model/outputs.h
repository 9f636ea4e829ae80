// What PrixModel::forward returns and what the losses consume. Shapes for the main preset
// (B = batch, K = 20 anchors/modes, T = 8 poses, A = 30 agent slots, BEV 7 x 128 x 256).
#pragma once
#include <torch/types.h>

#include <vector>

#include "prix/data/targets.h"

namespace prix::model {

struct PrixOutputs {
  torch::Tensor trajectory;         // [B,T,3] x, y (m), heading (rad), ego frame at t=0
  torch::Tensor trajectory_modes;   // [B,K,T,3] last decoder layer of the last step, all modes
  torch::Tensor trajectory_scores;  // [B,K] logits of those modes
  torch::Tensor agent_states;       // [B,A,5] x, y, heading, length, width
  torch::Tensor agent_labels;       // [B,A] logits ("is a vehicle")
  torch::Tensor bev_semantic_map;   // [B,C,Hb,Wb] logits
  // Training mode only: one entry per diffusion decoder layer (2 in the official head):
  // regressions [B,K,T,3] and classification logits [B,K]. Heads without modes (MLP, LSTM)
  // put one layer with K = 1 here.
  std::vector<torch::Tensor> layer_trajectories;
  std::vector<torch::Tensor> layer_scores;
};

// The training targets (built by the data loader, hence defined in data/targets.h).
using PrixTargets = data::Targets;

}  // namespace prix::model
