#include "prix/model/weights.h"

#include <torch/torch.h>

#include <set>
#include <sstream>

#include "prix/core/error.h"

namespace prix::model {

namespace {
void collect(const torch::nn::Module& m, const std::string& prefix, NamedTensors& out) {
  for (auto& p : m.named_parameters(/*recurse=*/false)) out.emplace_back(prefix + p.key(), p.value());
  for (auto& b : m.named_buffers(/*recurse=*/false)) out.emplace_back(prefix + b.key(), b.value());
  for (auto& c : m.named_children()) collect(*c.value(), prefix + c.key() + ".", out);
}
std::string strip_prefixes(std::string k) {
  for (const char* p : {"agent._transfuser_model.", "_transfuser_model."})
    if (k.rfind(p, 0) == 0) return k.substr(std::string(p).size());
  return k;
}
std::string shape_str(c10::IntArrayRef s) {
  std::ostringstream o;
  o << s;
  return o.str();
}
}  // namespace

NamedTensors state_dict(const torch::nn::Module& m) {
  NamedTensors out;
  collect(m, "", out);
  return out;
}

void load_state_dict(torch::nn::Module& m, const NamedTensors& tensors, const std::string& source) {
  auto own = state_dict(m);
  std::map<std::string, torch::Tensor> given;
  for (auto& [k, t] : tensors) given[strip_prefixes(k)] = t;
  std::vector<std::string> problems;
  std::set<std::string> seen;
  for (auto& [k, dst] : own) {
    seen.insert(k);
    auto it = given.find(k);
    if (it == given.end()) {
      problems.push_back("missing key '" + k + "' " + shape_str(dst.sizes()));
    } else if (it->second.sizes() != dst.sizes()) {
      problems.push_back("shape mismatch for '" + k + "': file " + shape_str(it->second.sizes()) + ", model " +
                         shape_str(dst.sizes()));
    }
  }
  for (auto& [k, t] : given)
    if (!seen.count(k)) problems.push_back("unexpected key '" + k + "' " + shape_str(t.sizes()));
  if (!problems.empty()) {
    std::string msg = std::to_string(problems.size()) + " key problem(s), first: ";
    for (size_t i = 0; i < problems.size() && i < 5; ++i) msg += (i ? "; " : "") + problems[i];
    throw FileError(source, "weights do not match the model config: " + msg);
  }
  torch::NoGradGuard g;
  for (auto& [k, dst] : own) {
    const auto& src = given[k];
    if (src.scalar_type() != dst.scalar_type() && !(src.is_floating_point() && dst.is_floating_point()))
      throw FileError(source, "tensor '" + k + "' has dtype " + std::string(c10::toString(src.scalar_type())) +
                                  ", expected " + c10::toString(dst.scalar_type()));
    dst.copy_(src);
  }
}

void save_weights(const std::string& path, const torch::nn::Module& m, const ModelConfig& cfg,
                  std::map<std::string, std::string> meta) {
  meta["format"] = kWeightsFormat;
  meta["model_config"] = cfg.to_yaml();
  save_tensors(path, state_dict(m), meta);
}

void load_weights(const std::string& path, torch::nn::Module& m, std::map<std::string, std::string>* meta) {
  std::map<std::string, std::string> md;
  auto t = load_tensors(path, &md);
  load_state_dict(m, t, path);
  if (meta) *meta = md;
}

}  // namespace prix::model
