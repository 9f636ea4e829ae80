// `prix weights init|info`: freshly initialised official-named state dicts, and what a weights
// file holds.
#include <cstdio>
#include <iostream>

#include "common.h"
#include "prix/core/error.h"
#include "prix/core/safetensors.h"
#include "prix/model/weights.h"
#include "prix/torchutil/runtime.h"
#include "verb.h"

namespace {
struct Opts {
  std::string model, out, file;
  uint64_t seed = 0;
  bool list = false;
};

std::string fmt_count(int64_t n) {
  std::string s = std::to_string(n), o;
  for (size_t i = 0; i < s.size(); ++i) {
    if (i && (s.size() - i) % 3 == 0) o += ',';
    o += s[i];
  }
  return o;
}

prix::app::Verb v("weights", "create or inspect weight files (init | info)", [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.require_subcommand(1);
  auto* init = sub.add_subcommand("init", "write a freshly initialised state dict under the official names");
  init->add_option("--model", o->model, "model config YAML or preset name")->required();
  init->add_option("--seed", o->seed, "initialisation seed")->capture_default_str();
  init->add_option("--out", o->out, "output .safetensors")->required();
  auto* info = sub.add_subcommand("info", "print tensors, parameter count and metadata of a weights file");
  info->add_option("file", o->file, "weights .safetensors")->required();
  info->add_flag("--list", o->list, "list every tensor (default: only the first and last few)");
  return std::function<int()>([o, init, info]() -> int {
    using namespace prix;
    if (init->parsed()) {
      seed_everything(o->seed);
      model::ModelConfig cfg;
      auto m = app::make_model(o->model, "", &cfg);
      model::save_weights(o->out, *m, cfg, {{"seed", std::to_string(o->seed)}});
      std::printf("wrote %s: %s parameters (%s trainable), seed %llu\n", o->out.c_str(),
                  fmt_count(model::count_parameters(*m)).c_str(), fmt_count(model::count_parameters(*m, true)).c_str(),
                  (unsigned long long)o->seed);
      return 0;
    }
    auto st = read_safetensors(o->file);
    int64_t params = 0, buffers = 0;
    for (auto& [n, t] : st.tensors) {
      bool is_buffer = n.find("running_mean") != std::string::npos || n.find("running_var") != std::string::npos ||
                       n.find("num_batches_tracked") != std::string::npos;
      (is_buffer ? buffers : params) += t.numel();
    }
    const size_t N = st.tensors.size();
    for (size_t i = 0; i < N; ++i) {
      if (!o->list && N > 24 && i == 10) std::printf("  ... %zu more (use --list)\n", N - 20);
      if (!o->list && N > 24 && i >= 10 && i < N - 10) continue;
      auto& [n, t] = st.tensors[i];
      std::string shape;
      for (auto d : t.shape) shape += (shape.empty() ? "" : ",") + std::to_string(d);
      std::printf("  %-90s %-5s [%s]\n", n.c_str(), dtype_name(t.dtype), shape.c_str());
    }
    std::printf("tensors: %zu\nparameters: %s\nbuffer elements: %s\n", N, fmt_count(params).c_str(),
                fmt_count(buffers).c_str());
    for (auto& [k, val] : st.metadata) {
      std::string s = val;
      if (s.find('\n') != std::string::npos) {
        std::printf("metadata %s:\n", k.c_str());
        size_t p = 0;
        while (p < s.size()) {
          size_t e = s.find('\n', p);
          std::printf("    %s\n", s.substr(p, e - p).c_str());
          if (e == std::string::npos) break;
          p = e + 1;
        }
      } else {
        std::printf("metadata %s: %s\n", k.c_str(), s.c_str());
      }
    }
    return 0;
  });
});
}  // namespace
