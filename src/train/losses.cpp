#include "prix/train/losses.h"

#include <torch/torch.h>

#include "prix/torchutil/autocast.h"
#include "prix/train/hungarian.h"

namespace prix::train {
namespace F = torch::nn::functional;

std::vector<std::pair<std::string, torch::Tensor>> LossTerms::named() const {
  std::vector<std::pair<std::string, torch::Tensor>> v;
  v.emplace_back("loss", total);
  v.emplace_back("trajectory", trajectory);
  for (size_t l = 0; l < trajectory_cls_layers.size(); ++l)
    if (trajectory_cls_layers[l].defined()) v.emplace_back("trajectory_cls_" + std::to_string(l), trajectory_cls_layers[l]);
  for (size_t l = 0; l < trajectory_reg_layers.size(); ++l)
    v.emplace_back("trajectory_reg_" + std::to_string(l), trajectory_reg_layers[l]);
  if (has_agent) {
    v.emplace_back("agent_class", agent_class);
    v.emplace_back("agent_box", agent_box);
  }
  if (has_bev) v.emplace_back("bev_semantic", bev_semantic);
  return v;
}

torch::Tensor sigmoid_focal_loss(const torch::Tensor& logits, const torch::Tensor& targets, double gamma,
                                 double alpha) {
  TORCH_CHECK(logits.sizes() == targets.sizes(), "sigmoid_focal_loss: logits ", logits.sizes(), " vs targets ",
              targets.sizes());
  const auto t = targets.to(logits.dtype());
  const auto p = torch::sigmoid(logits);
  const auto one_minus_pt = (1 - p) * t + p * (1 - t);
  const auto weight = (alpha * t + (1 - alpha) * (1 - t)) * one_minus_pt.pow(gamma);
  const auto ce = F::binary_cross_entropy_with_logits(logits, t, F::BinaryCrossEntropyWithLogitsFuncOptions().reduction(torch::kNone));
  return (ce * weight).mean();
}

torch::Tensor anchor_distances(const torch::Tensor& gt, const torch::Tensor& anchors) {
  TORCH_CHECK(gt.dim() == 3 && gt.size(2) >= 2, "anchor_distances: gt must be [B,T,>=2], got ", gt.sizes());
  TORCH_CHECK(anchors.dim() == 3 && anchors.size(2) == 2 && anchors.size(1) == gt.size(1),
              "anchor_distances: anchors must be [K,", gt.size(1), ",2], got ", anchors.sizes());
  const auto xy = gt.slice(2, 0, 2).unsqueeze(1);  // [B,1,T,2]
  return (xy - anchors.to(gt.device(), gt.scalar_type()).unsqueeze(0)).norm(2, -1).mean(-1);  // [B,K]
}

torch::Tensor nearest_anchor_mode(const torch::Tensor& gt, const torch::Tensor& anchors) {
  return anchor_distances(gt, anchors).argmin(1);
}

torch::Tensor soft_mode_targets(const torch::Tensor& distances, double soft_m) {
  TORCH_CHECK(soft_m > 0, "soft_mode_targets: soft_m must be > 0, got ", soft_m);
  TORCH_CHECK(distances.dim() == 2, "soft_mode_targets: distances must be [B,K], got ", distances.sizes());
  const auto dmin = std::get<0>(distances.min(1, /*keepdim=*/true));
  return (-(distances - dmin) / soft_m).exp();
}

TrajectoryLoss trajectory_loss(const std::vector<torch::Tensor>& layer_modes,
                               const std::vector<torch::Tensor>& layer_scores, const torch::Tensor& gt,
                               const torch::Tensor& anchors, const LossConfig& cfg) {
  TORCH_CHECK(!layer_modes.empty(), "trajectory_loss: no decoder layer outputs");
  TORCH_CHECK(layer_scores.empty() || layer_scores.size() == layer_modes.size(),
              "trajectory_loss: ", layer_scores.size(), " score tensors for ", layer_modes.size(), " layers");
  TORCH_CHECK(gt.dim() == 3 && gt.size(2) == 3, "trajectory_loss: gt must be [B,T,3], got ", gt.sizes());
  const int64_t B = gt.size(0), T = gt.size(1);
  const int64_t K = layer_modes[0].size(1);
  TrajectoryLoss r;
  torch::Tensor cls_target;
  if (anchors.defined()) {
    TORCH_CHECK(anchors.size(0) == K, "trajectory_loss: ", anchors.size(0), " anchors but ", K, " modes");
    const auto d = anchor_distances(gt, anchors);
    r.target_mode = d.argmin(1);
    if (cfg.trajectory_cls_soft_m > 0) cls_target = soft_mode_targets(d, cfg.trajectory_cls_soft_m).detach();
  } else {
    TORCH_CHECK(K == 1, "trajectory_loss: anchors are needed to pick the target among ", K, " modes");
    r.target_mode = torch::zeros({B}, torch::dtype(torch::kLong).device(gt.device()));
  }
  if (!cls_target.defined()) cls_target = F::one_hot(r.target_mode, K).to(gt.scalar_type());
  const auto gather_idx = r.target_mode.view({B, 1, 1, 1}).expand({B, 1, T, 3});
  r.total = torch::zeros({}, gt.options());
  for (size_t l = 0; l < layer_modes.size(); ++l) {
    const auto& m = layer_modes[l];
    TORCH_CHECK(m.dim() == 4 && m.size(0) == B && m.size(1) == K && m.size(2) == T && m.size(3) == 3,
                "trajectory_loss: layer ", l, " modes must be [", B, ",", K, ",", T, ",3], got ", m.sizes());
    const auto best = m.gather(1, gather_idx).squeeze(1);  // [B,T,3]
    const auto reg = F::l1_loss(best, gt);
    r.reg.push_back(reg);
    auto layer = cfg.trajectory_reg_weight * reg;
    if (!layer_scores.empty() && layer_scores[l].defined()) {
      const auto& s = layer_scores[l];
      TORCH_CHECK(s.dim() == 2 && s.size(0) == B && s.size(1) == K, "trajectory_loss: layer ", l,
                  " scores must be [", B, ",", K, "], got ", s.sizes());
      const auto cls = sigmoid_focal_loss(s, cls_target, cfg.focal_gamma, cfg.focal_alpha);
      r.cls.push_back(cls);
      layer = layer + cfg.trajectory_cls_weight * cls;
    } else {
      r.cls.emplace_back();
    }
    r.total = r.total + layer;
  }
  return r;
}

AgentLoss agent_loss(const torch::Tensor& pred_states, const torch::Tensor& pred_logits,
                     const torch::Tensor& gt_states, const torch::Tensor& gt_valid, const LossConfig& cfg,
                     double box_normalizer) {
  TORCH_CHECK(pred_states.dim() == 3 && pred_states.size(2) == 5, "agent_loss: pred_states must be [B,A,5], got ",
              pred_states.sizes());
  TORCH_CHECK(gt_states.dim() == 3 && gt_states.size(2) == 5 && gt_states.size(0) == pred_states.size(0),
              "agent_loss: gt_states must be [B,A,5], got ", gt_states.sizes());
  const int64_t B = pred_states.size(0), Ap = pred_states.size(1), Ag = gt_states.size(1);
  TORCH_CHECK(pred_logits.sizes() == torch::IntArrayRef({B, Ap}), "agent_loss: pred_logits must be [", B, ",", Ap,
              "], got ", pred_logits.sizes());
  TORCH_CHECK(gt_valid.sizes() == torch::IntArrayRef({B, Ag}), "agent_loss: gt_valid must be [", B, ",", Ag,
              "], got ", gt_valid.sizes());
  const auto valid = gt_valid.to(pred_logits.scalar_type());

  // Matching cost on CPU in double, without gradients.
  const auto lg = pred_logits.detach().to(torch::kCPU, torch::kDouble).contiguous();
  const auto ps = pred_states.detach().to(torch::kCPU, torch::kDouble).contiguous();
  const auto gs = gt_states.detach().to(torch::kCPU, torch::kDouble).contiguous();
  const auto gv = valid.detach().to(torch::kCPU, torch::kDouble).contiguous();
  const auto lga = lg.accessor<double, 2>(), gva = gv.accessor<double, 2>();
  const auto psa = ps.accessor<double, 3>(), gsa = gs.accessor<double, 3>();
  AgentLoss r;
  r.matched_gt.assign(B, std::vector<int>(Ap, -1));
  std::vector<int64_t> pred_flat, gt_flat;
  std::vector<double> cost(Ap * Ag);
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t j = 0; j < Ap; ++j) {
      const double x = lga[b][j];
      // BCE(x, y) = (1 − y)·x + log(1 + e^{−x}), stable form.
      const double sp = std::max(-x, 0.0) + std::log(std::exp(-std::max(-x, 0.0)) + std::exp(-x - std::max(-x, 0.0)));
      for (int64_t i = 0; i < Ag; ++i) {
        const double y = gva[b][i];
        const double ce = (1 - y) * x + sp;
        const double l1 = y * (std::abs(psa[b][j][0] - gsa[b][i][0]) + std::abs(psa[b][j][1] - gsa[b][i][1]));
        cost[j * Ag + i] = cfg.agent_class_weight * ce + cfg.agent_box_weight * l1;
      }
    }
    const Assignment a = linear_sum_assignment(cost, Ap, Ag);
    for (int64_t j = 0; j < Ap; ++j) {
      const int i = a.row_to_col[j];
      r.matched_gt[b][j] = i;
      if (i < 0) continue;
      pred_flat.push_back(b * Ap + j);
      gt_flat.push_back(b * Ag + i);
    }
  }
  const auto dev = pred_states.device();
  const auto pi = torch::tensor(pred_flat, torch::kLong).to(dev), gi = torch::tensor(gt_flat, torch::kLong).to(dev);
  const auto pst = pred_states.reshape({B * Ap, 5}).index_select(0, pi);
  const auto gst = gt_states.to(pred_states.scalar_type()).reshape({B * Ag, 5}).index_select(0, gi);
  const auto plg = pred_logits.reshape({B * Ap}).index_select(0, pi);
  const auto gvl = valid.reshape({B * Ag}).index_select(0, gi);
  const auto n_valid = box_normalizer > 0 ? torch::full({}, box_normalizer, valid.options())
                                          : torch::clamp_min(valid.sum(), 1.0);
  r.box = ((pst - gst).abs().sum(-1) * gvl).sum() / n_valid;
  r.cls = F::binary_cross_entropy_with_logits(plg, gvl);
  return r;
}

torch::Tensor bev_semantic_loss(const torch::Tensor& logits, const torch::Tensor& labels) {
  TORCH_CHECK(logits.dim() == 4 && labels.dim() == 3 && logits.size(0) == labels.size(0) &&
                  logits.size(2) == labels.size(1) && logits.size(3) == labels.size(2),
              "bev_semantic_loss: logits [B,C,H,W] ", logits.sizes(), " vs labels [B,H,W] ", labels.sizes());
  return F::cross_entropy(logits, labels.to(torch::kLong));
}

namespace {
// Losses are computed in float32 whatever precision the forward ran in (mixed precision gives
// bf16/fp16 head outputs); float32 and float64 outputs pass unchanged.
model::PrixOutputs as_float32(const model::PrixOutputs& o) {
  model::PrixOutputs r = o;
  for (auto* x : {&r.trajectory, &r.trajectory_modes, &r.trajectory_scores, &r.agent_states, &r.agent_labels,
                  &r.bev_semantic_map})
    *x = upcast_half(*x);
  for (auto& x : r.layer_trajectories) x = upcast_half(x);
  for (auto& x : r.layer_scores) x = upcast_half(x);
  return r;
}
}  // namespace

LossTerms compute_losses(const model::PrixOutputs& out_any, const model::PrixTargets& tgt, const torch::Tensor& anchors,
                         const LossConfig& cfg, double agent_box_normalizer) {
  const model::PrixOutputs out = as_float32(out_any);
  LossTerms t;
  TORCH_CHECK(tgt.trajectory.defined(), "compute_losses: targets have no trajectory");
  const auto zero = torch::zeros({}, tgt.trajectory.options());
  if (!out.layer_trajectories.empty()) {
    auto tl = trajectory_loss(out.layer_trajectories, out.layer_scores, tgt.trajectory, anchors, cfg);
    t.trajectory = tl.total;
    t.trajectory_cls_layers = std::move(tl.cls);
    t.trajectory_reg_layers = std::move(tl.reg);
  } else {
    TORCH_CHECK(out.trajectory.defined(), "compute_losses: the model output has no trajectory");
    TORCH_CHECK(out.trajectory.sizes() == tgt.trajectory.sizes(), "compute_losses: trajectory ",
                out.trajectory.sizes(), " vs target ", tgt.trajectory.sizes());
    const auto reg = F::l1_loss(out.trajectory, tgt.trajectory);
    t.trajectory_reg_layers.push_back(reg);
    t.trajectory = cfg.trajectory_reg_weight * reg;
  }
  t.total = cfg.trajectory_weight * t.trajectory;
  t.agent_class = zero;
  t.agent_box = zero;
  t.bev_semantic = zero;
  if (out.agent_states.defined() && out.agent_labels.defined()) {
    TORCH_CHECK(tgt.agent_states.defined() && tgt.agent_labels.defined(), "compute_losses: agent targets missing");
    auto al = agent_loss(out.agent_states, out.agent_labels, tgt.agent_states, tgt.agent_labels, cfg,
                         agent_box_normalizer);
    t.agent_class = al.cls;
    t.agent_box = al.box;
    t.has_agent = true;
    t.total = t.total + cfg.agent_class_weight * al.cls + cfg.agent_box_weight * al.box;
  }
  if (out.bev_semantic_map.defined()) {
    TORCH_CHECK(tgt.bev_semantic_map.defined(), "compute_losses: BEV semantic target missing");
    t.bev_semantic = bev_semantic_loss(out.bev_semantic_map, tgt.bev_semantic_map);
    t.has_bev = true;
    t.total = t.total + cfg.bev_semantic_weight * t.bev_semantic;
  }
  return t;
}

}  // namespace prix::train
