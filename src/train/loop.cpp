#include "prix/train/loop.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/log.h"
#include "prix/core/progress.h"
#include "prix/torchutil/sample_rng.h"
#include "prix/train/checkpoint.h"
#include "prix/train/run_folder.h"

namespace prix::train {
namespace {

std::string ckpt_dir(const std::string& run) { return run + "/" + run_folder::kCheckpoints; }

std::string fmt(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// Keeps metrics.csv rows up to `max_step` (rows written after the checkpoint we resume from
// belong to work that is being redone).
void truncate_metrics(const std::string& path, int64_t max_step) {
  if (!file_exists(path)) return;
  std::istringstream in(read_file(path));
  std::string line, out;
  bool header = true;
  while (std::getline(in, line)) {
    if (header) {
      out += line + "\n";
      header = false;
      continue;
    }
    const auto c1 = line.find(',');
    const auto c2 = line.find(',', c1 + 1);
    if (c1 == std::string::npos || c2 == std::string::npos) continue;
    if (std::stoll(line.substr(c1 + 1, c2 - c1 - 1)) <= max_step) out += line + "\n";
  }
  write_file_atomic(path, out);
}

torch::Tensor cpu_rng_state() {
  at::Generator g = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(g.mutex());
  return g.get_state();
}
void set_cpu_rng_state(const torch::Tensor& s) {
  at::Generator g = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(g.mutex());
  g.set_state(s);
}

}  // namespace

std::string latest_checkpoint(const std::string& run_dir) {
  const std::string p = ckpt_dir(run_dir) + "/latest";
  if (!file_exists(p)) return "";
  std::string name = read_file(p);
  while (!name.empty() && (name.back() == '\n' || name.back() == ' ')) name.pop_back();
  if (name.empty()) return "";
  const std::string path = ckpt_dir(run_dir) + "/" + name;
  if (!file_exists(path)) throw FileError(p, "points to missing checkpoint '" + name + "'");
  return path;
}

namespace {
std::string joined(const std::vector<double>& v) {
  std::string out;
  char b[40];
  for (double x : v) std::snprintf(b, sizeof b, "%s%.17g", out.empty() ? "" : " ", x), out += b;
  return out;
}

// One call of train_loop: where it resumes, metrics.csv's running means (the loss sums of the
// current log window and epoch) and the checkpoints it writes.
class LoopRun {
 public:
  LoopRun(torch::nn::Module& model, TrainOptimizer& opt, Distributed& dist, const LoopOptions& o, const LoopHooks& hooks)
      : model_(model), opt_(opt), dist_(dist), o_(o), hooks_(hooks), main_(dist.is_main()),
        metrics_(o.run_dir + "/" + run_folder::kMetrics) {}

  LoopResult run() {
    resume_or_start();
    for (auto& [n, p] : opt_.params()) params_.push_back(p);
    t0_ = std::chrono::steady_clock::now();  // samples/s of this session's training
    DistributedSampler sampler(o_.dataset_size, dist_.rank(), dist_.world_size(), o_.shuffle, o_.seed);
    for (int epoch = start_epoch_; epoch < o_.epochs; ++epoch) {
      run_epoch(sampler, epoch);
      end_epoch(epoch);
      res_.epochs_done = epoch + 1;
    }
    res_.steps = opt_.steps();
    res_.samples_per_s = samples_ / std::max(elapsed(), 1e-9);
    return res_;
  }

 private:
  double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

  // From the run folder's latest checkpoint with o.resume (refused without it), else from scratch;
  // then the folder's effective configs and metrics.csv (cut back to the checkpoint's step).
  void resume_or_start() {
    const std::string last = latest_checkpoint(o_.run_dir);
    if (!last.empty() && !o_.resume)
      throw FileError(o_.run_dir, "already holds a training run (checkpoints/latest); pass --resume or another --out");
    if (o_.resume && !last.empty()) resume_from(last);
    else if (o_.resume && main_) log_info("no checkpoint in " + o_.run_dir + ", starting from scratch");
    current_ckpt_ = last;
    if (!main_) return;
    make_dirs(ckpt_dir(o_.run_dir));
    if (!o_.config_yaml.empty()) write_file_atomic(o_.run_dir + "/train_config.yaml", o_.config_yaml);
    if (!o_.model_config_yaml.empty()) write_file_atomic(o_.run_dir + "/model_config.yaml", o_.model_config_yaml);
    if (res_.resumed) truncate_metrics(metrics_, opt_.steps());
    else if (file_exists(metrics_)) std::filesystem::remove(metrics_);
  }

  void resume_from(const std::string& last) {
    const CheckpointInfo info = load_checkpoint(last, model_, &opt_, /*restore_rng=*/true);
    auto extra = [&](const char* k) {
      auto it = info.extra.find(k);
      if (it == info.extra.end()) throw FileError(last, std::string("checkpoint lacks extra.") + k);
      return std::stoll(it->second);
    };
    if (extra("world_size") != dist_.world_size() || extra("batch_size") != o_.batch_size)
      throw FileError(last, "was written with world_size " + std::to_string(extra("world_size")) + " and batch_size " +
                                std::to_string(extra("batch_size")) + "; resuming exactly needs the same (now " +
                                std::to_string(dist_.world_size()) + ", " + std::to_string(o_.batch_size) + ")");
    start_epoch_ = static_cast<int>(info.epoch);
    skip_ = extra("batch_in_epoch");
    // The running sums (absent from checkpoints written before they were kept: rows then restart).
    auto values = [&](const char* k) {
      std::vector<double> v;
      auto it = info.extra.find(k);
      if (it == info.extra.end()) return v;
      std::istringstream in(it->second);
      for (double x; in >> x;) v.push_back(x);
      return v;
    };
    if (info.extra.count("log_window_n")) {
      resume_window_n_ = extra("log_window_n");
      resume_window_ = values("log_window");
      resume_epoch_n_ = extra("epoch_loss_n");
      resume_epoch_ = values("epoch_loss_sum");
    }
    res_.resumed = true;
    if (main_)
      log_info("resuming from " + last + ": epoch " + std::to_string(start_epoch_) + ", batch " + std::to_string(skip_) +
               ", step " + std::to_string(info.step));
  }

  std::vector<double> rank_mean(const std::vector<double>& v) {
    if (v.empty()) return v;
    std::vector<torch::Tensor> m = {torch::tensor(v, torch::kDouble)};
    dist_.all_reduce_mean(m);
    std::vector<double> out(v.size());
    for (size_t i = 0; i < v.size(); ++i) out[i] = m[0][(int64_t)i].item<double>();
    return out;
  }

  // A checkpoint; it carries the running sums averaged over ranks (the rows are rank means, and a
  // mean of sums adds up the same), so a resumed run's rows equal an uninterrupted run's.
  void save(int64_t epoch_field, int64_t batch_in_epoch) {
    // Every rank gets here at the same steps. Without SyncBN each rank's BatchNorm running
    // statistics come from its own batches: save their mean over ranks (with SyncBN they are
    // equal already and the mean changes nothing).
    dist_.average_batchnorm_buffers(model_);
    const std::vector<double> w = rank_mean(window_), e = rank_mean(epoch_sum_);
    if (!main_) return;
    char name[64];
    std::snprintf(name, sizeof name, "step_%09lld.safetensors", static_cast<long long>(opt_.steps()));
    const std::string path = ckpt_dir(o_.run_dir) + "/" + name;
    CheckpointInfo info;
    info.config_yaml = o_.config_yaml;
    info.model_config_yaml = o_.model_config_yaml;
    info.seed = o_.seed;
    info.epoch = epoch_field;
    info.step = opt_.steps();
    info.extra = {{"batch_in_epoch", std::to_string(batch_in_epoch)},
                  {"world_size", std::to_string(dist_.world_size())},
                  {"batch_size", std::to_string(o_.batch_size)},
                  {"log_window_n", std::to_string(window_n_)},
                  {"log_window", joined(w)},
                  {"epoch_loss_n", std::to_string(batch_in_epoch == 0 ? 0 : epoch_n_)},
                  {"epoch_loss_sum", batch_in_epoch == 0 ? std::string() : joined(e)}};
    save_checkpoint(path, model_, info, &opt_);
    write_file_atomic(ckpt_dir(o_.run_dir) + "/latest", std::string(name) + "\n");
    if (!current_ckpt_.empty() && current_ckpt_ != path) {
      std::filesystem::remove(current_ckpt_);
      std::filesystem::remove(optimizer_path(current_ckpt_));
    }
    current_ckpt_ = path;
  }

  // Forward, loss and backward of one micro-batch, each sample with its own random stream.
  LossTerms forward_backward(int epoch, const std::vector<size_t>& ids) {
    std::vector<uint64_t> keys;
    for (size_t i : ids) keys.push_back(torchutil::sample_key(o_.seed, epoch, i));
    std::optional<torchutil::SampleRngScope> rng;
    if (o_.per_sample_rng) rng.emplace(std::move(keys));
    LossTerms terms = hooks_.compute(ids);
    if (!terms.total.defined() || terms.total.dim() != 0) throw Error("train_loop: the compute hook must return a scalar total loss");
    terms.total.backward();
    return terms;
  }

  // The batch's loss terms into the running sums (the first batch names them and, on a fresh run,
  // writes metrics.csv's header).
  void accumulate(const std::vector<std::pair<std::string, torch::Tensor>>& named) {
    if (names_.empty()) {
      for (auto& [n, v] : named) names_.push_back(n);
      window_.assign(names_.size(), 0.0);
      epoch_sum_.assign(names_.size(), 0.0);
      if (resume_window_.size() == names_.size()) window_ = resume_window_, window_n_ = resume_window_n_;
      if (resume_epoch_.size() == names_.size()) epoch_sum_ = resume_epoch_, epoch_n_ = resume_epoch_n_;
      if (main_ && !file_exists(metrics_)) {
        std::string h = "epoch,step,lr,samples_per_s";
        for (auto& n : names_) h += "," + n;
        write_file_atomic(metrics_, h + "\n");
      }
    }
    if (named.size() != names_.size()) throw Error("train_loop: the set of loss terms changed between batches");
    for (size_t i = 0; i < named.size(); ++i) {
      const double v = named[i].second.item<double>();
      window_[i] += v;
      epoch_sum_[i] += v;
    }
    ++window_n_;
    ++epoch_n_;
  }

  // A metrics.csv row: the window's means over ranks.
  void log_row(int epoch) {
    std::vector<torch::Tensor> m = {torch::tensor(window_, torch::kDouble) / static_cast<double>(window_n_)};
    dist_.all_reduce_mean(m);
    if (main_) {
      std::string row = std::to_string(epoch) + "," + std::to_string(opt_.steps()) + "," + fmt(opt_.lr()) + "," +
                        fmt(samples_ / std::max(elapsed(), 1e-9));
      for (int64_t i = 0; i < m[0].numel(); ++i) row += "," + fmt(m[0][i].item<double>());
      std::ofstream(metrics_, std::ios::app) << row << "\n";
    }
    std::fill(window_.begin(), window_.end(), 0.0);
    window_n_ = 0;
  }

  void run_epoch(DistributedSampler& sampler, int epoch) {
    opt_.set_epoch(epoch);
    model_.train();
    sampler.set_epoch(epoch);
    const auto idx = sampler.indices();
    int64_t nb = (static_cast<int64_t>(idx.size()) + o_.batch_size - 1) / o_.batch_size;
    if (o_.max_steps_per_epoch > 0) nb = std::min<int64_t>(nb, o_.max_steps_per_epoch);
    auto batch = [&](int64_t b) {
      const size_t lo = static_cast<size_t>(b) * o_.batch_size, hi = std::min(idx.size(), lo + o_.batch_size);
      return std::vector<size_t>(idx.begin() + lo, idx.begin() + hi);
    };
    Progress bar("epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o_.epochs), nb, main_ && o_.progress);
    if (skip_ > 0) bar.tick(skip_);
    std::fill(epoch_sum_.begin(), epoch_sum_.end(), 0.0);
    epoch_n_ = 0;
    for (int64_t b = skip_; b < nb; ++b) {
      const auto ids = batch(b);
      if (hooks_.prefetch && b + 1 < nb) hooks_.prefetch(batch(b + 1));
      const auto named = forward_backward(epoch, ids).named();
      accumulate(named);
      samples_ += static_cast<int64_t>(ids.size()) * dist_.world_size();
      const bool stepped = opt_.step_micro([&] { dist_.all_reduce_gradients(params_); });
      if (main_) bar.tick(1, "loss " + fmt(named[0].second.item<double>()));
      if (!stepped) continue;
      if (opt_.steps() % o_.log_every_steps == 0) log_row(epoch);
      if (o_.after_step) o_.after_step(epoch, opt_.steps());
      if (o_.checkpoint_every_steps > 0 && opt_.steps() % o_.checkpoint_every_steps == 0 && b + 1 < nb) save(epoch, b + 1);
    }
    skip_ = 0;
    opt_.discard_partial();
    bar.done();
  }

  void save_epoch_weights(int epoch) {
    char name[64];
    std::snprintf(name, sizeof name, "/epoch_%03d.safetensors", epoch + 1);
    CheckpointInfo info;
    info.config_yaml = o_.config_yaml;
    info.model_config_yaml = o_.model_config_yaml;
    info.seed = o_.seed;
    info.epoch = epoch + 1;
    info.step = opt_.steps();
    save_checkpoint(ckpt_dir(o_.run_dir) + name, model_, info, nullptr);
  }

  // The epoch's checkpoint, its mean losses (logged) and the end-of-epoch hook.
  void end_epoch(int epoch) {
    const bool last_epoch = epoch + 1 == o_.epochs;
    if ((epoch + 1) % std::max(1, o_.checkpoint_every_epochs) == 0 || last_epoch) {
      save(epoch + 1, 0);
      if (main_ && o_.keep_epoch_weights) save_epoch_weights(epoch);
    }
    res_.last_epoch_means.clear();
    if (!names_.empty()) {
      std::vector<torch::Tensor> m = {torch::tensor(epoch_sum_, torch::kDouble) / static_cast<double>(std::max<int64_t>(1, epoch_n_))};
      dist_.all_reduce_mean(m);
      std::string line = "epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o_.epochs);
      for (size_t i = 0; i < names_.size(); ++i) {
        res_.last_epoch_means.emplace_back(names_[i], m[0][i].item<double>());
        if (i < 6) line += " " + names_[i] + " " + fmt(m[0][i].item<double>());
      }
      if (main_) log_info(line + " lr " + fmt(opt_.lr()) + " samples/s " + fmt(samples_ / std::max(elapsed(), 1e-9)));
    }
    if (hooks_.end_of_epoch) {
      // Validation must not perturb the training random stream (noise, dropout): resumed and
      // uninterrupted runs then agree whatever the validation cadence.
      const torch::Tensor rng = cpu_rng_state();
      hooks_.end_of_epoch(epoch);
      set_cpu_rng_state(rng);
      model_.train();
    }
  }

  torch::nn::Module& model_;
  TrainOptimizer& opt_;
  Distributed& dist_;
  const LoopOptions& o_;
  const LoopHooks& hooks_;
  const bool main_;
  const std::string metrics_;
  std::chrono::steady_clock::time_point t0_;
  LoopResult res_;
  int start_epoch_ = 0;
  int64_t skip_ = 0;  // batches of start_epoch_ done before the checkpoint resumed from
  std::vector<double> resume_window_, resume_epoch_;
  int64_t resume_window_n_ = 0, resume_epoch_n_ = 0;
  std::string current_ckpt_;
  std::vector<torch::Tensor> params_;
  std::vector<std::string> names_;
  std::vector<double> window_, epoch_sum_;
  int64_t window_n_ = 0, epoch_n_ = 0;
  int64_t samples_ = 0;
};
}  // namespace

LoopResult train_loop(torch::nn::Module& model, TrainOptimizer& opt, Distributed& dist, const LoopOptions& o,
                      const LoopHooks& hooks) {
  if (!hooks.compute) throw Error("train_loop: no compute hook");
  if (o.dataset_size == 0) throw Error("train_loop: the training split is empty");
  if (o.batch_size < 1) throw Error("train_loop: batch_size must be >= 1");
  if (o.run_dir.empty()) throw Error("train_loop: no run folder");
  return LoopRun(model, opt, dist, o, hooks).run();
}

}  // namespace prix::train
