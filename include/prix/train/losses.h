// PRIX training losses, exactly as spec/prix-model.md §6 (the official code's definitions):
//
//   total = w_traj·L_traj + w_cls·L_agent_cls + w_box·L_agent_box + w_bev·L_bev   (12, 10, 1, 14)
//   L_traj = Σ_layers (10·focal(scores_l, onehot(m*)) + 8·L1(modes_l[m*], gt))
//
// m* = argmin over the K anchors of the mean over the T waypoints of ‖gt_xy − anchor_xy‖₂ (depends
// only on GT and the frozen anchors). Focal: sigmoid focal, γ 2, α 0.25, mean over B×K. L1: mean
// over B×T×3, heading included (no angle wrap). Agent loss: per sample Hungarian matching of the
// A predictions to the A GT slots on cost 10·BCE(logit_j, valid_i) + 1·valid_i·|xy_j − xy_i|₁
// (no gradient through the cost); L_agent_box = Σ_matched valid_i·Σ_5 |box_j − box_i| / max(1,
// #valid GT in the batch); L_agent_cls = BCE-with-logits mean over all matched pairs (B×A).
// L_bev = cross-entropy mean over B×H×W pixels.
#pragma once
#include <torch/types.h>

#include <string>
#include <utility>
#include <vector>

#include "prix/model/outputs.h"

namespace prix::train {

struct LossConfig {
  // Weights of the total (spec §6). agent_class/agent_box also weight the matching cost, as in
  // the official code (one config field drives both).
  double trajectory_weight = 12.0;
  double agent_class_weight = 10.0;
  double agent_box_weight = 1.0;
  double bev_semantic_weight = 14.0;
  // Inside L_traj (LossComputer).
  double trajectory_cls_weight = 10.0;
  double trajectory_reg_weight = 8.0;
  double focal_gamma = 2.0;
  double focal_alpha = 0.25;
  // Classification target (ours; 0 = official): the one-hot of the anchor nearest to the expert.
  // With s > 0 metres, anchor k's target is exp(-(d_k - d_min) / s), d_k its mean waypoint
  // distance to the expert: near misses are less wrong than far ones (Hydra-MDP's imitation
  // target, here inside the focal loss). The regression still trains the nearest anchor's mode.
  double trajectory_cls_soft_m = 0.0;
};

// Every term as a 0-dim tensor; the weighted ones carry gradients. Unavailable terms (an output
// the model does not produce, e.g. no agent head) are 0 and absent from named().
struct LossTerms {
  torch::Tensor total;         // the weighted sum that is back-propagated
  torch::Tensor trajectory;    // L_traj (before ×12)
  torch::Tensor agent_class;   // L_agent_cls (before ×10)
  torch::Tensor agent_box;     // L_agent_box (before ×1)
  torch::Tensor bev_semantic;  // L_bev (before ×14)
  // Per decoder layer l: raw focal loss and raw L1 (before ×10 and ×8).
  std::vector<torch::Tensor> trajectory_cls_layers, trajectory_reg_layers;
  bool has_agent = false, has_bev = false;
  // "loss", "trajectory", "trajectory_cls_<l>", "trajectory_reg_<l>", "agent_class",
  // "agent_box", "bev_semantic" — stable order, for logs and CSV columns.
  std::vector<std::pair<std::string, torch::Tensor>> named() const;
};

// Sigmoid focal loss, mean over all elements. logits and targets (0/1 float) of equal shape.
torch::Tensor sigmoid_focal_loss(const torch::Tensor& logits, const torch::Tensor& targets, double gamma,
                                 double alpha);

// gt [B,T,>=2] (metres), anchors [K,T,2] -> [B] int64, the nearest anchor (mean waypoint L2).
torch::Tensor nearest_anchor_mode(const torch::Tensor& gt, const torch::Tensor& anchors);
// gt [B,T,>=2], anchors [K,T,2] -> [B,K] mean waypoint distance of each anchor to the expert.
torch::Tensor anchor_distances(const torch::Tensor& gt, const torch::Tensor& anchors);
// [B,K] distances -> [B,K] targets exp(-(d - min_k d) / soft_m); soft_m > 0.
torch::Tensor soft_mode_targets(const torch::Tensor& distances, double soft_m);

struct TrajectoryLoss {
  torch::Tensor total;                   // Σ_l (cls_w·focal_l + reg_w·L1_l)
  std::vector<torch::Tensor> cls, reg;  // raw per layer
  torch::Tensor target_mode;             // [B] int64
};
// layer_modes[l] [B,K,T,3], layer_scores[l] [B,K] (an undefined score tensor skips the focal
// term, for heads without modes). gt [B,T,3]. anchors [K,T,2]; may be undefined when K == 1.
TrajectoryLoss trajectory_loss(const std::vector<torch::Tensor>& layer_modes,
                               const std::vector<torch::Tensor>& layer_scores, const torch::Tensor& gt,
                               const torch::Tensor& anchors, const LossConfig& cfg);

struct AgentLoss {
  torch::Tensor cls, box;          // raw L_agent_cls, L_agent_box
  std::vector<std::vector<int>> matched_gt;  // [B][A_pred]: GT slot of each prediction (-1: none)
};
// pred_states [B,Ap,5], pred_logits [B,Ap], gt_states [B,Ag,5], gt_valid [B,Ag] (bool or 0/1).
// box_normalizer > 0 replaces max(1, #valid GT in the batch) as L_agent_box's divisor (data
// parallel training passes the mean count over ranks, so that the ranks' losses add up to one
// process's).
AgentLoss agent_loss(const torch::Tensor& pred_states, const torch::Tensor& pred_logits,
                     const torch::Tensor& gt_states, const torch::Tensor& gt_valid, const LossConfig& cfg,
                     double box_normalizer = 0);

// logits [B,C,H,W], labels [B,H,W] int64.
torch::Tensor bev_semantic_loss(const torch::Tensor& logits, const torch::Tensor& labels);

// All terms from model outputs. Uses out.layer_trajectories/layer_scores when present; a model
// without them (e.g. the ego-status MLP) gets L1 on out.trajectory only. Agent and BEV terms are
// skipped when the model does not produce agent_states / bev_semantic_map.
LossTerms compute_losses(const model::PrixOutputs& out, const model::PrixTargets& tgt,
                         const torch::Tensor& anchors, const LossConfig& cfg, double agent_box_normalizer = 0);

}  // namespace prix::train
