// The losses, optimiser and checkpoints on the real model (prix-tiny): shapes fit, every
// trainable parameter gets a gradient, the encoder LR group really holds _backbone.encoder.*,
// a few steps on 2 fixed samples reduce the loss, and a checkpoint round-trips through
// model::load_weights.
#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <filesystem>

#include "prix/model/config.h"
#include "prix/model/prix_model.h"
#include "prix/model/weights.h"
#include "prix/train/checkpoint.h"
#include "prix/train/losses.h"
#include "prix/torchutil/autocast.h"
#include "prix/train/optim.h"
#include "../common/no_dropout.h"

using namespace prix;

namespace {
struct Sample {
  torch::Tensor cam, status;
  model::PrixTargets tgt;
};
Sample make_sample(const model::ModelConfig& c, int B) {
  auto g = torch::make_generator<at::CPUGeneratorImpl>(11);
  Sample s;
  s.cam = torch::rand({B, 3, c.image_h, c.image_w}, g);
  s.status = torch::zeros({B, 8});
  s.status.select(1, 1).fill_(1.0);
  s.status.select(1, 4).fill_(5.0);
  auto t = torch::arange(1, c.num_poses + 1, torch::kFloat) * 2.5;  // 5 m/s straight
  s.tgt.trajectory = torch::stack({t, torch::zeros_like(t), torch::zeros_like(t)}, -1).unsqueeze(0).repeat({B, 1, 1});
  s.tgt.trajectory.select(2, 1) += torch::linspace(0, 1.5, c.num_poses).unsqueeze(0) * torch::arange(B).unsqueeze(1);
  s.tgt.agent_states = torch::zeros({B, c.num_agents, 5});
  s.tgt.agent_labels = torch::zeros({B, c.num_agents}, torch::kBool);
  s.tgt.agent_states[0][0] = torch::tensor({10.0, 3.5, 0.0, 4.5, 1.9});
  s.tgt.agent_labels[0][0] = true;
  // Road ahead in the middle columns, background elsewhere (learnable, unlike random labels).
  s.tgt.bev_semantic_map = torch::zeros({B, c.bev_h, c.bev_w}, torch::kLong);
  s.tgt.bev_semantic_map.slice(2, c.bev_w / 2 - 10, c.bev_w / 2 + 10).fill_(1);
  return s;
}
}  // namespace

TEST(ModelLosses, TinyModelTrainsAndCheckpoints) {
  torch::manual_seed(0);
  const auto cfg = model::load_model_config(std::string(PRIX_SOURCE_DIR) + "/configs/model/prix-tiny.yaml");
  model::PrixModel net(cfg);
  net->train();
  const Sample s = make_sample(cfg, 2);
  train::OptimConfig oc;
  oc.lr = std::getenv("PRIX_TEST_LR") ? std::atof(std::getenv("PRIX_TEST_LR")) : 1e-3;
  oc.encoder_lr_mult = 0.5;
  train::ScheduleConfig sc;
  sc.type = "constant";
  train::TrainOptimizer opt(*net, oc, sc, 1);
  EXPECT_GT(opt.num_encoder_params(), 0u);
  EXPECT_DOUBLE_EQ(opt.encoder_lr(), 0.5 * oc.lr);
  for (auto& [n, p] : opt.params()) EXPECT_NE(n, "_trajectory_head.plan_anchor");

  train::LossConfig lc;
  double first = 0, last = 0;
  const int kSteps = 16;
  for (int it = 0; it < kSteps; ++it) {
    // Noise-free diffusion inputs (t = 0, ε = 0) so the regression target is a fixed function
    // of the input and a few steps must fit it; the noisy path is the model area's concern.
    model::ForwardOptions fo;
    fo.timesteps = torch::zeros({2}, torch::kLong);
    fo.noise_tensor = torch::zeros({2, cfg.num_anchors, cfg.num_poses, 2});
    const auto out = net->forward(s.cam, s.status, fo);
    ASSERT_EQ(out.layer_trajectories.size(), static_cast<size_t>(cfg.diff_layers));
    const auto terms = train::compute_losses(out, s.tgt, net->anchors(), lc);
    for (auto& [name, v] : terms.named()) EXPECT_TRUE(std::isfinite(v.item<double>())) << name;
    EXPECT_EQ(terms.named().size(), 2u + 2u * cfg.diff_layers + 3u);
    terms.total.backward();
    // At initialisation the residual blocks' last BN scale is zero (timm's zero_init_last), so
    // conv1/bn1/conv2 inside blocks get exactly zero gradient on the first step; after one
    // update every trainable parameter must receive a gradient.
    if (it == kSteps - 1) {
      for (auto& [n, p] : opt.params()) {
        EXPECT_TRUE(p.grad().defined() && p.grad().abs().sum().item<double>() > 0) << "no gradient for " << n;
      }
    }
    if (it == 0) first = terms.total.item<double>();
    last = terms.total.item<double>();
    if (std::getenv("PRIX_TEST_VERBOSE")) {
      std::printf("step %d", it);
      for (auto& [name, v] : terms.named()) std::printf(" %s %.3f", name.c_str(), v.item<double>());
      std::printf("\n");
    }
    opt.step_micro();
  }
  EXPECT_LT(last, 0.7 * first) << "first " << first << " last " << last;

  const auto dir = std::filesystem::temp_directory_path() / ("prix_ml_" + std::to_string(getpid()));
  const std::string path = (dir / "c.safetensors").string();
  train::CheckpointInfo info;
  info.model_config_yaml = cfg.to_yaml();
  info.step = opt.steps();
  train::save_checkpoint(path, *net, info, &opt);
  model::PrixModel other(cfg);
  model::load_weights(path, *other);  // the model area's loader reads a training checkpoint
  const auto a = train::model_state(*net), b = train::model_state(*other);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i].second, b[i].second)) << a[i].first;
  std::filesystem::remove_all(dir);
}

// mixed_precision: true trains the forward under bf16 autocast. On the same weights and inputs
// the bf16 losses match the float32 ones to bf16 accuracy, the gradient points the same way,
// and a few bf16 steps reduce the loss as float32 steps do.
TEST(ModelLosses, Bf16AutocastStepAgreesWithFloat32) {
  const auto cfg = model::load_model_config(std::string(PRIX_SOURCE_DIR) + "/configs/model/prix-tiny.yaml");
  const Sample s = make_sample(cfg, 2);
  train::LossConfig lc;
  model::ForwardOptions fo;
  fo.timesteps = torch::zeros({2}, torch::kLong);
  fo.noise_tensor = torch::zeros({2, cfg.num_anchors, cfg.num_poses, 2});
  auto loss_and_grad = [&](model::PrixModel& m, const std::string& precision) {
    m->zero_grad();
    model::PrixOutputs out;
    {
      AutocastScope amp(torch::kCPU, precision);
      out = m->forward(s.cam, s.status, fo);
    }
    auto terms = train::compute_losses(out, s.tgt, m->anchors(), lc);
    EXPECT_EQ(terms.total.scalar_type(), torch::kFloat) << precision;
    terms.total.backward();
    std::vector<torch::Tensor> g;
    for (auto& p : m->parameters())
      if (p.requires_grad() && p.grad().defined()) g.push_back(p.grad().flatten());
    return std::make_pair(terms.total.item<double>(), torch::cat(g));
  };
  // The same initial weights each time, dropout off: the same function in both precisions.
  auto fresh_model = [&] {
    torch::manual_seed(3);
    model::PrixModel m(cfg);
    m->train();
    prix::test_support::disable_dropout(*m);
    return m;
  };
  model::PrixModel a = fresh_model();
  auto [l32, g32] = loss_and_grad(a, "fp32");
  auto [l16, g16] = loss_and_grad(a, "bf16");
  EXPECT_NEAR(l16, l32, 0.02 * l32);
  EXPECT_NE(l16, l32);  // bf16 really ran
  const double cos = (g32 * g16).sum().item<double>() / (g32.norm() * g16.norm()).item<double>();
  EXPECT_GT(cos, 0.95);
  // Training: from the same weights, 16 bf16 steps reduce the loss about as much as 16 float32
  // steps.
  auto descend = [&](const std::string& precision) {
    model::PrixModel m = fresh_model();
    train::OptimConfig oc;
    oc.lr = 1e-3;
    train::ScheduleConfig sc;
    sc.type = "constant";
    train::TrainOptimizer opt(*m, oc, sc, 1);
    double first = 0, last = 0;
    for (int it = 0; it < 16; ++it) {
      last = loss_and_grad(m, precision).first;
      if (it == 0) first = last;
      opt.step_micro();
    }
    return std::make_pair(first, last);
  };
  const auto f32 = descend("fp32"), b16 = descend("bf16");
  EXPECT_LT(f32.second, 0.7 * f32.first);
  EXPECT_GT(b16.first - b16.second, 0.8 * (f32.first - f32.second))
      << "fp32 " << f32.first << " -> " << f32.second << ", bf16 " << b16.first << " -> " << b16.second;
}
