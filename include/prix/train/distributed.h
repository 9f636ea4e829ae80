// Data-parallel training over torch's c10d process groups (Gloo on CPU; NCCL is the natural
// extension when LibTorch is built with CUDA — not wired yet). Rendezvous is torchrun-style,
// from the environment:
//
//   WORLD_SIZE (default 1), RANK (default 0), LOCAL_RANK (default RANK), MASTER_ADDR (default
//   127.0.0.1), MASTER_PORT (default 29500); GLOO_SOCKET_IFNAME picks the network interface.
//
// Failure is never silent and never an abort: the rendezvous says what it waits for and gives up
// after the timeout (`prix train --dist-timeout`, one error line, exit 1, whatever the store and
// Gloo do inside); a collective that fails (a rank died or diverged) throws prix::Error on the
// rank that sees it; check_same() refuses ranks started with different inputs before any step.
//
// Rank 0 hosts the c10d TCPStore. Every rank must issue the same collectives in the same order.
// With WORLD_SIZE 1 no process group is made and every collective is a no-op, so single-process
// code paths are the same code.
#pragma once
#include <torch/nn/module.h>
#include <torch/types.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "prix/train/dist_env.h"

namespace prix::train {

class Distributed {
 public:
  // Joins the group (blocks until all world_size ranks arrive or timeout expires).
  static std::shared_ptr<Distributed> init(const DistEnv& env,
                                           std::chrono::milliseconds timeout = std::chrono::minutes(5));
  static std::shared_ptr<Distributed> from_env(std::chrono::milliseconds timeout = std::chrono::minutes(5)) {
    return init(DistEnv::from_env(), timeout);
  }
  ~Distributed();

  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  int local_rank() const { return env_.local_rank; }
  bool is_main() const { return env_.rank == 0; }  // rank 0 alone writes checkpoints and logs
  bool active() const { return env_.world_size > 1; }

  // In-place mean over ranks (sum / world_size). Tensors are packed into one flat buffer per
  // dtype so a model's gradients take one collective.
  void all_reduce_mean(std::vector<torch::Tensor>& tensors);
  // In-place sum over ranks, packed the same way.
  void all_reduce_sum(std::vector<torch::Tensor>& tensors);
  // Replaces every BatchNorm running_mean / running_var of module by its mean over ranks (the
  // statistics each rank gathered from its own batches when BN is not synchronised).
  void average_batchnorm_buffers(torch::nn::Module& module);
  // Averages the gradients of params (an undefined grad counts as zeros and is materialised so
  // every rank sends the same layout).
  void all_reduce_gradients(const std::vector<torch::Tensor>& params);
  // Copies rank root's parameters and buffers to every rank (call once after construction).
  void broadcast_module(torch::nn::Module& module, int root = 0);
  double mean(double value);  // mean of a scalar over ranks (for logging)
  void barrier();
  // Every rank passes the same named inputs (recipe, model config, split tokens, anchors, code
  // revision ...); throws prix::Error on every rank, naming the inputs that differ between ranks,
  // when any does. One collective (64-bit hashes, min and max over ranks).
  void check_same(const std::vector<std::pair<std::string, std::string>>& named_inputs);

 private:
  Distributed() = default;
  void all_reduce(std::vector<torch::Tensor>& tensors, bool mean);
  struct Impl;
  DistEnv env_;
  std::unique_ptr<Impl> impl_;
};

// Splits a dataset of n samples across ranks, like torch.utils.data.DistributedSampler: with
// shuffle, a permutation seeded by (seed, epoch) shared by all ranks; padded by wrapping around
// to a multiple of world_size (or truncated with drop_last); rank r takes positions r,
// r + world, r + 2·world, … So step s of per-rank batch b on every rank together covers
// positions [s·b·world, (s+1)·b·world) of the permutation — the batch a single process with
// batch b·world would see.
class DistributedSampler {
 public:
  DistributedSampler(size_t n, int rank, int world_size, bool shuffle = true, uint64_t seed = 0,
                     bool drop_last = false);
  void set_epoch(int64_t epoch) { epoch_ = epoch; }
  // The epoch's global order (before the split); the same on every rank.
  std::vector<size_t> global_order() const;
  // This rank's sample indices for the epoch, in order.
  std::vector<size_t> indices() const;
  size_t num_samples() const;  // per rank

 private:
  size_t n_;
  int rank_, world_;
  bool shuffle_, drop_last_;
  uint64_t seed_;
  int64_t epoch_ = 0;
};

}  // namespace prix::train
