// The 2-process test spawns this very binary twice (filter DistWorker.Run, rank in the
// environment); outside that, DistWorker.Run skips.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <thread>

#include "prix/torchutil/tensor_io.h"
#include "prix/train/checkpoint.h"
#include "prix/train/distributed.h"
#include "prix/train/optim.h"

using namespace prix::train;

namespace {

constexpr int kPerRankBatch = 4, kWorld = 2, kSteps = 6, kSamples = 48;

struct MlpImpl : torch::nn::Module {
  torch::nn::Linear a{nullptr}, b{nullptr};
  MlpImpl() {
    a = register_module("a", torch::nn::Linear(4, 8));
    b = register_module("b", torch::nn::Linear(8, 1));
    to(torch::kDouble);
  }
  torch::Tensor forward(const torch::Tensor& x) { return b(torch::tanh(a(x))); }
};
TORCH_MODULE(Mlp);

// Fixed data set: y = sin(x·w) for a fixed w.
std::pair<torch::Tensor, torch::Tensor> dataset() {
  auto g = torch::make_generator<at::CPUGeneratorImpl>(99);
  auto x = torch::randn({kSamples, 4}, g, torch::kDouble);
  auto y = torch::sin(x.matmul(torch::tensor({0.5, -1.0, 0.25, 2.0}, torch::kDouble))).unsqueeze(1);
  return {x, y};
}

// Runs kSteps of AdamW with the given per-process batch on the sampler's indices; returns weights.
prix::NamedTensors train(Distributed& dist, int batch, uint64_t init_seed, bool reduce = true) {
  torch::manual_seed(init_seed);
  Mlp net;
  dist.broadcast_module(*net);  // ranks start from rank 0's weights whatever their seed
  OptimConfig o;
  o.lr = 1e-2;
  o.weight_decay = 1e-2;
  o.grad_clip_norm = 0.5;  // clipping must see the all-reduced gradients
  ScheduleConfig s;
  s.type = "constant";
  TrainOptimizer opt(*net, o, s, 1);
  std::vector<torch::Tensor> ps;
  for (auto& [n, p] : opt.params()) ps.push_back(p);
  auto [x, y] = dataset();
  DistributedSampler sampler(kSamples, dist.rank(), dist.world_size(), true, /*seed=*/5);
  sampler.set_epoch(3);
  const auto idx = sampler.indices();
  for (int st = 0; st < kSteps; ++st) {
    std::vector<int64_t> bi(idx.begin() + st * batch, idx.begin() + (st + 1) * batch);
    const auto sel = torch::tensor(bi, torch::kLong);
    const auto loss = (net->forward(x.index_select(0, sel)) - y.index_select(0, sel)).pow(2).mean();
    loss.backward();
    opt.step_micro([&] {
      if (reduce) dist.all_reduce_gradients(ps);
    });
  }
  return model_state(*net);
}

int free_port() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  const int port = ntohs(a.sin_port);
  close(s);
  return port;
}

}  // namespace

TEST(DistributedSampler, PartitionsCoversAndIsDeterministic) {
  const size_t n = 10;
  std::multiset<size_t> all;
  std::vector<std::vector<size_t>> per(3);
  for (int r = 0; r < 3; ++r) {
    DistributedSampler s(n, r, 3, true, 1);
    s.set_epoch(2);
    per[r] = s.indices();
    EXPECT_EQ(per[r].size(), 4u);  // ceil(10/3), padded
    EXPECT_EQ(per[r], s.indices());
    all.insert(per[r].begin(), per[r].end());
  }
  for (size_t i = 0; i < n; ++i) EXPECT_GE(all.count(i), 1u);
  EXPECT_EQ(all.size(), 12u);
  // Rank r holds positions r, r + 3, … of the shared global order.
  DistributedSampler s0(n, 0, 3, true, 1);
  s0.set_epoch(2);
  const auto g = s0.global_order();
  for (int r = 0; r < 3; ++r)
    for (size_t k = 0; k < per[r].size(); ++k) EXPECT_EQ(per[r][k], g[r + 3 * k]);
  // Another epoch reshuffles; no shuffle is the identity; drop_last truncates.
  s0.set_epoch(3);
  EXPECT_NE(s0.global_order(), g);
  DistributedSampler plain(n, 1, 2, false);
  EXPECT_EQ(plain.indices(), (std::vector<size_t>{1, 3, 5, 7, 9}));
  DistributedSampler dl(n, 0, 3, false, 0, true);
  EXPECT_EQ(dl.indices(), (std::vector<size_t>{0, 3, 6}));
  // Single process: the environment defaults give world 1 and no-op collectives.
  auto d = Distributed::init(DistEnv{});
  EXPECT_FALSE(d->active());
  EXPECT_EQ(d->mean(3.5), 3.5);
}

TEST(DistWorker, Run) {
  const char* out = std::getenv("PRIX_DIST_TEST_OUT");
  if (!out) GTEST_SKIP() << "only run as a child of Distributed.TwoProcessesMatchOneProcessOnTheCombinedBatch";
  auto dist = Distributed::from_env();
  ASSERT_TRUE(dist->active());
  EXPECT_NEAR(dist->mean(static_cast<double>(dist->rank())), 0.5, 1e-15);
  // PRIX_DIST_TEST_NO_REDUCE: the negative control, without the gradient all-reduce.
  const bool reduce = std::getenv("PRIX_DIST_TEST_NO_REDUCE") == nullptr;
  const auto w = train(*dist, kPerRankBatch, /*init_seed=*/100 + dist->rank(), reduce);
  prix::save_tensors(std::string(out) + "/rank" + std::to_string(dist->rank()) + ".safetensors", w);
  dist->barrier();
}

namespace {
// Runs the DistWorker.Run test in kWorld child processes of this binary; true if all exit 0.
bool run_workers(const std::filesystem::path& dir, bool reduce) {
  const int port = free_port();
  std::vector<pid_t> kids;
  for (int r = 0; r < kWorld; ++r) {
    const pid_t pid = fork();
    if (pid < 0) return false;
    if (pid == 0) {
      setenv("PRIX_DIST_TEST_OUT", dir.c_str(), 1);
      if (!reduce) setenv("PRIX_DIST_TEST_NO_REDUCE", "1", 1);
      setenv("WORLD_SIZE", std::to_string(kWorld).c_str(), 1);
      setenv("RANK", std::to_string(r).c_str(), 1);
      setenv("LOCAL_RANK", std::to_string(r).c_str(), 1);
      setenv("MASTER_ADDR", "127.0.0.1", 1);
      setenv("MASTER_PORT", std::to_string(port).c_str(), 1);
      execl("/proc/self/exe", "test_train", "--gtest_filter=DistWorker.Run", static_cast<char*>(nullptr));
      _exit(127);
    }
    kids.push_back(pid);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  std::vector<int> status(kids.size(), -1);
  size_t done = 0;
  while (done < kids.size() && std::chrono::steady_clock::now() < deadline) {
    for (size_t i = 0; i < kids.size(); ++i) {
      int st = 0;
      if (status[i] == -1 && waitpid(kids[i], &st, WNOHANG) == kids[i]) {
        status[i] = st;
        ++done;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  bool ok = true;
  for (size_t i = 0; i < kids.size(); ++i) {
    if (status[i] == -1) {
      kill(kids[i], SIGKILL);
      waitpid(kids[i], nullptr, 0);
      ADD_FAILURE() << "rank " << i << " timed out";
      ok = false;
    } else if (!(WIFEXITED(status[i]) && WEXITSTATUS(status[i]) == 0)) {
      ADD_FAILURE() << "rank " << i << " exit status " << status[i];
      ok = false;
    }
  }
  return ok;
}
}  // namespace

TEST(Distributed, TwoProcessesMatchOneProcessOnTheCombinedBatch) {
  const auto dir = std::filesystem::temp_directory_path() / ("prix_dist_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(run_workers(dir, /*reduce=*/true));
  auto one = Distributed::init(DistEnv{});
  const auto ref = train(*one, kPerRankBatch * kWorld, /*init_seed=*/100);
  const auto w0 = prix::load_tensors((dir / "rank0.safetensors").string());
  const auto w1 = prix::load_tensors((dir / "rank1.safetensors").string());
  ASSERT_EQ(w0.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i) {
    EXPECT_TRUE(torch::equal(w0[i].second, w1[i].second)) << "ranks differ at " << w0[i].first;
    EXPECT_TRUE(torch::allclose(w0[i].second, ref[i].second, 1e-10, 1e-12))
        << w0[i].first << " max diff " << (w0[i].second - ref[i].second).abs().max().item<double>();
  }
  torch::manual_seed(100);
  Mlp init;
  EXPECT_GT((model_state(*init)[0].second - ref[0].second).abs().max().item<double>(), 1e-3);
  // Negative control: without the all-reduce the ranks drift apart and miss the reference.
  ASSERT_TRUE(run_workers(dir, /*reduce=*/false));
  const auto n0 = prix::load_tensors((dir / "rank0.safetensors").string());
  const auto n1 = prix::load_tensors((dir / "rank1.safetensors").string());
  EXPECT_FALSE(torch::allclose(n0[0].second, n1[0].second, 1e-10, 1e-12));
  EXPECT_FALSE(torch::allclose(n0[0].second, ref[0].second, 1e-10, 1e-12));
  std::filesystem::remove_all(dir);
}
