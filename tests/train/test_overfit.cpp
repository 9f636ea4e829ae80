// Overfitting 8 world scenes (real features and targets through the official builders) drives
// the total loss down by 90%: losses, gradients, optimiser and data agree on what "learn" means.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "prix/data/loader.h"
#include "prix/infer/batch_predict.h"
#include "prix/model/prix_model.h"
#include "prix/train/losses.h"
#include "prix/train/optim.h"
#include "../common/no_dropout.h"
#include "prix/data/source_spec.h"
#include "../common/scratch.h"

using namespace prix;
namespace fs = std::filesystem;

TEST(Overfit, EightScenesLossDropsByNinetyPercent) {
  const fs::path dir = fs::path(prix::test_support::scratch_path("overfit_world"));
  fs::remove_all(dir);
  const std::string cmd = std::string(PRIX_BINARY) + " world generate --no-progress --config " PRIX_SOURCE_DIR
                          "/configs/world/default.yaml --scenes 12 --seed 3 --out " + dir.string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  // prix-tiny made smaller still (same modules) so the test takes seconds.
  auto cfg = model::load_model_config(std::string(PRIX_SOURCE_DIR) + "/configs/model/prix-tiny.yaml");
  cfg.image_h = 64, cfg.image_w = 256, cfg.cart_pool_h = 2, cfg.cart_pool_w = 8, cfg.grid_h = cfg.grid_w = 16;
  cfg.bev_h = 32, cfg.bev_w = 64;
  data::SceneDataset ds(data::open_scene_source(dir.string()), "train", infer::feature_spec_for(cfg), true);
  ASSERT_GE(ds.size(), 8u);
  auto batch = ds.collate({0, 1, 2, 3, 4, 5, 6, 7}, 2);
  torch::manual_seed(0);
  model::PrixModel m(cfg);
  m->train();
  prix::test_support::disable_dropout(*m);  // a fixed function to fit
  train::OptimConfig oc;
  oc.lr = 3e-3;
  train::ScheduleConfig sc;
  sc.type = "constant";
  train::TrainOptimizer opt(*m, oc, sc, 1);
  train::LossConfig lc;
  model::ForwardOptions fo;  // noise-free diffusion input: the regression target is fixed
  fo.timesteps = torch::zeros({8}, torch::kLong);
  fo.noise_tensor = torch::zeros({8, cfg.num_anchors, cfg.num_poses, 2});
  double first = 0, last = 0;
  // ~120 steps without the preset's status_scale, ~160 with it (speed /10 starts the fit of the
  // eight speeds slower); the budget leaves room for both.
  for (int step = 0; step < 300; ++step) {
    auto out = m->forward(batch.camera, batch.status, fo);
    auto terms = train::compute_losses(out, batch.targets, m->anchors(), lc);
    terms.total.backward();
    opt.step_micro();
    if (step == 0) first = terms.total.item<double>();
    last = terms.total.item<double>();
    if (last < 0.1 * first) break;
  }
  EXPECT_LT(last, 0.1 * first) << "first " << first << " last " << last;

  // The oracle-mode diagnostic (`prix eval --oracle-mode`) plans with the mode nearest to the
  // expert: scene by scene it is never farther from the expert than the top-scoring mode.
  infer::PredictOptions po;
  po.progress = false;
  po.workers = 1;
  const auto scored = infer::predict_dataset(m, ds, po);
  po.oracle_mode = true;
  const auto oracle = infer::predict_dataset(m, ds, po);
  std::vector<size_t> all(ds.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  const auto full = ds.collate(all, 2);
  auto gt = full.targets.trajectory.to(torch::kDouble);
  auto ade = [&](size_t i, const std::vector<geom::Pose2>& poses) {
    double sum = 0;
    for (size_t t = 0; t < poses.size(); ++t)
      sum += std::hypot(poses[t].x - gt[i][t][0].item<double>(), poses[t].y - gt[i][t][1].item<double>());
    return sum / poses.size();
  };
  ASSERT_EQ(oracle.size(), ds.size());
  for (size_t i = 0; i < all.size(); ++i)
    EXPECT_LE(ade(i, oracle.at(full.tokens[i])), ade(i, scored.at(full.tokens[i])) + 1e-6) << full.tokens[i];
  fs::remove_all(dir);
}
