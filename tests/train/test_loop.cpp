// Resume after kill -9: a child process (this binary, filter LoopWorker.KilledRun) trains and
// SIGKILLs itself mid-epoch; the parent resumes from the run folder and must end with exactly
// the weights of an uninterrupted run.
#include <gtest/gtest.h>

#include <sstream>
#include <signal.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "prix/core/error.h"
#include "prix/train/checkpoint.h"
#include "prix/train/loop.h"

using namespace prix::train;

namespace {

struct ToyImpl : torch::nn::Module {
  torch::nn::Linear a{nullptr}, b{nullptr};
  torch::nn::Dropout drop{nullptr};
  ToyImpl() {
    a = register_module("a", torch::nn::Linear(3, 6));
    drop = register_module("drop", torch::nn::Dropout(0.2));
    b = register_module("b", torch::nn::Linear(6, 1));
  }
  torch::Tensor forward(const torch::Tensor& x) { return b(drop(torch::relu(a(x)))); }
};
TORCH_MODULE(Toy);

constexpr int kN = 20, kBatch = 4, kEpochs = 3;  // 5 steps per epoch, 15 in all

// Trains (or resumes) in dir; kill_at_step > 0 makes the process SIGKILL itself right after that
// optimizer step (as a crash would, with no chance to clean up).
prix::NamedTensors run(const std::string& dir, bool resume, uint64_t init_seed, int kill_at_step = 0,
                       int batch = kBatch) {
  torch::manual_seed(init_seed);
  Toy net;
  OptimConfig oc;
  oc.lr = 1e-2;
  oc.grad_accum_steps = 1;
  ScheduleConfig sc;
  sc.warmup_epochs = 1;
  TrainOptimizer opt(*net, oc, sc, kEpochs);
  auto g = torch::make_generator<at::CPUGeneratorImpl>(7);
  const auto X = torch::randn({kN, 3}, g), Y = X.sum(1, true).sin();
  LoopOptions o;
  o.run_dir = dir;
  o.dataset_size = kN;
  o.epochs = kEpochs;
  o.batch_size = batch;
  o.seed = 3;
  o.checkpoint_every_steps = 3;
  o.log_every_steps = 2;
  o.resume = resume;
  o.progress = false;
  o.config_yaml = "epochs: 3\n";
  if (kill_at_step > 0)
    o.after_step = [&](int, int64_t step) {
      if (step == kill_at_step) raise(SIGKILL);
    };
  LoopHooks h;
  h.compute = [&](const std::vector<size_t>& ids) {
    std::vector<int64_t> v(ids.begin(), ids.end());
    const auto sel = torch::tensor(v, torch::kLong);
    const auto x = X.index_select(0, sel) + 0.01 * torch::randn({static_cast<int64_t>(v.size()), 3});
    LossTerms t;
    t.trajectory = (net->forward(x) - Y.index_select(0, sel)).pow(2).mean();
    t.total = 2.0 * t.trajectory;
    return t;
  };
  h.end_of_epoch = [&](int) {
    net->eval();
    (void)torch::randn({100});  // validation noise must not leak into training randomness
  };
  auto dist = Distributed::init(DistEnv{});
  const auto r = train_loop(*net, opt, *dist, o, h);
  EXPECT_EQ(r.steps, 15);
  return model_state(*net);
}

std::filesystem::path fresh_dir(const std::string& tag) {
  auto d = std::filesystem::temp_directory_path() / ("prix_loop_" + tag + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  return d;
}

}  // namespace

TEST(LoopWorker, KilledRun) {
  const char* dir = std::getenv("PRIX_LOOP_TEST_DIR");
  if (!dir) GTEST_SKIP() << "only run as a child of Loop.ResumeAfterKillMatchesUninterruptedRun";
  // Epoch 0, mid-epoch; the last checkpoint is at step 3, inside a log window (steps 3-4).
  run(dir, false, 1, /*kill_at_step=*/4);
  FAIL() << "should have been killed";
}

TEST(Loop, ResumeAfterKillMatchesUninterruptedRun) {
  const auto a = fresh_dir("a"), b = fresh_dir("b");
  const auto ref = run(a.string(), false, 1);

  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    setenv("PRIX_LOOP_TEST_DIR", b.c_str(), 1);
    execl("/proc/self/exe", "test_train", "--gtest_filter=LoopWorker.KilledRun", static_cast<char*>(nullptr));
    _exit(127);
  }
  int st = 0;
  ASSERT_EQ(waitpid(pid, &st, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL) << "child status " << st;
  const std::string last = latest_checkpoint(b.string());
  ASSERT_FALSE(last.empty());
  EXPECT_EQ(read_checkpoint_info(last).step, 3);

  // Without --resume an existing run is refused; with another batch size exact resume is refused.
  EXPECT_THROW(run(b.string(), false, 2), prix::Error);
  EXPECT_THROW(run(b.string(), true, 2, 0, /*batch=*/5), prix::Error);
  const auto got = run(b.string(), true, /*init_seed=*/2);  // different init: must be overwritten
  ASSERT_EQ(got.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i) EXPECT_TRUE(torch::equal(got[i].second, ref[i].second)) << ref[i].first;

  // metrics.csv: same header, steps 2, 4, ..., 14 once each in both runs, same values after
  // the resume point's window.
  auto rows = [](const std::filesystem::path& d) {
    std::ifstream f(d / "metrics.csv");
    std::vector<std::string> r;
    for (std::string l; std::getline(f, l);) r.push_back(l);
    return r;
  };
  const auto ra = rows(a), rb = rows(b);
  ASSERT_EQ(ra.size(), 8u);
  ASSERT_EQ(rb.size(), 8u);
  EXPECT_EQ(ra[0], "epoch,step,lr,samples_per_s,loss,trajectory");
  EXPECT_EQ(ra[0], rb[0]);
  // Every row but its samples/s equal: the running mean of the window the checkpoint cut
  // (step 3 of the window 3-4) goes on where it stopped.
  auto without_rate = [](const std::string& l) {
    std::vector<std::string> f;
    std::stringstream in(l);
    for (std::string x; std::getline(in, x, ',');) f.push_back(x);
    f.erase(f.begin() + 3);
    std::string out;
    for (auto& x : f) out += x + ",";
    return out;
  };
  for (size_t i = 1; i < ra.size(); ++i) EXPECT_EQ(without_rate(ra[i]), without_rate(rb[i])) << "row " << i;
  // Only the latest checkpoint pair is kept, plus per-epoch weights.
  int pairs = 0;
  for (auto& e : std::filesystem::directory_iterator(b / "checkpoints"))
    pairs += e.path().filename().string().rfind("step_", 0) == 0;
  EXPECT_EQ(pairs, 2);
  EXPECT_TRUE(std::filesystem::exists(b / "checkpoints" / "epoch_003.safetensors"));
  EXPECT_TRUE(std::filesystem::exists(b / "train_config.yaml"));
  std::filesystem::remove_all(a);
  std::filesystem::remove_all(b);
}
