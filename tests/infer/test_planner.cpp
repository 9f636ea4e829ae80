// Every runtime optimisation gives the plain eval-mode model's result (deterministic mode).
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <torch/torch.h>

#include "prix/infer/batch_predict.h"
#include "prix/infer/flops.h"
#include "prix/infer/planner.h"
#include "prix/model/prix_model.h"
#include "prix/model/weights.h"

using namespace prix;

namespace {
model::ModelConfig preset(const std::string& n) {
  return model::load_model_config(std::string(PRIX_SOURCE_DIR) + "/configs/model/" + n + ".yaml");
}
// Two models with identical (random, non-trivial) weights: BN statistics and gammas perturbed
// so that folding really has something to fold.
model::DrivingModel make(const model::ModelConfig& cfg, uint64_t seed) {
  torch::manual_seed(seed);
  model::DrivingModel m = model::create_model(cfg);
  torch::NoGradGuard g;
  for (auto& kv : m->named_buffers())
    if (kv.key().find("running_var") != std::string::npos) kv.value().uniform_(0.5, 2.0);
    else if (kv.key().find("running_mean") != std::string::npos) kv.value().uniform_(-0.2, 0.2);
  for (auto& kv : m->named_parameters())
    if (kv.key().find(".bn") != std::string::npos || kv.key().find("downsample.1") != std::string::npos)
      kv.value().uniform_(0.5, 1.5);
  return m;
}
model::DrivingModel clone(const model::DrivingModel& src) {
  model::DrivingModel m = model::create_model(src->config());
  model::load_state_dict(*m, model::state_dict(*src), "clone");
  return m;
}
struct Case {
  const char* name;
  void (*set)(infer::PlannerOptions&);
};
}  // namespace

TEST(Planner, EachOptimisationMatchesTheFaithfulModel) {
  auto cfg = preset("prix-tiny");
  auto base = make(cfg, 4);
  torch::manual_seed(11);
  auto cam = torch::rand({2, 3, cfg.image_h, cfg.image_w});
  auto st = torch::randn({2, 8});
  infer::Planner ref(clone(base), infer::PlannerOptions::faithful());
  auto want = ref.plan(cam, st);
  std::vector<Case> cases = {
      {"fold_batchnorm", [](infer::PlannerOptions& o) { o.fold_batchnorm = true; }},
      {"inference_mode", [](infer::PlannerOptions& o) { o.inference_mode = true; }},
      {"cache_value_proj", [](infer::PlannerOptions& o) { o.cache_value_proj = true; }},
      {"skip_last_ddim", [](infer::PlannerOptions& o) { o.skip_last_ddim = true; }},
      {"no_aux_heads", [](infer::PlannerOptions& o) { o.aux_heads = false; }},
      {"all (default runtime)", [](infer::PlannerOptions& o) { o = infer::PlannerOptions(); }},
  };
  for (auto& c : cases) {
    auto o = infer::PlannerOptions::faithful();
    c.set(o);
    infer::Planner p(clone(base), o);
    auto got = p.plan(cam, st);
    EXPECT_TRUE(torch::allclose(got.trajectory, want.trajectory, 1e-4, 1e-4))
        << c.name << ": max diff " << (got.trajectory - want.trajectory).abs().max().item<float>();
    EXPECT_TRUE(torch::allclose(got.scores, want.scores, 1e-4, 1e-4)) << c.name;
    if (o.aux_heads) {
      EXPECT_TRUE(torch::allclose(got.bev_semantic_map, want.bev_semantic_map, 1e-4, 1e-4)) << c.name;
    } else {
      EXPECT_FALSE(got.bev_semantic_map.defined()) << c.name;
    }
  }
}

TEST(Planner, MainModelOptimisedRuntimeMatchesFaithful) {
  auto cfg = preset("prix");
  auto base = make(cfg, 5);
  torch::manual_seed(12);
  auto cam = torch::rand({1, 3, 256, 1024});
  auto st = torch::tensor({{0.f, 1.f, 0.f, 0.f, 7.5f, 0.1f, 0.3f, 0.f}});
  auto want = infer::Planner(clone(base), infer::PlannerOptions::faithful()).plan(cam, st);
  auto got = infer::Planner(clone(base), infer::PlannerOptions()).plan(cam, st);
  EXPECT_TRUE(torch::allclose(got.trajectory, want.trajectory, 1e-4, 1e-4))
      << (got.trajectory - want.trajectory).abs().max().item<float>();
}

namespace {
bool cpu_has_native_bf16() {
  std::ifstream f("/proc/cpuinfo");
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return text.find("avx512_bf16") != std::string::npos || text.find("amx_bf16") != std::string::npos;
}
}  // namespace

// Mixed precision on CPU (autocast bf16, e.g. `prix bench --precision bf16`): every preset with
// a different head runs, and the plan stays close to the float32 plan of the same weights.
TEST(Planner, Bf16OnCpuRunsAndStaysCloseToFloat32) {
  for (const char* name : {"prix-tiny", "prix-mlp", "ego-status-mlp"}) {
    auto cfg = preset(name);
    auto base = make(cfg, 6);
    torch::manual_seed(13);
    auto cam = torch::rand({2, 3, cfg.image_h, cfg.image_w});
    auto st = torch::tensor({{0.f, 1.f, 0.f, 0.f, 7.5f, 0.f, 0.3f, 0.2f}, {1.f, 0.f, 0.f, 0.f, 3.f, 0.f, -1.f, 0.f}});
    auto want = infer::Planner(clone(base), infer::PlannerOptions()).plan(cam, st);
    auto o = infer::PlannerOptions();
    o.precision = "bf16";
    auto got = infer::Planner(clone(base), o).plan(cam, st);
    ASSERT_EQ(got.trajectory.scalar_type(), torch::kFloat) << name;
    // All modes, not the argmax one: near-tied scores of random weights may flip the choice.
    const float scale = want.modes.abs().max().item<float>();
    const float diff = (got.modes - want.modes).abs().max().item<float>();
    // With AVX-512 BF16 the products are computed in bf16 with float32 accumulation; without it
    // (e.g. AMD EPYC without AVX-512 here) LibTorch's fallback kernels round more often, and the
    // MLP head's 0.33 m of 1.6 m was measured: the bound follows the CPU.
    const float rel = cpu_has_native_bf16() ? 0.05f : 0.25f;
    EXPECT_LT(diff, rel * scale + 0.05f) << name << ": max diff " << diff << " of " << scale;
  }
}

TEST(Planner, BadInputsAreRejected) {
  auto cfg = preset("prix-tiny");
  model::PrixModel m(cfg);
  infer::Planner p(m, infer::PlannerOptions{});
  EXPECT_THROW(p.plan(torch::rand({1, 3, 64, 64}), torch::zeros({1, 8})), c10::Error);
  EXPECT_THROW(p.plan(torch::rand({1, 3, cfg.image_h, cfg.image_w}), torch::zeros({1, 7})), c10::Error);
  auto o = infer::PlannerOptions();
  o.precision = "fp16";
  EXPECT_THROW(infer::Planner(model::PrixModel(cfg), o), std::exception);
}

TEST(Flops, ResNetEncoderMatchesPublishedFigures) {
  // torchvision's model card: ResNet-34 3.66 GFLOPS, ResNet-50 4.09, ResNet-18 1.81 at 224x224,
  // counted as multiply-adds (the fc layer adds < 0.1%). We count 2 FLOPs per multiply-add.
  EXPECT_NEAR(infer::resnet_encoder_flops("resnet34", 64, 224, 224) / 2e9, 3.66, 0.02);
  EXPECT_NEAR(infer::resnet_encoder_flops("resnet50", 64, 224, 224) / 2e9, 4.09, 0.02);
  EXPECT_NEAR(infer::resnet_encoder_flops("resnet18", 64, 224, 224) / 2e9, 1.81, 0.02);
}

TEST(Flops, ValueProjectionCacheSavesExactlyOneConvPerLayer) {
  auto cfg = preset("prix");
  const double per_step = infer::count_flops(cfg, 1, false, false).total();
  const double cached = infer::count_flops(cfg, 1, true, false).total();
  EXPECT_DOUBLE_EQ(per_step - cached, 2.0 * (2.0 * 256 * 256 * 9 * 64 * 64));
  EXPECT_DOUBLE_EQ(infer::count_flops(cfg, 4, true, false).total(), 4 * cached);
}

TEST(FeatureSpec, OnlyTheCameraSampledDiffusionHeadNeedsTheFrontRig) {
  // prix-tiny's diffusion head projects plan points through the NAVSIM front rig, so its features
  // refuse nuScenes' panorama; the official preset and the heads that pool the grid do not.
  EXPECT_TRUE(infer::feature_spec_for(preset("prix-tiny")).three_camera_stitch_only);
  EXPECT_FALSE(infer::feature_spec_for(preset("prix")).three_camera_stitch_only);
  auto mlp = preset("prix-tiny");
  mlp.planner = "mlp";
  EXPECT_FALSE(infer::feature_spec_for(mlp).three_camera_stitch_only);
}
