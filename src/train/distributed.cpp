// c10d's Gloo headers are guarded by USE_C10D_GLOO; Debian's libtorch is built with Gloo and
// exports ProcessGroupGloo and TCPStore from libtorch_cpu.
#define USE_C10D_GLOO 1
#include "prix/train/distributed.h"

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/torch.h>

#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include "prix/core/error.h"
#include "prix/core/hash.h"

namespace prix::train {
namespace {

int env_int(const char* name, int def, int lo, int hi) {
  const char* v = std::getenv(name);
  if (!v || !*v) return def;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*end != '\0' || x < lo || x > hi)
    throw Error(std::string("environment ") + name + "='" + v + "' is not an integer in [" + std::to_string(lo) +
                ", " + std::to_string(hi) + "]");
  return static_cast<int>(x);
}

bool is_loopback(const std::string& a) { return a == "localhost" || a.rfind("127.", 0) == 0 || a == "::1"; }

// Gives up a rendezvous that outlives its timeout, whatever TCPStore and Gloo do inside (their
// own timeouts add up and were seen waiting > 7 min for a 5-min setting): one line, exit 1.
class RendezvousWatchdog {
 public:
  RendezvousWatchdog(std::chrono::milliseconds timeout, std::string what) : what_(std::move(what)) {
    thread_ = std::thread([this, timeout] {
      std::unique_lock<std::mutex> l(mu_);
      if (!cv_.wait_for(l, timeout + std::chrono::seconds(2), [this] { return done_; })) {
        std::fprintf(stderr, "prix: error: distributed: %s: gave up after %.0f s (--dist-timeout)\n", what_.c_str(),
                     std::chrono::duration<double>(timeout).count());
        std::fflush(stderr);
        std::_Exit(1);
      }
    });
  }
  ~RendezvousWatchdog() {
    {
      std::lock_guard<std::mutex> l(mu_);
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

 private:
  std::string what_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread thread_;
};

// Runs a collective's wait; a failure (a rank died, or ranks issued different collectives) is a
// prix::Error naming the operation, never an abort.
template <class F>
void collective(const char* op, const DistEnv& env, F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    std::string m = e.what();
    if (const size_t nl = m.find('\n'); nl != std::string::npos) m = m.substr(0, nl);
    throw Error(std::string("distributed: ") + op + " failed on rank " + std::to_string(env.rank) + "/" +
                std::to_string(env.world_size) + " (another rank stopped or ran different steps): " + m);
  }
}

}  // namespace

DistEnv DistEnv::from_env() {
  DistEnv e;
  e.world_size = env_int("WORLD_SIZE", 1, 1, 1 << 20);
  e.rank = env_int("RANK", 0, 0, e.world_size - 1);
  e.local_rank = env_int("LOCAL_RANK", e.rank, 0, 1 << 20);
  if (const char* a = std::getenv("MASTER_ADDR"); a && *a) e.master_addr = a;
  e.master_port = env_int("MASTER_PORT", 29500, 1, 65535);
  return e;
}

struct Distributed::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
};

Distributed::~Distributed() = default;

std::shared_ptr<Distributed> Distributed::init(const DistEnv& env, std::chrono::milliseconds timeout) {
  std::shared_ptr<Distributed> d(new Distributed());
  d->env_ = env;
  d->impl_ = std::make_unique<Impl>();
  if (env.world_size <= 1) return d;
  if (env.rank < 0 || env.rank >= env.world_size)
    throw Error("distributed: RANK " + std::to_string(env.rank) + " outside [0, " + std::to_string(env.world_size) + ")");
  const std::string what = "rank " + std::to_string(env.rank) + "/" + std::to_string(env.world_size) + " waiting for " +
                          (env.rank == 0 ? std::to_string(env.world_size - 1) + " more rank(s) to join at "
                                         : std::string("rank 0's store at ")) +
                          env.master_addr + ":" + std::to_string(env.master_port);
  std::fprintf(stderr, "[prix] distributed: %s (up to %.0f s)\n", what.c_str(), std::chrono::duration<double>(timeout).count());
  RendezvousWatchdog watchdog(timeout, what);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<std::uint16_t>(env.master_port);
    so.isServer = env.rank == 0;
    so.numWorkers = static_cast<size_t>(env.world_size);
    so.waitWorkers = true;
    so.timeout = timeout;
    d->impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    auto opts = c10d::ProcessGroupGloo::Options::create(timeout);
    if (const char* ifn = std::getenv("GLOO_SOCKET_IFNAME"); ifn && *ifn)
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifn));
    else if (is_loopback(env.master_addr))
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    d->impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(d->impl_->store, env.rank, env.world_size, opts);
  } catch (const std::exception& e) {
    throw Error("distributed: rendezvous at " + env.master_addr + ":" + std::to_string(env.master_port) + " as rank " +
                std::to_string(env.rank) + "/" + std::to_string(env.world_size) + " failed: " + e.what());
  }
  return d;
}

void Distributed::all_reduce_mean(std::vector<torch::Tensor>& tensors) { all_reduce(tensors, true); }
void Distributed::all_reduce_sum(std::vector<torch::Tensor>& tensors) { all_reduce(tensors, false); }

void Distributed::average_batchnorm_buffers(torch::nn::Module& module) {
  if (!active()) return;
  std::vector<torch::Tensor> stats;
  for (auto& item : module.named_buffers(true)) {
    const std::string& name = item.key();
    const auto dot = name.rfind('.');
    const std::string leaf = dot == std::string::npos ? name : name.substr(dot + 1);
    if (leaf == "running_mean" || leaf == "running_var") stats.push_back(item.value());
  }
  all_reduce_mean(stats);
}

void Distributed::all_reduce(std::vector<torch::Tensor>& tensors, bool mean) {
  if (!active() || tensors.empty()) return;
  torch::NoGradGuard ng;
  std::map<c10::ScalarType, std::vector<size_t>> by_type;
  for (size_t i = 0; i < tensors.size(); ++i) by_type[tensors[i].scalar_type()].push_back(i);
  for (auto& [type, idx] : by_type) {
    std::vector<torch::Tensor> flat;
    for (size_t i : idx) flat.push_back(tensors[i].detach().to(torch::kCPU).reshape({-1}));
    std::vector<torch::Tensor> buf = {torch::cat(flat)};
    c10d::AllreduceOptions o;
    o.reduceOp = c10d::ReduceOp::SUM;  // Gloo has no AVG
    collective("all-reduce", env_, [&] { impl_->pg->allreduce(buf, o)->wait(); });
    if (mean) buf[0].div_(static_cast<double>(world_size()));
    int64_t off = 0;
    for (size_t i : idx) {
      const int64_t n = tensors[i].numel();
      tensors[i].copy_(buf[0].slice(0, off, off + n).view(tensors[i].sizes()));
      off += n;
    }
  }
}

void Distributed::all_reduce_gradients(const std::vector<torch::Tensor>& params) {
  if (!active()) return;
  std::vector<torch::Tensor> grads;
  for (auto p : params) {
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
    grads.push_back(p.grad());
  }
  all_reduce_mean(grads);
}

void Distributed::broadcast_module(torch::nn::Module& module, int root) {
  if (!active()) return;
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> ts;
  for (auto& p : module.parameters(true)) ts.push_back(p);
  for (auto& b : module.buffers(true)) ts.push_back(b);
  for (auto& t : ts) {
    std::vector<torch::Tensor> buf = {t.detach().to(torch::kCPU).contiguous()};
    c10d::BroadcastOptions o;
    o.rootRank = root;
    collective("broadcast", env_, [&] { impl_->pg->broadcast(buf, o)->wait(); });
    t.copy_(buf[0]);
  }
}

double Distributed::mean(double value) {
  if (!active()) return value;
  std::vector<torch::Tensor> v = {torch::tensor({value}, torch::kDouble)};
  all_reduce_mean(v);
  return v[0].item<double>();
}

void Distributed::barrier() {
  if (!active()) return;
  collective("barrier", env_, [&] { impl_->pg->barrier()->wait(); });
}

void Distributed::check_same(const std::vector<std::pair<std::string, std::string>>& named_inputs) {
  if (!active() || named_inputs.empty()) return;
  torch::NoGradGuard ng;
  const int64_t n = static_cast<int64_t>(named_inputs.size());
  auto lo = torch::empty({n}, torch::kLong), hi = torch::empty({n}, torch::kLong);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t h = static_cast<int64_t>(fnv1a_64(named_inputs[i].second));
    lo[i] = h;
    hi[i] = h;
  }
  std::vector<torch::Tensor> a = {lo}, b = {hi};
  c10d::AllreduceOptions omin, omax;
  omin.reduceOp = c10d::ReduceOp::MIN;
  omax.reduceOp = c10d::ReduceOp::MAX;
  collective("input check", env_, [&] {
    impl_->pg->allreduce(a, omin)->wait();
    impl_->pg->allreduce(b, omax)->wait();
  });
  std::string differ;
  for (int64_t i = 0; i < n; ++i)
    if (a[0][i].item<int64_t>() != b[0][i].item<int64_t>()) differ += (differ.empty() ? "" : ", ") + named_inputs[i].first;
  if (!differ.empty())
    throw Error("distributed: the " + std::to_string(world_size()) + " ranks were started with different inputs: " + differ +
                " (every rank needs the same recipe, model, data split, anchors and prix build)");
}

DistributedSampler::DistributedSampler(size_t n, int rank, int world_size, bool shuffle, uint64_t seed, bool drop_last)
    : n_(n), rank_(rank), world_(world_size), shuffle_(shuffle), drop_last_(drop_last), seed_(seed) {
  if (world_size < 1 || rank < 0 || rank >= world_size)
    throw Error("DistributedSampler: rank " + std::to_string(rank) + " of world " + std::to_string(world_size));
}

size_t DistributedSampler::num_samples() const {
  const size_t w = static_cast<size_t>(world_);
  return drop_last_ ? n_ / w : (n_ + w - 1) / w;
}

std::vector<size_t> DistributedSampler::global_order() const {
  std::vector<size_t> order(n_);
  for (size_t i = 0; i < n_; ++i) order[i] = i;
  if (shuffle_ && n_ > 1) {
    // Fisher–Yates on mt19937_64 bits (portable across standard libraries).
    std::mt19937_64 rng(seed_ * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(epoch_));
    for (size_t i = n_ - 1; i > 0; --i) std::swap(order[i], order[rng() % (i + 1)]);
  }
  const size_t total = num_samples() * static_cast<size_t>(world_);
  if (total <= n_) {
    order.resize(total);
  } else {
    for (size_t i = n_; i < total; ++i) order.push_back(order[(i - n_) % n_]);
  }
  return order;
}

std::vector<size_t> DistributedSampler::indices() const {
  const auto order = global_order();
  std::vector<size_t> mine;
  for (size_t i = static_cast<size_t>(rank_); i < order.size(); i += static_cast<size_t>(world_)) mine.push_back(order[i]);
  return mine;
}

}  // namespace prix::train
