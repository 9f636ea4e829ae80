// Data-parallel training that trains like one process (issue 14, item 3): prix-tiny with 2 ranks
// x batch 4 against 1 process x batch 8 on the same NAVSIM-fixture scenes, same seed, 4 steps
// over 2 epochs. Per-sample random streams give every sample the same timestep, noise and
// dropout masks at any world size; SyncBN gives BatchNorm the statistics of the whole global
// batch; the agent box loss is divided by the global box count. With all three the losses and
// weights agree to float rounding. Without SyncBN they cannot: each rank normalises by the
// statistics of its own 4 samples (the first loss already differs).
//
// The recipe is tiny.yaml with AdamW's eps 1 and lr 0.01, i.e. an update ~lr·gradient. With the
// default eps 1e-8 Adam's first steps move every weight by ±lr whatever the gradient's size, so
// gradient elements at rounding level (the zero-initialised residual BN gains, the key biases of
// attention) flip sign between any two summation orders and the runs drift apart by ~lr per step
// — one process with a BatchNorm of other rounding does the same. The smooth update shows what
// the test is about: the gradients are the same.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <torch/torch.h>

#include "../common/navsim_fixture.h"
#include "../common/run_command.h"
#include "prix/torchutil/tensor_io.h"

namespace {
namespace fs = std::filesystem;
using prix::test_support::navsim_fixture_dir;
using prix::test_support::run_command;

int free_port() { return 40000 + static_cast<int>(::getpid() % 20000); }

std::string read_text(const std::string& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Replaces the whole line that starts with `key` (e.g. "  lr:"), whatever its value in the recipe.
void replace_line(std::string& s, const std::string& key, const std::string& to) {
  size_t at = s.compare(0, key.size(), key) == 0 ? 0 : s.find("\n" + key);
  ASSERT_NE(at, std::string::npos) << key;
  if (s[at] == '\n') ++at;
  const size_t end = s.find('\n', at);
  s.replace(at, (end == std::string::npos ? s.size() : end) - at, to);
}

// tiny.yaml with the given per-process batch, 2 steps per epoch, a loss row every step, no
// validation, the smooth update above; sync_batchnorm as given.
std::string recipe(const std::string& dir, int batch, bool sync_bn, const std::string& extra = "") {
  std::string y = read_text(std::string(PRIX_SOURCE_DIR) + "/configs/train/tiny.yaml");
  if (!extra.empty()) {  // mirrored samples and scaled training noise (data.mirror_probability, diffusion_noise_scale)
    replace_line(y, "data:", "data:\n  mirror_probability: 0.5");
    replace_line(y, "diffusion_t_max:", "diffusion_t_max: 11\ndiffusion_noise_scale: 0.5");
  }
  replace_line(y, "batch_size:", "batch_size: " + std::to_string(batch));
  replace_line(y, "val_every_epochs:", "val_every_epochs: 0");
  replace_line(y, "max_steps_per_epoch:", "max_steps_per_epoch: 2");
  replace_line(y, "  lr:", "  lr: 0.01");
  replace_line(y, "  eps:", "  eps: 1.0");
  replace_line(y, "log_every_steps:", "log_every_steps: 1");
  replace_line(y, "sync_batchnorm:", std::string("sync_batchnorm: ") + (sync_bn ? "true" : "false"));
  const std::string p = dir + "/recipe_b" + std::to_string(batch) + (sync_bn ? "_sync" : "") + extra + ".yaml";
  fs::create_directories(dir);
  std::ofstream(p) << y;
  return p;
}

std::string train_cmd(const std::string& recipe_path, const std::string& out) {
  const std::string f = navsim_fixture_dir();
  return std::string(PRIX_BINARY) + " train --model prix-tiny --train " + recipe_path + " --data 'navsim:" + f +
         ",split=mini,filter=" + f + "/filters/all_interval1.yaml' --train-split all_interval1 --val-split all_interval1" +
         " --epochs 2 --threads 1 --dist-timeout 120 --out " + out;
}

// Runs ranks 0 and 1 of a 2-process job at once; both must succeed.
void run_two_ranks(const std::string& cmd, int port, const std::string& dir) {
  fs::create_directories(dir);
  auto env = [&](int r) {
    return "WORLD_SIZE=2 RANK=" + std::to_string(r) + " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " ";
  };
  const std::string sh = "(" + env(1) + cmd + " > " + dir + "/r1.log 2>&1; echo $? > " + dir + "/r1.rc) & " + env(0) +
                         cmd + " > " + dir + "/r0.log 2>&1; echo $? > " + dir + "/r0.rc; wait";
  run_command(sh);
  ASSERT_EQ(read_text(dir + "/r0.rc"), "0\n") << read_text(dir + "/r0.log");
  ASSERT_EQ(read_text(dir + "/r1.rc"), "0\n") << read_text(dir + "/r1.log");
}

std::map<std::string, torch::Tensor> weights(const std::string& run) {
  std::map<std::string, torch::Tensor> m;
  for (auto& [n, t] : prix::load_tensors(run + "/checkpoints/final.safetensors")) m[n] = t.to(torch::kDouble);
  return m;
}

// Column "loss" of metrics.csv, one value per optimizer step.
std::vector<double> losses(const std::string& run) {
  std::istringstream in(read_text(run + "/metrics.csv"));
  std::string line;
  std::getline(in, line);
  int col = 0;
  {
    std::istringstream h(line);
    std::string c;
    for (int i = 0; std::getline(h, c, ','); ++i)
      if (c == "loss") col = i;
  }
  std::vector<double> v;
  while (std::getline(in, line)) {
    std::istringstream r(line);
    std::string c;
    for (int i = 0; std::getline(r, c, ','); ++i)
      if (i == col) v.push_back(std::stod(c));
  }
  return v;
}

struct Diff {
  double max_abs = 0;     // over every tensor element
  std::string where;      // the tensor holding it
  double max_moved = 0;   // the largest change of any weight during training (scale)
};
Diff compare(const std::map<std::string, torch::Tensor>& a, const std::map<std::string, torch::Tensor>& b,
             const std::string& filter = "") {
  Diff d;
  EXPECT_EQ(a.size(), b.size());
  for (auto& [n, t] : a) {
    if (!filter.empty() && n.find(filter) == std::string::npos) continue;
    auto it = b.find(n);
    if (it == b.end()) {
      ADD_FAILURE() << n << " missing";
      continue;
    }
    // Trained parameters only (running statistics are compared on their own).
    if (n.find("num_batches_tracked") != std::string::npos || n.find("running_") != std::string::npos) continue;
    const double m = (t - it->second).abs().max().item<double>();
    if (m > d.max_abs) d.max_abs = m, d.where = n;
  }
  return d;
}

TEST(DistributedEquivalence, TwoRanksOfHalfBatchTrainAsOneProcess) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-dist-equiv";
  fs::remove_all(dir);
  const std::string single = dir + "/single", synced = dir + "/two_sync", plain = dir + "/two_plain";
  {
    auto r = run_command(train_cmd(recipe(dir, 8, false), single));
    ASSERT_EQ(r.code, 0) << r.out;
  }
  run_two_ranks(train_cmd(recipe(dir, 4, true), synced), free_port(), dir + "/logs_sync");
  if (HasFatalFailure()) return;
  run_two_ranks(train_cmd(recipe(dir, 4, false), plain), free_port() + 1, dir + "/logs_plain");
  if (HasFatalFailure()) return;

  const auto w1 = weights(single), ws = weights(synced), wp = weights(plain);
  const auto l1 = losses(single), ls = losses(synced), lp = losses(plain);
  ASSERT_EQ(l1.size(), 4u);
  ASSERT_EQ(ls.size(), 4u);
  ASSERT_EQ(lp.size(), 4u);
  // The scale: how far the 4 steps moved the weights (the first epoch's weights vs the last).
  std::map<std::string, torch::Tensor> w_epoch1;
  for (auto& [n, t] : prix::load_tensors(single + "/checkpoints/epoch_001.safetensors")) w_epoch1[n] = t.to(torch::kDouble);
  const Diff moved = compare(w1, w_epoch1);
  ASSERT_GT(moved.max_abs, 1e-3);

  // SyncBN + per-sample streams + global box divisor: the same training to float rounding (the
  // mean over 2 ranks sums in another order than one process's batch).
  for (size_t i = 0; i < l1.size(); ++i) EXPECT_NEAR(ls[i], l1[i], 2e-5 * std::abs(l1[i])) << "step " << i + 1;
  const Diff ds = compare(w1, ws);
  EXPECT_LT(ds.max_abs, 1e-2 * moved.max_abs) << "largest weight difference in " << ds.where;

  // Without SyncBN: another first loss (per-rank batch statistics) and weights further apart.
  EXPECT_GT(std::abs(lp[0] - l1[0]), 1e-2);
  const Diff dp = compare(w1, wp);
  EXPECT_GT(dp.max_abs, 3 * ds.max_abs) << "largest in " << dp.where;
  // BatchNorm running statistics: with SyncBN those of the whole batch (up to the unbiased
  // variance's rounding); without, the saved ones are the mean of the ranks' own, which for
  // running_var is not one process's (the mean of half-batch variances lacks the between-half
  // part).
  auto stats_rel = [&](const std::map<std::string, torch::Tensor>& w) {
    double worst = 0;
    for (auto& [n, t] : w1)
      if (n.find("running_") != std::string::npos)
        worst = std::max(worst, ((t - w.at(n)).abs().max() / t.abs().max().clamp_min(1e-12)).item<double>());
    return worst;
  };
  const double rs = stats_rel(ws), rp = stats_rel(wp);
  EXPECT_LT(rs, 5e-4);
  EXPECT_GT(rp, 10 * rs);
  std::cout << "running statistics, largest relative difference: SyncBN " << rs << ", rank mean " << rp << "\n";
  std::cout << "2 x 4 vs 1 x 8, 4 steps (weights moved up to " << moved.max_abs << "): max |dw| with SyncBN " << ds.max_abs
            << " (" << ds.where << "), without " << dp.max_abs << " (" << dp.where << "); losses";
  for (size_t i = 0; i < l1.size(); ++i) std::cout << " " << l1[i] << "/" << ls[i] << "/" << lp[i];
  std::cout << "\n";
}

// The mirror augmentation and the training noise's scale are drawn per sample too: 2 ranks x 4
// with SyncBN still train as 1 process x 8, and both change the training (other losses than the
// recipe without them).
TEST(DistributedEquivalence, MirrorsAndScaledNoiseAreTheSameAtAnyWorldSize) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/test-dist-equiv-mirror";
  fs::remove_all(dir);
  const std::string plain = dir + "/single_plain", single = dir + "/single", synced = dir + "/two_sync";
  for (auto [r, out] : {std::pair{recipe(dir, 8, false), plain}, std::pair{recipe(dir, 8, false, "_mirror"), single}}) {
    auto res = run_command(train_cmd(r, out));
    ASSERT_EQ(res.code, 0) << res.out;
  }
  ASSERT_NE(read_text(single + "/train_config.yaml").find("mirror_probability: 0.5"), std::string::npos);
  run_two_ranks(train_cmd(recipe(dir, 4, true, "_mirror"), synced), free_port() + 2, dir + "/logs_sync");
  if (HasFatalFailure()) return;
  const auto lp = losses(plain), l1 = losses(single), ls = losses(synced);
  ASSERT_EQ(l1.size(), 4u);
  ASSERT_EQ(ls.size(), 4u);
  ASSERT_EQ(lp.size(), 4u);
  for (size_t i = 0; i < l1.size(); ++i) EXPECT_NEAR(ls[i], l1[i], 2e-5 * std::abs(l1[i])) << "step " << i + 1;
  EXPECT_GT(std::abs(lp[0] - l1[0]), 1e-3 * std::abs(lp[0]));
  const Diff moved = compare(weights(single), weights(plain));
  EXPECT_GT(moved.max_abs, 1e-4);
}

}  // namespace
