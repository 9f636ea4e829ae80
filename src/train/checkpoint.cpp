#include "prix/train/checkpoint.h"

#include "prix/core/build_info.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <set>

#include "prix/core/error.h"
#include "prix/core/safetensors.h"
#include "prix/model/weights.h"
#include "prix/train/optim.h"

namespace prix::train {
namespace {

std::map<std::string, std::string> to_meta(const CheckpointInfo& i) {
  std::map<std::string, std::string> m = {{"format", "prix-checkpoint"},
                                          {"format_version", std::to_string(i.format_version)},
                                          {"config", i.config_yaml},
                                          {"model_config", i.model_config_yaml},
                                          {"seed", std::to_string(i.seed)},
                                          {"git_revision", i.git_revision},
                                          {"epoch", std::to_string(i.epoch)},
                                          {"step", std::to_string(i.step)}};
  for (auto& [k, v] : i.extra) m["extra." + k] = v;
  return m;
}

CheckpointInfo from_meta(const std::map<std::string, std::string>& m, const std::string& path) {
  auto get = [&](const std::string& k) {
    auto it = m.find(k);
    if (it == m.end()) throw FileError(path, "checkpoint metadata lacks '" + k + "'");
    return it->second;
  };
  if (get("format") != "prix-checkpoint") throw FileError(path, "not a prix checkpoint (format '" + get("format") + "')");
  CheckpointInfo i;
  try {
    i.format_version = std::stoi(get("format_version"));
    i.seed = std::stoull(get("seed"));
    i.epoch = std::stoll(get("epoch"));
    i.step = std::stoll(get("step"));
  } catch (const std::logic_error&) {
    throw FileError(path, "checkpoint metadata has a malformed number");
  }
  if (i.format_version > kCheckpointFormatVersion)
    throw FileError(path, "checkpoint format_version " + std::to_string(i.format_version) +
                              " is newer than this build understands (" + std::to_string(kCheckpointFormatVersion) + ")");
  i.config_yaml = get("config");
  i.git_revision = get("git_revision");
  if (auto it = m.find("model_config"); it != m.end()) i.model_config_yaml = it->second;
  for (auto& [k, v] : m)
    if (k.rfind("extra.", 0) == 0) i.extra[k.substr(6)] = v;
  return i;
}

}  // namespace

std::string optimizer_path(const std::string& p) {
  const std::string ext = ".safetensors";
  if (p.size() >= ext.size() && p.compare(p.size() - ext.size(), ext.size(), ext) == 0)
    return p.substr(0, p.size() - ext.size()) + ".optim" + ext;
  return p + ".optim" + ext;
}

NamedTensors model_state(const torch::nn::Module& model) {
  NamedTensors out = model::state_dict(model);
  for (auto& [n, t] : out) t = t.detach().cpu().clone();
  return out;
}

void load_model_state(torch::nn::Module& model, const NamedTensors& state, bool strict) {
  std::map<std::string, torch::Tensor> dst;
  for (auto& kv : model.named_parameters(true)) dst[kv.key()] = kv.value();
  for (auto& kv : model.named_buffers(true)) dst[kv.key()] = kv.value();
  std::set<std::string> seen;
  std::string unknown, bad_shape;
  torch::NoGradGuard ng;
  for (auto& [name, t] : state) {
    auto it = dst.find(name);
    if (it == dst.end()) {
      unknown += (unknown.empty() ? "" : ", ") + name;
      continue;
    }
    if (it->second.sizes() != t.sizes()) {
      bad_shape += (bad_shape.empty() ? "" : ", ") + name + " " + c10::str(t.sizes()) + " vs " + c10::str(it->second.sizes());
      continue;
    }
    it->second.copy_(t);
    seen.insert(name);
  }
  std::string missing;
  for (auto& [name, t] : dst)
    if (!seen.count(name)) missing += (missing.empty() ? "" : ", ") + name;
  if (!bad_shape.empty()) throw Error("load weights: shape mismatch: " + bad_shape);
  if (strict && !unknown.empty()) throw Error("load weights: entries not in the model: " + unknown);
  if (strict && !missing.empty()) throw Error("load weights: model entries missing from the file: " + missing);
}

void save_checkpoint(const std::string& path, const torch::nn::Module& model, CheckpointInfo info,
                     const TrainOptimizer* opt) {
  if (info.git_revision.empty()) info.git_revision = git_revision();
  const auto meta = to_meta(info);
  if (opt) {
    NamedTensors st = opt->state_tensors();
    at::Generator gen = at::detail::getDefaultCPUGenerator();
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      st.emplace_back("__rng__.cpu", gen.get_state());
    }
    save_tensors(optimizer_path(path), st, meta);
  }
  save_tensors(path, model_state(model), meta);
}

CheckpointInfo read_checkpoint_info(const std::string& path) {
  // parse only the header: read the 8-byte length and the JSON
  const SafeTensors st = read_safetensors(path);
  return from_meta(st.metadata, path);
}

CheckpointInfo load_checkpoint(const std::string& path, torch::nn::Module& model, TrainOptimizer* opt,
                               bool restore_rng) {
  std::map<std::string, std::string> meta;
  const NamedTensors w = load_tensors(path, &meta);
  const CheckpointInfo info = from_meta(meta, path);
  NamedTensors ost;
  if (opt) {
    const std::string op = optimizer_path(path);
    std::map<std::string, std::string> ometa;
    ost = load_tensors(op, &ometa);
    const CheckpointInfo oi = from_meta(ometa, op);
    if (oi.epoch != info.epoch || oi.step != info.step)
      throw FileError(op, "optimizer state is from epoch " + std::to_string(oi.epoch) + " step " +
                              std::to_string(oi.step) + " but the weights are from epoch " + std::to_string(info.epoch) +
                              " step " + std::to_string(info.step) + " (interrupted write?)");
  }
  load_model_state(model, w, true);
  if (opt) {
    NamedTensors rest;
    torch::Tensor rng;
    for (auto& [k, v] : ost) {
      if (k == "__rng__.cpu") rng = v;
      else rest.emplace_back(k, v);
    }
    opt->load_state_tensors(rest);
    if (restore_rng && rng.defined()) {
      at::Generator gen = at::detail::getDefaultCPUGenerator();
      std::lock_guard<std::mutex> lock(gen.mutex());
      gen.set_state(rng);
    }
  }
  return info;
}

std::string git_revision() { return build_git_revision(); }

}  // namespace prix::train
