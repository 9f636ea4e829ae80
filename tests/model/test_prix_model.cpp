// The assembled model: parameter counts to the unit, official state-dict names, output shapes of
// every preset, save/load round trip, determinism, gradients, bad weight files.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <fstream>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/model/ego_status_mlp.h"
#include "prix/model/lstm_planner_head.h"
#include "prix/model/mlp_planner_head.h"
#include "prix/model/prix_model.h"
#include "prix/model/trajectory_head.h"
#include "prix/model/transformer_planner_head.h"
#include "prix/model/weights.h"
#include "../common/no_dropout.h"
#include "test_model_helpers.h"
#include "../common/scratch.h"

using namespace prix;
using namespace prix::model;

namespace {
std::string tmp_path(const std::string& name) { return prix::test_support::scratch_path(name); }
PrixOutputs run(PrixModel& m, int B, NoiseMode mode = NoiseMode::Zero, uint64_t seed = 1) {
  const auto& c = m->config();
  torch::manual_seed(seed);
  auto cam = torch::rand({B, 3, c.image_h, c.image_w});
  auto st = torch::randn({B, c.status_dim});
  ForwardOptions o;
  o.noise = mode;
  torch::NoGradGuard g;
  return m->forward(cam, st, o);
}
// prix-tiny in eval mode and one random two-sample frame drawn after its initialisation.
struct TinyFrame {
  PrixModel m{preset("prix-tiny")};
  torch::Tensor cam, st;
  explicit TinyFrame(uint64_t seed) {
    m->eval();
    torch::manual_seed(seed);
    cam = torch::rand({2, 3, 128, 512});
    st = torch::randn({2, 8});
  }
};
}  // namespace

TEST(ParameterCounts, OfficialVariantsToTheUnit) {
  // spec prix-model.md §10 / Appendix C (they count the frozen 20x8x2 anchors).
  const std::vector<std::pair<std::string, int64_t>> want = {{"prix", 37521231},        {"prix-sa256", 32237391},
                                                             {"prix-sa768", 45950799},  {"prix-separate", 38726799},
                                                             {"prix-nocart", 30098319}};
  for (auto& [name, n] : want) {
    PrixModel m(preset(name));
    EXPECT_EQ(count_parameters(*m), n) << name;
    EXPECT_EQ(count_parameters(*m, true), n - 320) << name << " (anchors are frozen)";
  }
}

TEST(ParameterCounts, PerModuleOfMainModel) {
  PrixModel m(preset("prix"));
  EXPECT_EQ(count_parameters(*m->_backbone), 28814272);
  EXPECT_EQ(count_parameters(*m->_backbone->encoder), 21284672);
  EXPECT_EQ(count_parameters(*m->_backbone->shared_cart), 6436864);
  EXPECT_EQ(count_parameters(*m->_tf_decoder), 3160320);
  EXPECT_EQ(count_parameters(*m->_agent_head), 268550);
  EXPECT_EQ(count_parameters(m->head_as<DiffusionTrajectoryHeadImpl>()), 4950658);
  EXPECT_EQ(count_parameters(*m->bev_proj), 82688);
  EXPECT_EQ(count_parameters(*m->_bev_semantic_head), 37383);
}

TEST(ParameterCounts, AlternativeHeadsMatchPaperSizes) {
  // Paper: PRIX-mlp 33M, PRIX-t 35M, PRIX-ls 34M (rounded to millions); ours to the unit
  // (docs/planner-heads.md): the whole model and its `_trajectory_head`.
  struct Want {
    std::string name;
    int millions;
    int64_t total, head;
  };
  for (auto& w : std::vector<Want>{{"prix-mlp", 33, 33120485, 549912},
                                   {"prix-transformer", 35, 34745808, 2175235},
                                   {"prix-lstm", 34, 33757392, 1186819}}) {
    PrixModel m(preset(w.name));
    EXPECT_EQ((int)std::lround(count_parameters(*m) / 1e6), w.millions) << w.name << ": " << count_parameters(*m);
    EXPECT_EQ(count_parameters(*m), w.total) << w.name;
    EXPECT_EQ(count_parameters(*m->_trajectory_head), w.head) << w.name;
    EXPECT_EQ(count_parameters(*m) - count_parameters(*m->_trajectory_head), 32570573) << w.name << ": the rest is the main model";
  }
}

TEST(StateDict, NamesAndShapesMatchSpecAppendixA) {
  std::ifstream f(std::string(PRIX_SOURCE_DIR) + "/tests/fixtures/prix_state_dict.txt");
  ASSERT_TRUE(f.good());
  std::vector<std::string> want;
  std::string line;
  while (std::getline(f, line))
    if (!line.empty() && line[0] != '#') want.push_back(line);
  ASSERT_EQ(want.size(), 442u);
  PrixModel m(preset("prix"));
  std::vector<std::string> got;
  for (auto& [n, t] : state_dict(*m)) {
    std::string s = n + " [";
    for (int64_t i = 0; i < t.dim(); ++i) s += (i ? "," : "") + std::to_string(t.size(i));
    got.push_back(s + "]");
  }
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(got[i], want[i]) << "entry " << i;
}

TEST(StateDict, VariantEntryCounts) {
  // Appendix B: separate SA 531 entries, no CaRT 391, shared 256/768 442.
  EXPECT_EQ(state_dict(*PrixModel(preset("prix-separate"))).size(), 531u);
  EXPECT_EQ(state_dict(*PrixModel(preset("prix-nocart"))).size(), 391u);
  EXPECT_EQ(state_dict(*PrixModel(preset("prix-sa256"))).size(), 442u);
}

TEST(Initialisation, SpecSection7Rules) {
  PrixModel m(preset("prix"));
  auto& l0 = *m->head_as<DiffusionTrajectoryHeadImpl>().diff_layers[0]->as<DiffDecoderLayerImpl>();
  EXPECT_EQ(l0.cross_bev_attention->attention_weights->weight.abs().sum().item<float>(), 0.f);
  EXPECT_EQ(l0.cross_bev_attention->attention_weights->bias.abs().sum().item<float>(), 0.f);
  EXPECT_EQ(l0.cross_bev_attention->output_proj->bias.abs().sum().item<float>(), 0.f);
  auto cls_bias = l0.plan_cls_branch[6]->as<torch::nn::LinearImpl>()->bias;
  EXPECT_NEAR(cls_bias.item<float>(), -4.59512, 1e-5);
  EXPECT_EQ(m->_backbone->shared_cart->pos_emb.abs().sum().item<float>(), 0.f);
  // Embeddings are N(0,1): the std of 257x256 samples is close to 1.
  EXPECT_NEAR(m->_keyval_embedding->weight.std().item<float>(), 1.0, 0.02);
  EXPECT_FALSE(m->head_as<DiffusionTrajectoryHeadImpl>().plan_anchor.requires_grad());
}

TEST(Forward, EveryPresetHasTheContractShapes) {
  for (std::string name : {"prix", "prix-sa256", "prix-sa768", "prix-separate", "prix-nocart", "prix-r50", "prix-mlp",
                           "prix-transformer", "prix-lstm", "prix-tiny"}) {
    auto cfg = preset(name);
    PrixModel m(cfg);
    m->eval();
    auto o = run(m, 2);
    const int64_t K = cfg.planner == "diffusion" ? cfg.num_anchors : 1;
    EXPECT_EQ(m->_trajectory_head->num_modes(), K) << name;
    EXPECT_EQ(o.trajectory.sizes(), (std::vector<int64_t>{2, 8, 3})) << name;
    EXPECT_EQ(o.trajectory_modes.sizes(), (std::vector<int64_t>{2, K, 8, 3})) << name;
    EXPECT_EQ(o.trajectory_scores.sizes(), (std::vector<int64_t>{2, K})) << name;
    EXPECT_EQ(o.agent_states.sizes(), (std::vector<int64_t>{2, 30, 5})) << name;
    EXPECT_EQ(o.agent_labels.sizes(), (std::vector<int64_t>{2, 30})) << name;
    EXPECT_EQ(o.bev_semantic_map.sizes(), (std::vector<int64_t>{2, 7, cfg.bev_h, cfg.bev_w})) << name;
    EXPECT_TRUE(torch::isfinite(o.trajectory).all().item<bool>()) << name;
    // heading in (-pi, pi), agent xy within +-32 m (tanh bounds)
    EXPECT_LE(o.trajectory.select(-1, 2).abs().max().item<float>(), (float)M_PI) << name;
    EXPECT_LE(o.agent_states.narrow(-1, 0, 2).abs().max().item<float>(), 32.f) << name;
  }
}

TEST(Forward, MainModelIntermediateShapesMatchSpecTable) {
  PrixModel m(preset("prix"));
  m->eval();
  torch::NoGradGuard g;
  auto e = m->encode(torch::rand({1, 3, 256, 1024}), torch::zeros({1, 8}));
  EXPECT_EQ(e.c5.sizes(), (std::vector<int64_t>{1, 512, 8, 32}));
  EXPECT_EQ(e.p3.sizes(), (std::vector<int64_t>{1, 64, 64, 64}));
  EXPECT_EQ(e.keyval.sizes(), (std::vector<int64_t>{1, 257, 256}));
  EXPECT_EQ(e.grid.sizes(), (std::vector<int64_t>{1, 256, 64, 64}));
  EXPECT_EQ(e.traj_query.sizes(), (std::vector<int64_t>{1, 1, 256}));
  EXPECT_EQ(e.agents_query.sizes(), (std::vector<int64_t>{1, 30, 256}));
}

TEST(Forward, OutputIsTheArgmaxModeOfTheLastLayer) {
  PrixModel m(preset("prix-tiny"));
  m->eval();
  auto o = run(m, 3);
  auto idx = o.trajectory_scores.argmax(-1);
  for (int b = 0; b < 3; ++b)
    EXPECT_TRUE(torch::equal(o.trajectory[b], o.trajectory_modes[b][idx[b].item<int64_t>()]));
}

TEST(Forward, DeterministicModeIsIdenticalTwiceAndEqualsExplicitZeroNoise) {
  PrixModel m(preset("prix"));
  m->eval();
  auto a = run(m, 1), b = run(m, 1);
  EXPECT_TRUE(torch::equal(a.trajectory, b.trajectory));
  EXPECT_TRUE(torch::equal(a.trajectory_modes, b.trajectory_modes));
  EXPECT_TRUE(torch::equal(a.bev_semantic_map, b.bev_semantic_map));
  torch::manual_seed(1);
  auto cam = torch::rand({1, 3, 256, 1024});
  auto st = torch::randn({1, 8});
  ForwardOptions o;
  o.noise_tensor = torch::zeros({1, 20, 8, 2});
  torch::NoGradGuard g;
  auto c = m->forward(cam, st, o);
  EXPECT_TRUE(torch::equal(a.trajectory_modes, c.trajectory_modes));
}

TEST(Forward, GaussianModeIsSeededAndDiffersFromZeroNoise) {
  PrixModel m(preset("prix-tiny"));
  m->eval();
  // Make the head depend on its input points so that noise matters.
  auto a = run(m, 1, NoiseMode::Gaussian, 5), b = run(m, 1, NoiseMode::Gaussian, 5), z = run(m, 1, NoiseMode::Zero, 5);
  EXPECT_TRUE(torch::equal(a.trajectory_modes, b.trajectory_modes));
  EXPECT_FALSE(torch::equal(a.trajectory_modes, z.trajectory_modes));
}

// The exact inference shortcuts stay exact at the official 2 denoising steps and at 1 and 4.
TEST(Forward, FastPathEqualsFaithfulPath) {
  TinyFrame f(2);
  torch::NoGradGuard g;
  for (int steps : {2, 1, 4}) {
    ForwardOptions plain, fast;
    plain.denoising_steps = fast.denoising_steps = steps;
    fast.fast.cache_value_proj = true;
    fast.fast.skip_last_ddim = true;
    auto a = f.m->forward(f.cam, f.st, plain), b = f.m->forward(f.cam, f.st, fast);
    EXPECT_TRUE(torch::allclose(a.trajectory, b.trajectory, 1e-6, 1e-6)) << steps;
    EXPECT_TRUE(torch::allclose(a.trajectory_modes, b.trajectory_modes, 1e-6, 1e-6)) << steps;
    EXPECT_TRUE(torch::allclose(a.trajectory_scores, b.trajectory_scores, 1e-6, 1e-6)) << steps;
  }
}

// DiffusionDrive's roll_timesteps: (np.arange(0, n) * (20 / n)).round()[::-1], numpy rounding
// half to even (n = 8: 17.5 -> 18, 12.5 -> 12).
TEST(DenoisingSteps, TimestepsFollowDiffusionDrivesFormula) {
  EXPECT_EQ(roll_timesteps(2), (std::vector<int64_t>{10, 0}));  // the official two steps
  EXPECT_EQ(roll_timesteps(1), (std::vector<int64_t>{0}));
  EXPECT_EQ(roll_timesteps(4), (std::vector<int64_t>{15, 10, 5, 0}));
  EXPECT_EQ(roll_timesteps(3), (std::vector<int64_t>{13, 7, 0}));
  EXPECT_EQ(roll_timesteps(8), (std::vector<int64_t>{18, 15, 12, 10, 8, 5, 2, 0}));
  EXPECT_THROW(roll_timesteps(0), std::invalid_argument);
  EXPECT_THROW(roll_timesteps(21), std::invalid_argument);
}

// The step count changes the plan (1 and 4 differ from the official 2) and the default is 2
// (that the shortcuts stay exact at 1 and 4 steps: Forward.FastPathEqualsFaithfulPath).
TEST(DenoisingSteps, StepCountChangesThePlan) {
  TinyFrame f(3);
  torch::NoGradGuard g;
  auto with = [&](int steps) {
    ForwardOptions o;
    o.denoising_steps = steps;
    return f.m->forward(f.cam, f.st, o);
  };
  const auto def = f.m->forward(f.cam, f.st, ForwardOptions{});
  EXPECT_TRUE(torch::equal(def.trajectory_modes, with(2).trajectory_modes));
  for (int steps : {1, 4})
    EXPECT_FALSE(torch::allclose(with(steps).trajectory_modes, def.trajectory_modes, 1e-5, 1e-5)) << steps;
}

// status_scale is a reparameterisation: with the factors folded into the first status layer's
// weight columns the model computes the same outputs (prix and the blind MLP), and the folded
// model is the official parameterisation again (no scale left).
TEST(StatusScale, FoldingIntoTheWeightsGivesTheSameOutputs) {
  for (const char* name : {"prix-tiny", "ego-status-mlp"}) {
    ModelConfig c = preset(name);
    c.status_scale = {1, 2, 0.5, 1, 0.1, 0.1, 3, 0.25};
    DrivingModel m = create_model(c);
    m->eval();
    torch::manual_seed(4);
    auto cam = torch::rand({2, 3, c.image_h, c.image_w});
    auto st = torch::randn({2, 8}) * 5;
    torch::NoGradGuard g;
    auto a = m->forward(cam, st);
    // By hand: scaling the input by s is the same as an unscaled model on s * status.
    ModelConfig plain = c;
    plain.status_scale.clear();
    DrivingModel u = create_model(plain);
    u->eval();
    auto src = m->named_parameters(), dst = u->named_parameters();
    for (auto& p : src) dst[p.key()].copy_(p.value());
    auto s = torch::tensor(std::vector<double>{1, 2, 0.5, 1, 0.1, 0.1, 3, 0.25}).to(torch::kFloat);
    auto b = u->forward(cam, st * s);
    EXPECT_TRUE(torch::allclose(a.trajectory, b.trajectory, 1e-5, 1e-5)) << name;
    m->fold_status_scale();
    EXPECT_TRUE(m->config().status_scale.empty());
    auto f = m->forward(cam, st);
    EXPECT_TRUE(torch::allclose(a.trajectory, f.trajectory, 1e-4, 1e-4)) << name;
    // A scale that is not all ones really changes the function of the same weights.
    auto n = u->forward(cam, st);
    EXPECT_FALSE(torch::allclose(a.trajectory, n.trajectory, 1e-3, 1e-3)) << name;
  }
}

TEST(StatusScale, ConfigRoundTripAndBadValues) {
  ModelConfig c = preset("prix-tiny");
  c.status_scale = {1, 1, 1, 1, 0.1, 0.1, 1, 1};
  ModelConfig r = model_config_from_yaml(c.to_yaml(), "round trip");
  EXPECT_EQ(r.status_scale, c.status_scale);
  EXPECT_EQ(preset("prix").to_yaml().find("status_scale"), std::string::npos);  // official: none
  ModelConfig unscaled = preset("prix-tiny");
  unscaled.status_scale.clear();
  const std::string base = unscaled.to_yaml();
  EXPECT_TRUE(model_config_from_yaml(base, "t").status_scale.empty());
  EXPECT_THROW(model_config_from_yaml(base + "status_scale: [1, 2]\n", "t"), ConfigError);
  EXPECT_THROW(model_config_from_yaml(base + "status_scale: [1, 1, 1, 1, 0, 1, 1, 1]\n", "t"), ConfigError);
  EXPECT_THROW(model_config_from_yaml(base + "status_scale: [1, 1, 1, 1, .nan, 1, 1, 1]\n", "t"), ConfigError);
  EXPECT_THROW(model_config_from_yaml(base + "status_scale: fast\n", "t"), ConfigError);
}

// planner_grid_range_m: a point (x, y) at range R samples the grid where (x, y) * 32 / R does at
// the official 32 m; outside the range it samples zeros (the layer passes its input through).
TEST(PlannerGridRange, PointsMapOntoTheGridByTheRange) {
  torch::manual_seed(3);
  GridSampleCrossBEVAttention wide(8, 4, 0.0, 64.0), official(8, 4, 0.0);
  EXPECT_EQ(official->range_m, 32.0);
  {
    torch::NoGradGuard g;
    auto src = wide->named_parameters();
    for (auto& p : official->named_parameters()) p.value().copy_(src[p.key()]);
    wide->attention_weights->weight.normal_();  // non-uniform point weights
    official->attention_weights->weight.copy_(wide->attention_weights->weight);
  }
  auto f = torch::randn({1, 3, 8}), value = torch::randn({1, 8, 6, 6});
  auto pts = torch::randn({1, 3, 4, 2}) * 20;
  torch::NoGradGuard g;
  EXPECT_TRUE(torch::allclose(wide(f, pts, value), official(f, pts / 2, value), 1e-5, 1e-6));
  auto far = torch::full({1, 3, 4, 2}, 0.0);
  far.select(-1, 0).fill_(50.0);  // 50 m ahead: inside 64 m, outside 32 m
  EXPECT_TRUE(torch::equal(official(f, far, value), f));
  EXPECT_GT((wide(f, far, value) - f).abs().max().item<float>(), 1e-3f);
  // Config: written only when not the official 32, read back, range-checked.
  ModelConfig c = preset("prix-tiny");
  EXPECT_EQ(c.to_yaml().find("planner_grid_range_m"), std::string::npos);
  c.planner_grid_range_m = 64;
  EXPECT_EQ(model_config_from_yaml(c.to_yaml(), "round trip").planner_grid_range_m, 64.0);
  PrixModel m(c);
  for (auto& l : *m->head_as<DiffusionTrajectoryHeadImpl>().diff_layers)
    EXPECT_EQ(l->as<DiffDecoderLayerImpl>()->cross_bev_attention->range_m, 64.0);
  EXPECT_THROW(model_config_from_yaml(preset("prix").to_yaml() + "planner_grid_range_m: 0\n", "t"), ConfigError);
}

TEST(Training, EveryTrainableParameterReceivesAGradient) {
  PrixModel m(preset("prix"));
  m->train();
  // timm's zero_init_last starts every block's last BN gamma at 0, which blocks the gradient of
  // the block's inner layers at step 0 exactly (as in any from-scratch timm ResNet). Set the
  // gammas to 1 (as in a pretrained encoder) so that the test checks the graph, not the init.
  {
    torch::NoGradGuard g;
    for (auto& p : m->named_parameters())
      if (p.key().find(".bn") != std::string::npos && p.key().find(".weight") != std::string::npos) p.value().fill_(1.0);
  }
  torch::manual_seed(0);
  auto o = m->forward(torch::rand({2, 3, 256, 1024}), torch::randn({2, 8}));
  ASSERT_EQ(o.layer_trajectories.size(), 2u);
  ASSERT_EQ(o.layer_scores.size(), 2u);
  EXPECT_EQ(o.layer_trajectories[0].sizes(), (std::vector<int64_t>{2, 20, 8, 3}));
  torch::Tensor loss = o.agent_states.abs().mean() + o.agent_labels.mean() + o.bev_semantic_map.abs().mean();
  for (size_t i = 0; i < 2; ++i) loss = loss + o.layer_trajectories[i].abs().mean() + o.layer_scores[i].mean();
  loss.backward();
  int missing = 0;
  for (auto& p : m->named_parameters()) {
    if (!p.value().requires_grad()) continue;
    if (!p.value().grad().defined() || p.value().grad().abs().sum().item<double>() == 0.0) {
      ++missing;
      ADD_FAILURE() << "no gradient: " << p.key();
    }
  }
  EXPECT_EQ(missing, 0);
}

TEST(Training, InjectedTimestepsAndNoiseAreReproducible) {
  PrixModel m(preset("prix-tiny"));
  m->train();
  torch::manual_seed(9);
  auto cam = torch::rand({2, 3, 128, 512});
  auto st = torch::randn({2, 8});
  ForwardOptions o;
  o.timesteps = torch::tensor({3, 40}, torch::kLong);
  o.noise_tensor = torch::randn({2, 20, 8, 2});
  // Dropout draws randomness too: compare with dropout off.
  prix::test_support::disable_dropout(*m);
  auto a = m->forward(cam, st, o), b = m->forward(cam, st, o);
  EXPECT_TRUE(torch::equal(a.layer_trajectories[1], b.layer_trajectories[1]));
}

TEST(Weights, SaveLoadRoundTripIsBitExact) {
  auto cfg = preset("prix");
  torch::manual_seed(1);
  PrixModel a(cfg);
  const std::string p = tmp_path("roundtrip.safetensors");
  save_weights(p, *a, cfg, {{"seed", "1"}});
  torch::manual_seed(2);
  PrixModel b(cfg);
  std::map<std::string, std::string> md;
  load_weights(p, *b, &md);
  EXPECT_EQ(md["format"], kWeightsFormat);
  EXPECT_EQ(model_config_from_yaml(md["model_config"], "meta").cart_dim, 512);
  auto sa = state_dict(*a), sb = state_dict(*b);
  ASSERT_EQ(sa.size(), sb.size());
  for (size_t i = 0; i < sa.size(); ++i) EXPECT_TRUE(torch::equal(sa[i].second, sb[i].second)) << sa[i].first;
  a->eval(), b->eval();
  EXPECT_TRUE(torch::equal(run(a, 1).trajectory, run(b, 1).trajectory));
}

TEST(Weights, LightningPrefixesAreStripped) {
  auto cfg = preset("prix-tiny");
  PrixModel a(cfg), b(cfg);
  NamedTensors t;
  for (auto& [n, v] : state_dict(*a)) t.emplace_back("agent._transfuser_model." + n, v);
  load_state_dict(*b, t, "test");
  EXPECT_TRUE(torch::equal(a->_keyval_embedding->weight, b->_keyval_embedding->weight));
}

TEST(Weights, BadFilesGiveClearErrors) {
  auto cfg = preset("prix-tiny");
  PrixModel m(cfg);
  const std::string good = tmp_path("good.safetensors");
  save_weights(good, *m, cfg);
  const std::string bytes = read_file(good);
  auto expect_error = [&](const std::string& path, const std::string& needle) {
    try {
      load_weights(path, *m);
      ADD_FAILURE() << "no error for " << path;
    } catch (const prix::Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << "error must name the file: " << e.what();
    }
  };
  const std::string trunc = tmp_path("trunc.safetensors");
  write_file_atomic(trunc, bytes.substr(0, bytes.size() / 2));
  expect_error(trunc, "truncated");
  const std::string tiny = tmp_path("tiny.safetensors");
  write_file_atomic(tiny, bytes.substr(0, 5));
  expect_error(tiny, "not a safetensors file");
  expect_error(tmp_path("does-not-exist.safetensors"), "no such file");
  // Wrong shapes: weights of another preset.
  auto other = preset("prix");
  PrixModel big(other);
  const std::string wrong = tmp_path("wrong.safetensors");
  save_weights(wrong, *big, other);
  expect_error(wrong, "shape mismatch");
  // Missing keys: drop the anchors.
  NamedTensors t;
  for (auto& [n, v] : state_dict(*m))
    if (n != "_trajectory_head.plan_anchor") t.emplace_back(n, v);
  const std::string missing = tmp_path("missing.safetensors");
  save_tensors(missing, t);
  expect_error(missing, "missing key '_trajectory_head.plan_anchor'");
}

// The planner heads are one interface, chosen by name: every registered name is a config value
// the loader accepts and builds its own class under `_trajectory_head`; an unknown one names the
// known ones.
TEST(PlannerHeads, RegistryBuildsEachHeadByConfigName) {
  EXPECT_EQ(planner_head_names(), (std::vector<std::string>{"diffusion", "mlp", "transformer", "lstm"}));
  for (auto& name : planner_head_names()) {
    ModelConfig c = preset("prix-tiny");
    c.planner = name;
    EXPECT_EQ(model_config_from_yaml(c.to_yaml(), "t").planner, name);
    PrixModel m(c);
    PlannerHead& h = *m->_trajectory_head;
    const bool diffusion = name == "diffusion";
    EXPECT_EQ(diffusion, h.as<DiffusionTrajectoryHeadImpl>() != nullptr) << name;
    EXPECT_EQ(name == "mlp", h.as<MlpPlannerHeadImpl>() != nullptr) << name;
    EXPECT_EQ(name == "transformer", h.as<TransformerPlannerHeadImpl>() != nullptr) << name;
    EXPECT_EQ(name == "lstm", h.as<LstmPlannerHeadImpl>() != nullptr) << name;
    EXPECT_EQ(h.num_modes(), diffusion ? c.num_anchors : 1) << name;
    EXPECT_EQ(h.anchors().defined(), diffusion) << name;
    EXPECT_EQ(m->anchors().defined(), diffusion) << name;
    EXPECT_EQ(m->uses_diffusion_timesteps(), diffusion) << name;
    EXPECT_TRUE(m->reads_camera());
    int64_t under_head = 0;
    for (auto& [k, t] : state_dict(*m))
      if (k.rfind("_trajectory_head.", 0) == 0) under_head += t.numel();
    EXPECT_EQ(under_head, count_parameters(h)) << name;
    if (diffusion) {
      auto a = h.anchors() + 1;
      m->set_anchors(a);
      EXPECT_TRUE(torch::equal(m->anchors(), a));
      EXPECT_THROW(m->set_anchors(torch::zeros({3, 8, 2})), c10::Error);
    } else {
      EXPECT_THROW(m->set_anchors(torch::zeros({20, 8, 2})), prix::Error) << name;
      EXPECT_THROW(m->head_as<DiffusionTrajectoryHeadImpl>(), c10::Error) << name;
    }
  }
  try {
    make_planner_head("gru", preset("prix-tiny"));
    ADD_FAILURE() << "no error for an unknown head";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'gru'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("diffusion, mlp, transformer, lstm"), std::string::npos) << e.what();
  }
}

// The ego-status MLP is its own model, not a branch of PRIX: create_model picks the class from
// `architecture`, its weights keep NAVSIM's `_mlp.*` names, and it says it reads no camera.
TEST(Architectures, CreateModelPicksTheClassAndTheBlindMlpKeepsItsNames) {
  EXPECT_EQ(architecture_names(), (std::vector<std::string>{"prix", "ego_status_mlp"}));
  DrivingModel p = create_model(preset("prix-tiny"));
  EXPECT_NE(p->as<PrixModelImpl>(), nullptr);
  EXPECT_TRUE(p->reads_camera());

  const ModelConfig c = preset("ego-status-mlp");
  DrivingModel m = create_model(c);
  ASSERT_NE(m->as<EgoStatusMlpImpl>(), nullptr);
  EXPECT_EQ(m->as<PrixModelImpl>(), nullptr);
  EXPECT_FALSE(m->reads_camera());
  EXPECT_FALSE(m->anchors().defined());
  EXPECT_FALSE(m->uses_diffusion_timesteps());
  EXPECT_THROW(m->set_anchors(torch::zeros({20, 8, 2})), prix::Error);
  EXPECT_EQ(count_parameters(*m), 542232);
  std::vector<std::string> names;
  for (auto& [k, t] : state_dict(*m)) names.push_back(k);
  EXPECT_EQ(names, (std::vector<std::string>{"_mlp.0.weight", "_mlp.0.bias", "_mlp.2.weight", "_mlp.2.bias", "_mlp.4.weight",
                                             "_mlp.4.bias", "_mlp.6.weight", "_mlp.6.bias"}));
  m->eval();
  torch::NoGradGuard g;
  auto st = torch::randn({2, 8});
  auto o = m->forward(torch::zeros({2, 3, 1, 1}), st);  // the camera is not read
  EXPECT_EQ(o.trajectory.sizes(), (std::vector<int64_t>{2, 8, 3}));
  EXPECT_EQ(o.trajectory_modes.sizes(), (std::vector<int64_t>{2, 1, 8, 3}));
  EXPECT_TRUE(torch::equal(o.trajectory_scores, torch::zeros({2, 1})));
  EXPECT_FALSE(o.agent_states.defined());
  EXPECT_TRUE(torch::equal(o.trajectory.flatten(1), m->as<EgoStatusMlpImpl>()->_mlp->forward(st)));
  EXPECT_THROW(m->forward(torch::Tensor(), torch::zeros({2, 7})), c10::Error);

  // Each class takes only its own architecture; an unknown one lists the known ones.
  EXPECT_THROW(PrixModel{c}, ConfigError);
  EXPECT_THROW(EgoStatusMlp{preset("prix-tiny")}, ConfigError);
  ModelConfig bad = c;
  bad.architecture = "transfuser";
  try {
    create_model(bad);
    ADD_FAILURE() << "no error for an unknown architecture";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("prix, ego_status_mlp"), std::string::npos) << e.what();
  }
}
