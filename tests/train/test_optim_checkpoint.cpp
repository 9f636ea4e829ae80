#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "prix/core/error.h"
#include "prix/core/safetensors.h"
#include "prix/train/checkpoint.h"
#include "prix/train/optim.h"
#include "prix/train/train_config.h"

using namespace prix::train;

namespace {

// A module tree with an "image encoder" under the official prefix, a head, and BN buffers.
struct EncImpl : torch::nn::Module {
  torch::nn::Linear fc{nullptr};
  EncImpl() { fc = register_module("fc", torch::nn::Linear(torch::nn::LinearOptions(1, 1).bias(false))); }
};
TORCH_MODULE(Enc);
struct BackboneImpl : torch::nn::Module {
  Enc encoder{nullptr};
  BackboneImpl() { encoder = register_module("encoder", Enc()); }
};
TORCH_MODULE(Backbone);
struct TwoParamImpl : torch::nn::Module {
  Backbone backbone{nullptr};
  torch::nn::Linear head{nullptr};
  torch::Tensor frozen;
  TwoParamImpl() {
    backbone = register_module("_backbone", Backbone());
    head = register_module("head", torch::nn::Linear(torch::nn::LinearOptions(1, 1).bias(false)));
    frozen = register_parameter("plan_anchor", torch::zeros({2}), /*requires_grad=*/false);
    to(torch::kDouble);
    torch::NoGradGuard ng;
    backbone->encoder->fc->weight.fill_(1.0);
    head->weight.fill_(1.0);
  }
  torch::Tensor& we() { return backbone->encoder->fc->weight; }
  torch::Tensor& wh() { return head->weight; }
};
TORCH_MODULE(TwoParam);

void set_grads(TwoParam& m, double ge, double gh) {
  for (auto* p : {&m->we(), &m->wh()}) {
    if (!p->grad().defined()) p->mutable_grad() = torch::zeros_like(*p);
  }
  m->we().mutable_grad().fill_(ge);
  m->wh().mutable_grad().fill_(gh);
}

std::string tmpdir() {
  auto d = std::filesystem::temp_directory_path() / ("prix_train_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(d);
  return d.string();
}

}  // namespace

TEST(Schedule, WarmupCosHandValues) {
  ScheduleConfig s;  // official: warm-up 3, cosine 100, min 1e-6
  s.cosine_epochs = 100;
  EXPECT_NEAR(schedule_lr(s, 6e-4, 0, 100), 2e-4, 1e-18);
  EXPECT_NEAR(schedule_lr(s, 6e-4, 1, 100), 4e-4, 1e-18);
  EXPECT_NEAR(schedule_lr(s, 6e-4, 2, 100), 6e-4, 1e-18);
  EXPECT_NEAR(schedule_lr(s, 6e-4, 3, 100), 6e-4, 1e-18);  // cos 0 = 1
  EXPECT_NEAR(schedule_lr(s, 6e-4, 100, 100), 1e-6, 1e-18);  // cos π = −1
  // cos(π·96/97) = −cos(π/97); 1 − cos(π/97) ≈ x²/2 − x⁴/24 = 0.00052443 (x = 0.0323874):
  // 1e-6 + ½·5.99e-4·0.00052443 = 1.157067e-6.
  EXPECT_NEAR(schedule_lr(s, 6e-4, 99, 100), 1.157067e-6, 1e-12);
  // Warm-up 1 over a 5-epoch cosine: epoch 3 is halfway (cos π/2 = 0) -> (base + min)/2.
  ScheduleConfig t;
  t.warmup_epochs = 1;
  t.cosine_epochs = 0;
  t.min_lr = 0.1;
  EXPECT_NEAR(schedule_lr(t, 1.0, 0, 5), 1.0, 1e-15);
  EXPECT_NEAR(schedule_lr(t, 1.0, 3, 5), 0.55, 1e-15);
  EXPECT_NEAR(schedule_lr(t, 1.0, 2, 5), 0.1 + 0.45 * (1 + std::sqrt(0.5)), 1e-15);
  t.cosine_epochs = 1;
  EXPECT_THROW(schedule_lr(t, 1.0, 0, 5), prix::Error);
}

TEST(Schedule, MultiStepAndConstantHandValues) {
  ScheduleConfig s;
  s.type = "multistep";
  s.milestones = {2, 4};
  s.gamma = 0.1;
  const double want[] = {1.0, 1.0, 0.1, 0.1, 0.01, 0.01};
  for (int e = 0; e < 6; ++e) EXPECT_NEAR(schedule_lr(s, 1.0, e, 10), want[e], 1e-15) << e;
  s.milestones = {70};  // the paper
  EXPECT_NEAR(schedule_lr(s, 1e-5, 69, 100), 1e-5, 1e-20);
  EXPECT_NEAR(schedule_lr(s, 1e-5, 70, 100), 1e-6, 1e-20);
  s.type = "constant";
  EXPECT_EQ(schedule_lr(s, 0.3, 50, 100), 0.3);
  s.type = "nope";
  EXPECT_THROW(schedule_lr(s, 0.3, 0, 100), prix::Error);
}

TEST(Optim, AdamWTwoStepsHandValuesWithEncoderMultiplier) {
  TwoParam m;
  OptimConfig o;
  o.lr = 0.1;
  o.weight_decay = 0.01;
  o.encoder_lr_mult = 0.5;
  ScheduleConfig s;
  s.type = "constant";
  TrainOptimizer opt(*m, o, s, 10);
  EXPECT_EQ(opt.num_encoder_params(), 1u);
  EXPECT_EQ(opt.params().size(), 2u);  // plan_anchor (frozen) left out
  EXPECT_DOUBLE_EQ(opt.lr(), 0.1);
  EXPECT_DOUBLE_EQ(opt.encoder_lr(), 0.05);
  set_grads(m, 0.5, 0.5);
  EXPECT_TRUE(opt.step_micro());
  // head: 1·(1 − 0.1·0.01) − 0.1·m̂/(√v̂ + ε), m̂ = 0.5, √v̂ = 0.5 -> 0.999 − 0.099999998.
  EXPECT_NEAR(m->wh().item<double>(), 0.899000002, 1e-12);
  // encoder at lr 0.05: 0.9995 − 0.049999999.
  EXPECT_NEAR(m->we().item<double>(), 0.949500001, 1e-12);
  set_grads(m, 0.5, 0.5);
  opt.step_micro();
  // Step 2: m = 0.095, v = 0.00049975, bias corrections 0.19 / 0.001999 -> m̂ = 0.5, √v̂ = 0.5 again.
  EXPECT_NEAR(m->wh().item<double>(), 0.899000002 * 0.999 - 0.099999998, 1e-12);
  EXPECT_EQ(opt.steps(), 2);
}

TEST(Optim, PrefixMultiplierGroupTakesPrecedenceAndStepsAtItsRate) {
  // lr_mults {"head.": 10}: the head gets its own group at 10·lr; the encoder keeps its own.
  TwoParam m;
  OptimConfig o;
  o.lr = 0.01;
  o.weight_decay = 0.0;
  o.encoder_lr_mult = 0.5;
  o.lr_mults = {{"head.", 10.0}};
  ScheduleConfig s;
  s.type = "constant";
  TrainOptimizer opt(*m, o, s, 10);
  EXPECT_DOUBLE_EQ(opt.lr(), 0.01);
  EXPECT_DOUBLE_EQ(opt.encoder_lr(), 0.005);
  set_grads(m, 0.5, 0.5);
  opt.step_micro();
  // Adam's first step moves by lr·m̂/(√v̂ + ε) = lr·0.5/(0.5 + 1e-8): 0.1 for the head, 0.005 for
  // the encoder.
  EXPECT_NEAR(m->wh().item<double>(), 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-12);
  EXPECT_NEAR(m->we().item<double>(), 1.0 - 0.005 * 0.5 / (0.5 + 1e-8), 1e-12);
  // The schedule scales every group.
  s.type = "warmup_cos";
  s.warmup_epochs = 2;
  TrainOptimizer opt2(*m, o, s, 10);
  EXPECT_NEAR(opt2.lr(), 0.005, 1e-15);
  EXPECT_NEAR(opt2.encoder_lr(), 0.0025, 1e-15);
  // A prefix that names nothing is a config mistake, not a silent no-op.
  o.lr_mults = {{"_status_encoding.", 10.0}};
  EXPECT_THROW(TrainOptimizer(*m, o, s, 10), prix::Error);
}

TEST(Optim, ScheduleDrivesBothGroups) {
  TwoParam m;
  OptimConfig o;
  o.lr = 6e-4;
  o.encoder_lr_mult = 0.5;
  ScheduleConfig s;
  s.cosine_epochs = 100;
  TrainOptimizer opt(*m, o, s, 100);
  EXPECT_NEAR(opt.lr(), 2e-4, 1e-18);
  EXPECT_NEAR(opt.encoder_lr(), 1e-4, 1e-18);
  opt.set_epoch(2);
  EXPECT_NEAR(opt.lr(), 6e-4, 1e-18);
  EXPECT_NEAR(opt.encoder_lr(), 3e-4, 1e-18);
}

TEST(Optim, AccumulationAveragesAndClippingScales) {
  // Accumulating grads 0.2 and 0.8 over 2 micro-batches = one step on their mean 0.5.
  TwoParam m;
  OptimConfig o;
  o.lr = 0.1;
  o.weight_decay = 0.01;
  o.encoder_lr_mult = 0.5;
  o.grad_accum_steps = 2;
  ScheduleConfig s;
  s.type = "constant";
  TrainOptimizer opt(*m, o, s, 10);
  set_grads(m, 0.2, 0.2);
  EXPECT_FALSE(opt.step_micro());
  EXPECT_EQ(m->wh().item<double>(), 1.0);
  m->wh().mutable_grad().add_(0.8);  // backward accumulates
  m->we().mutable_grad().add_(0.8);
  bool hook_ran = false;
  EXPECT_TRUE(opt.step_micro([&] {
    hook_ran = true;
    EXPECT_NEAR(m->wh().grad().item<double>(), 0.5, 1e-15);  // averaged before the hook
  }));
  EXPECT_TRUE(hook_ran);
  EXPECT_NEAR(m->wh().item<double>(), 0.899000002, 1e-12);

  // Clipping: grads (3, 4) have norm 5; clipped to 1 -> (0.6, 0.8) (torch scales by
  // max_norm/(norm + 1e-6)). With ε = 1 and no decay, the first Adam update is lr·g/(|g| + 1):
  // 0.6/1.6 and 0.8/1.8 instead of 0.75 and 0.8.
  TwoParam c;
  OptimConfig oc;
  oc.lr = 1.0;
  oc.weight_decay = 0.0;
  oc.eps = 1.0;
  oc.grad_clip_norm = 1.0;
  TrainOptimizer copt(*c, oc, s, 10);
  set_grads(c, 3.0, 4.0);
  copt.step_micro();
  EXPECT_NEAR(copt.last_grad_norm(), 5.0, 1e-12);
  const double ge = 3.0 / (5.0 + 1e-6), gh = 4.0 / (5.0 + 1e-6);
  EXPECT_NEAR(c->we().item<double>(), 1.0 - ge / (ge + 1), 1e-12);
  EXPECT_NEAR(c->wh().item<double>(), 1.0 - gh / (gh + 1), 1e-12);
  EXPECT_NEAR(c->we().item<double>(), 1.0 - 0.6 / 1.6, 1e-6);
}

namespace {
struct NetImpl : torch::nn::Module {
  torch::nn::Linear lin{nullptr}, out{nullptr};
  torch::nn::BatchNorm1d bn{nullptr};
  NetImpl() {
    lin = register_module("lin", torch::nn::Linear(3, 4));
    bn = register_module("bn", torch::nn::BatchNorm1d(4));
    out = register_module("out", torch::nn::Linear(4, 1));
  }
  torch::Tensor forward(const torch::Tensor& x) { return out(torch::relu(bn(lin(x)))); }
};
TORCH_MODULE(Net);

void train_steps(Net& net, TrainOptimizer& opt, int n) {
  for (int i = 0; i < n; ++i) {
    const auto x = torch::randn({6, 3});  // drawn from the (checkpointed) global RNG
    const auto loss = (net->forward(x) - x.sum(1, true)).pow(2).mean();
    loss.backward();
    opt.step_micro();
  }
}
}  // namespace

TEST(Checkpoint, SaveLoadResumesBitExactly) {
  const std::string dir = tmpdir();
  const std::string path = dir + "/epoch_1.safetensors";
  OptimConfig o;
  o.lr = 1e-2;
  ScheduleConfig s;
  s.type = "constant";
  torch::manual_seed(0);
  Net a;
  TrainOptimizer oa(*a, o, s, 10);
  train_steps(a, oa, 3);
  CheckpointInfo info;
  info.config_yaml = "epochs: 10\n";
  info.model_config_yaml = "num_anchors: 20\n";
  info.seed = 7;
  info.epoch = 1;
  info.step = oa.steps();
  info.git_revision = "abc123";
  info.extra["note"] = "x";
  save_checkpoint(path, *a, info, &oa);
  ASSERT_TRUE(std::filesystem::exists(optimizer_path(path)));
  EXPECT_EQ(optimizer_path(path), dir + "/epoch_1.optim.safetensors");
  train_steps(a, oa, 2);  // the uninterrupted run

  torch::manual_seed(123);  // different init and RNG position
  Net b;
  TrainOptimizer ob(*b, o, s, 10);
  const CheckpointInfo got = load_checkpoint(path, *b, &ob);
  EXPECT_EQ(got.seed, 7u);
  EXPECT_EQ(got.epoch, 1);
  EXPECT_EQ(got.step, 3);
  EXPECT_EQ(got.config_yaml, "epochs: 10\n");
  EXPECT_EQ(got.model_config_yaml, "num_anchors: 20\n");
  EXPECT_EQ(got.git_revision, "abc123");
  EXPECT_EQ(got.extra.at("note"), "x");
  EXPECT_EQ(ob.steps(), 3);
  train_steps(b, ob, 2);  // the resumed run
  const auto sa = model_state(*a), sb = model_state(*b);
  ASSERT_EQ(sa.size(), sb.size());
  for (size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa[i].first, sb[i].first);
    EXPECT_TRUE(torch::equal(sa[i].second, sb[i].second)) << sa[i].first;
  }
  // Official-style names and BN buffers are in the weights file; the optimizer file keys by name.
  const auto st = prix::read_safetensors(path);
  EXPECT_NE(st.find("lin.weight"), nullptr);
  EXPECT_NE(st.find("bn.running_var"), nullptr);
  EXPECT_NE(st.find("bn.num_batches_tracked"), nullptr);
  EXPECT_EQ(st.metadata.at("format_version"), "1");
  const auto os = prix::read_safetensors(optimizer_path(path));
  EXPECT_NE(os.find("lin.weight.exp_avg"), nullptr);
  EXPECT_NE(os.find("out.bias.exp_avg_sq"), nullptr);
  EXPECT_NE(os.find("__rng__.cpu"), nullptr);

  // A weights file whose optimizer file is from another step is refused.
  const std::string p2 = dir + "/other.safetensors";
  info.step = 99;
  save_checkpoint(p2, *a, info, nullptr);
  std::filesystem::copy_file(optimizer_path(path), optimizer_path(p2));
  EXPECT_THROW(load_checkpoint(p2, *b, &ob), prix::Error);
  // Strict loading names what is wrong.
  Net c;
  auto bad = model_state(*c);
  bad.pop_back();
  EXPECT_THROW(load_model_state(*b, bad, true), prix::Error);
  std::filesystem::remove_all(dir);
}

TEST(TrainConfig, PresetsLoadAndUnknownKeysFail) {
  const std::string d = std::string(PRIX_SOURCE_DIR) + "/configs/train/";
  const auto off = TrainConfig::from_file(d + "official.yaml");
  EXPECT_EQ(off.optim.lr, 6e-4);
  EXPECT_EQ(off.optim.weight_decay, 1e-4);
  EXPECT_EQ(off.schedule.type, "warmup_cos");
  EXPECT_EQ(off.schedule.warmup_epochs, 3);
  EXPECT_EQ(off.schedule.cosine_epochs, 100);
  EXPECT_EQ(off.batch_size, 64);
  EXPECT_EQ(off.loss.trajectory_weight, 12.0);
  const auto pap = TrainConfig::from_file(d + "paper.yaml");
  EXPECT_EQ(pap.optim.lr, 1e-5);
  EXPECT_EQ(pap.optim.weight_decay, 1e-3);
  EXPECT_EQ(pap.optim.encoder_lr_mult, 0.5);
  EXPECT_EQ(pap.schedule.type, "multistep");
  EXPECT_EQ(pap.schedule.milestones, std::vector<int>{70});
  const auto tiny = TrainConfig::from_file(d + "tiny.yaml");
  // The effective YAML reloads to the same values.
  const auto back = TrainConfig::from_string(tiny.to_yaml());
  EXPECT_EQ(back.to_yaml(), tiny.to_yaml());
  EXPECT_EQ(back.optim.lr, tiny.optim.lr);
  EXPECT_EQ(back.optim.beta2, tiny.optim.beta2);
  EXPECT_THROW(TrainConfig::from_string("epochs: 30\nbogus: 1\n"), prix::ConfigError);
  EXPECT_THROW(TrainConfig::from_string("optimizer: {lr: 1e-3, lrr: 2}\n"), prix::ConfigError);
  EXPECT_THROW(TrainConfig::from_string("schedule: {type: cosine}\n"), prix::ConfigError);
  EXPECT_THROW(TrainConfig::from_string("epochs: 0\n"), prix::ConfigError);
  EXPECT_THROW(TrainConfig::from_string("epochs: 3\nschedule: {warmup_epochs: 3}\n"), prix::ConfigError);
  // Per-prefix multipliers survive the effective-config round trip.
  const auto pm = TrainConfig::from_string(
      "optimizer: {lr_mults: {\"_status_encoding.\": 10, \"_keyval_embedding.\": 5}}\n");
  EXPECT_EQ(pm.optim.lr_mults.at("_status_encoding."), 10.0);
  EXPECT_EQ(pm.optim.lr_mults.at("_keyval_embedding."), 5.0);
  EXPECT_EQ(TrainConfig::from_string(pm.to_yaml()).to_yaml(), pm.to_yaml());
  EXPECT_THROW(TrainConfig::from_string("optimizer: {lr_mults: {\"head.\": -1}}\n"), prix::ConfigError);
  EXPECT_THROW(TrainConfig::from_string("optimizer: {lr_mults: [1, 2]}\n"), prix::ConfigError);
}

TEST(TrainConfig, CommandRepeatsDefaultToTheSplitAsItIsAndAreChecked) {
  EXPECT_EQ(TrainConfig::from_string("epochs: 30\n").data.command_repeats, (std::vector<int>{1, 1, 1, 1}));
  const auto c = TrainConfig::from_string("data: {command_repeats: [2, 1, 3, 0]}\n");
  EXPECT_EQ(c.data.command_repeats, (std::vector<int>{2, 1, 3, 0}));
  EXPECT_EQ(TrainConfig::from_string(c.to_yaml()).data.command_repeats, c.data.command_repeats);
  // Each bad value is refused for itself: the error names the key.
  for (const char* bad : {"[2, 1, 2]", "[2, -1, 2, 1]", "[0, 0, 0, 0]", "[1, 1, 1, 101]", "2"}) {
    try {
      TrainConfig::from_string(std::string("data: {command_repeats: ") + bad + "}\n");
      ADD_FAILURE() << "accepted command_repeats " << bad;
    } catch (const prix::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("command_repeats"), std::string::npos) << bad << ": " << e.what();
    }
  }
}

// The two augmentation / noise options of the CPU recipes: official values by default, read back
// from the effective config, out-of-range values refused by name.
TEST(TrainConfig, MirrorProbabilityAndDiffusionNoiseScaleDefaultToTheOfficialTraining) {
  const auto d = TrainConfig::from_string("epochs: 30\n");
  EXPECT_EQ(d.data.mirror_probability, 0.0);
  EXPECT_EQ(d.diffusion_noise_scale, 1.0);
  const auto c = TrainConfig::from_string("diffusion_noise_scale: 0.25\ndata: {mirror_probability: 0.5}\n");
  EXPECT_EQ(c.data.mirror_probability, 0.5);
  EXPECT_EQ(c.diffusion_noise_scale, 0.25);
  const auto r = TrainConfig::from_string(c.to_yaml());
  EXPECT_EQ(r.data.mirror_probability, 0.5);
  EXPECT_EQ(r.diffusion_noise_scale, 0.25);
  for (const char* bad : {"data: {mirror_probability: 1.5}\n", "data: {mirror_probability: -0.1}\n", "diffusion_noise_scale: -1\n",
                          "diffusion_noise_scale: .nan\n"}) {
    try {
      TrainConfig::from_string(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const prix::ConfigError& e) {
      const std::string key = std::string(bad).find("mirror") != std::string::npos ? "mirror_probability" : "diffusion_noise_scale";
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << bad << ": " << e.what();
    }
  }
}
