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

LoopResult train_loop(torch::nn::Module& model, TrainOptimizer& opt, Distributed& dist, const LoopOptions& o,
                      const LoopHooks& hooks) {
  if (!hooks.compute) throw Error("train_loop: no compute hook");
  if (o.dataset_size == 0) throw Error("train_loop: the training split is empty");
  if (o.batch_size < 1) throw Error("train_loop: batch_size must be >= 1");
  if (o.run_dir.empty()) throw Error("train_loop: no run folder");
  const bool main = dist.is_main();
  LoopResult res;
  const std::string metrics = o.run_dir + "/" + run_folder::kMetrics;

  int start_epoch = 0;
  int64_t skip = 0;
  std::vector<double> resume_window, resume_epoch;
  int64_t resume_window_n = 0, resume_epoch_n = 0;
  const std::string last = latest_checkpoint(o.run_dir);
  if (!last.empty() && !o.resume)
    throw FileError(o.run_dir, "already holds a training run (checkpoints/latest); pass --resume or another --out");
  if (o.resume && !last.empty()) {
    const CheckpointInfo info = load_checkpoint(last, model, &opt, /*restore_rng=*/true);
    auto extra = [&](const char* k) {
      auto it = info.extra.find(k);
      if (it == info.extra.end()) throw FileError(last, std::string("checkpoint lacks extra.") + k);
      return std::stoll(it->second);
    };
    if (extra("world_size") != dist.world_size() || extra("batch_size") != o.batch_size)
      throw FileError(last, "was written with world_size " + std::to_string(extra("world_size")) + " and batch_size " +
                                std::to_string(extra("batch_size")) + "; resuming exactly needs the same (now " +
                                std::to_string(dist.world_size()) + ", " + std::to_string(o.batch_size) + ")");
    start_epoch = static_cast<int>(info.epoch);
    skip = extra("batch_in_epoch");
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
      resume_window_n = extra("log_window_n");
      resume_window = values("log_window");
      resume_epoch_n = extra("epoch_loss_n");
      resume_epoch = values("epoch_loss_sum");
    }
    res.resumed = true;
    if (main)
      log_info("resuming from " + last + ": epoch " + std::to_string(start_epoch) + ", batch " + std::to_string(skip) +
               ", step " + std::to_string(info.step));
  } else if (o.resume && main) {
    log_info("no checkpoint in " + o.run_dir + ", starting from scratch");
  }
  if (main) {
    make_dirs(ckpt_dir(o.run_dir));
    if (!o.config_yaml.empty()) write_file_atomic(o.run_dir + "/train_config.yaml", o.config_yaml);
    if (!o.model_config_yaml.empty()) write_file_atomic(o.run_dir + "/model_config.yaml", o.model_config_yaml);
    if (res.resumed) truncate_metrics(metrics, opt.steps());
    else if (file_exists(metrics)) std::filesystem::remove(metrics);
  }

  std::vector<torch::Tensor> params;
  for (auto& [n, p] : opt.params()) params.push_back(p);
  std::string current_ckpt = last;
  // metrics.csv's running means: the loss sums of the current log window and epoch. A
  // checkpoint carries them (averaged over ranks: the rows are rank means, and a mean of sums
  // adds up the same), so a resumed run's rows equal an uninterrupted run's.
  std::vector<std::string> names;
  std::vector<double> window, epoch_sum;
  int64_t window_n = 0, epoch_n = 0;
  auto joined = [](const std::vector<double>& v) {
    std::string out;
    char b[40];
    for (double x : v) std::snprintf(b, sizeof b, "%s%.17g", out.empty() ? "" : " ", x), out += b;
    return out;
  };
  auto rank_mean = [&](const std::vector<double>& v) {
    if (v.empty()) return v;
    std::vector<torch::Tensor> m = {torch::tensor(v, torch::kDouble)};
    dist.all_reduce_mean(m);
    std::vector<double> out(v.size());
    for (size_t i = 0; i < v.size(); ++i) out[i] = m[0][(int64_t)i].item<double>();
    return out;
  };
  auto save = [&](int64_t epoch_field, int64_t batch_in_epoch) {
    // Every rank gets here at the same steps. Without SyncBN each rank's BatchNorm running
    // statistics come from its own batches: save their mean over ranks (with SyncBN they are
    // equal already and the mean changes nothing).
    dist.average_batchnorm_buffers(model);
    const std::vector<double> w = rank_mean(window), e = rank_mean(epoch_sum);
    if (!main) return;
    char name[64];
    std::snprintf(name, sizeof name, "step_%09lld.safetensors", static_cast<long long>(opt.steps()));
    const std::string path = ckpt_dir(o.run_dir) + "/" + name;
    CheckpointInfo info;
    info.config_yaml = o.config_yaml;
    info.model_config_yaml = o.model_config_yaml;
    info.seed = o.seed;
    info.epoch = epoch_field;
    info.step = opt.steps();
    info.extra = {{"batch_in_epoch", std::to_string(batch_in_epoch)},
                  {"world_size", std::to_string(dist.world_size())},
                  {"batch_size", std::to_string(o.batch_size)},
                  {"log_window_n", std::to_string(window_n)},
                  {"log_window", joined(w)},
                  {"epoch_loss_n", std::to_string(batch_in_epoch == 0 ? 0 : epoch_n)},
                  {"epoch_loss_sum", batch_in_epoch == 0 ? std::string() : joined(e)}};
    save_checkpoint(path, model, info, &opt);
    write_file_atomic(ckpt_dir(o.run_dir) + "/latest", std::string(name) + "\n");
    if (!current_ckpt.empty() && current_ckpt != path) {
      std::filesystem::remove(current_ckpt);
      std::filesystem::remove(optimizer_path(current_ckpt));
    }
    current_ckpt = path;
  };

  DistributedSampler sampler(o.dataset_size, dist.rank(), dist.world_size(), o.shuffle, o.seed);
  int64_t samples = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  for (int epoch = start_epoch; epoch < o.epochs; ++epoch) {
    opt.set_epoch(epoch);
    model.train();
    sampler.set_epoch(epoch);
    const auto idx = sampler.indices();
    int64_t nb = (static_cast<int64_t>(idx.size()) + o.batch_size - 1) / o.batch_size;
    if (o.max_steps_per_epoch > 0) nb = std::min<int64_t>(nb, o.max_steps_per_epoch);
    auto batch = [&](int64_t b) {
      const size_t lo = static_cast<size_t>(b) * o.batch_size, hi = std::min(idx.size(), lo + o.batch_size);
      return std::vector<size_t>(idx.begin() + lo, idx.begin() + hi);
    };
    Progress bar("epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o.epochs), nb, main && o.progress);
    if (skip > 0) bar.tick(skip);
    std::fill(epoch_sum.begin(), epoch_sum.end(), 0.0);
    epoch_n = 0;
    for (int64_t b = skip; b < nb; ++b) {
      const auto ids = batch(b);
      if (hooks.prefetch && b + 1 < nb) hooks.prefetch(batch(b + 1));
      LossTerms terms;
      {
        std::vector<uint64_t> keys;
        for (size_t i : ids) keys.push_back(torchutil::sample_key(o.seed, epoch, i));
        std::optional<torchutil::SampleRngScope> rng;
        if (o.per_sample_rng) rng.emplace(std::move(keys));
        terms = hooks.compute(ids);
        if (!terms.total.defined() || terms.total.dim() != 0)
          throw Error("train_loop: the compute hook must return a scalar total loss");
        terms.total.backward();
      }
      const auto named = terms.named();
      if (names.empty()) {
        for (auto& [n, v] : named) names.push_back(n);
        window.assign(names.size(), 0.0);
        epoch_sum.assign(names.size(), 0.0);
        if (resume_window.size() == names.size()) window = resume_window, window_n = resume_window_n;
        if (resume_epoch.size() == names.size()) epoch_sum = resume_epoch, epoch_n = resume_epoch_n;
        if (main && !file_exists(metrics)) {
          std::string h = "epoch,step,lr,samples_per_s";
          for (auto& n : names) h += "," + n;
          write_file_atomic(metrics, h + "\n");
        }
      }
      if (named.size() != names.size()) throw Error("train_loop: the set of loss terms changed between batches");
      for (size_t i = 0; i < named.size(); ++i) {
        const double v = named[i].second.item<double>();
        window[i] += v;
        epoch_sum[i] += v;
      }
      ++window_n;
      ++epoch_n;
      samples += static_cast<int64_t>(ids.size()) * dist.world_size();
      const bool stepped = opt.step_micro([&] { dist.all_reduce_gradients(params); });
      if (main) bar.tick(1, "loss " + fmt(named[0].second.item<double>()));
      if (!stepped) continue;
      if (opt.steps() % o.log_every_steps == 0) {
        std::vector<torch::Tensor> m = {torch::tensor(window, torch::kDouble) / static_cast<double>(window_n)};
        dist.all_reduce_mean(m);
        if (main) {
          std::string row = std::to_string(epoch) + "," + std::to_string(opt.steps()) + "," + fmt(opt.lr()) + "," +
                            fmt(samples / std::max(elapsed(), 1e-9));
          for (int64_t i = 0; i < m[0].numel(); ++i) row += "," + fmt(m[0][i].item<double>());
          std::ofstream(metrics, std::ios::app) << row << "\n";
        }
        std::fill(window.begin(), window.end(), 0.0);
        window_n = 0;
      }
      if (o.after_step) o.after_step(epoch, opt.steps());
      if (o.checkpoint_every_steps > 0 && opt.steps() % o.checkpoint_every_steps == 0 && b + 1 < nb) save(epoch, b + 1);
    }
    skip = 0;
    opt.discard_partial();
    bar.done();
    const bool last_epoch = epoch + 1 == o.epochs;
    if ((epoch + 1) % std::max(1, o.checkpoint_every_epochs) == 0 || last_epoch) {
      save(epoch + 1, 0);
      if (main && o.keep_epoch_weights) {
        char name[64];
        std::snprintf(name, sizeof name, "/epoch_%03d.safetensors", epoch + 1);
        CheckpointInfo info;
        info.config_yaml = o.config_yaml;
        info.model_config_yaml = o.model_config_yaml;
        info.seed = o.seed;
        info.epoch = epoch + 1;
        info.step = opt.steps();
        save_checkpoint(ckpt_dir(o.run_dir) + name, model, info, nullptr);
      }
    }
    res.last_epoch_means.clear();
    if (!names.empty()) {
      std::vector<torch::Tensor> m = {torch::tensor(epoch_sum, torch::kDouble) / static_cast<double>(std::max<int64_t>(1, epoch_n))};
      dist.all_reduce_mean(m);
      std::string line = "epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o.epochs);
      for (size_t i = 0; i < names.size(); ++i) {
        res.last_epoch_means.emplace_back(names[i], m[0][i].item<double>());
        if (i < 6) line += " " + names[i] + " " + fmt(m[0][i].item<double>());
      }
      if (main) log_info(line + " lr " + fmt(opt.lr()) + " samples/s " + fmt(samples / std::max(elapsed(), 1e-9)));
    }
    if (hooks.end_of_epoch) {
      // Validation must not perturb the training random stream (noise, dropout): resumed and
      // uninterrupted runs then agree whatever the validation cadence.
      const torch::Tensor rng = cpu_rng_state();
      hooks.end_of_epoch(epoch);
      set_cpu_rng_state(rng);
      model.train();
    }
    res.epochs_done = epoch + 1;
  }
  res.steps = opt.steps();
  res.samples_per_s = samples / std::max(elapsed(), 1e-9);
  return res;
}

}  // namespace prix::train
