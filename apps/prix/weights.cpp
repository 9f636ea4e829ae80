// `prix weights init|info|import|export`: freshly initialised official-named state dicts (from
// ImageNet encoders if asked), what a weights file or PyTorch checkpoint holds, and the way in
// from and out to PyTorch (docs/weights.md).
#include <cstdio>
#include <iostream>

#include "common.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/safetensors.h"
#include "prix/io/checkpoint.h"
#include "prix/model/import.h"
#include "prix/model/weights.h"
#include "prix/torchutil/runtime.h"
#include "verb.h"

namespace {
struct Opts {
  std::string model, out, file, encoder, format = "lightning";
  uint64_t seed = 0;
  bool list = false;
};

std::string join(const std::vector<std::string>& xs, const std::string& sep) {
  std::string o;
  for (size_t i = 0; i < xs.size(); ++i) o += (i ? sep : "") + xs[i];
  return o;
}

// Key mismatches: every problem on stderr, then the one error line.
template <class F>
prix::model::KeyReport with_listing(F f) {
  try {
    return f();
  } catch (const prix::model::KeyMismatch& e) {
    std::fprintf(stderr, "%s\n", e.report.problems().c_str());
    throw;
  }
}

bool is_safetensors_bytes(const std::string& path) {
  std::string head = prix::read_file(path).substr(0, 4);
  return !(head.size() >= 4 && head.compare(0, 4, "PK\x03\x04", 4) == 0) && !(head.size() && (uint8_t)head[0] == 0x80);
}

void print_tensors(const std::vector<std::pair<std::string, prix::StTensor>>& ts, bool list) {
  const size_t N = ts.size();
  for (size_t i = 0; i < N; ++i) {
    if (!list && N > 24 && i == 10) std::printf("  ... %zu more (use --list)\n", N - 20);
    if (!list && N > 24 && i >= 10 && i < N - 10) continue;
    auto& [n, t] = ts[i];
    std::string shape;
    for (auto d : t.shape) shape += (shape.empty() ? "" : ",") + std::to_string(d);
    std::printf("  %-90s %-5s [%s]\n", n.c_str(), prix::dtype_name(t.dtype), shape.c_str());
  }
}

std::string fmt_count(int64_t n) {
  std::string s = std::to_string(n), o;
  for (size_t i = 0; i < s.size(); ++i) {
    if (i && (s.size() - i) % 3 == 0) o += ',';
    o += s[i];
  }
  return o;
}

// weights init: a fresh state dict (ImageNet encoder weights in if asked).
int weights_init(const Opts& o) {
  using namespace prix;
  seed_everything(o.seed);
  model::ModelConfig cfg;
  auto m = app::make_model(o.model, "", &cfg);
  std::map<std::string, std::string> meta{{"seed", std::to_string(o.seed)}};
  if (!o.encoder.empty()) {
    std::vector<std::string> dropped;
    auto r = with_listing([&] { return model::init_encoder(*m, o.encoder, &dropped); });
    std::printf("encoder from %s: %zu tensors filled, %zu kept (%s), dropped %s\n", o.encoder.c_str(), r.filled.size(), r.kept.size(),
                r.kept.empty() ? "-" : "num_batches_tracked", dropped.empty() ? "nothing" : join(dropped, ", ").c_str());
    meta["encoder_weights"] = o.encoder;
    meta["encoder_sha256"] = io::read_checkpoint(o.encoder, false).sha256;
  }
  model::save_weights(o.out, *m, cfg, meta);
  std::printf("wrote %s: %s parameters (%s trainable), seed %llu\n", o.out.c_str(), fmt_count(model::count_parameters(*m)).c_str(),
              fmt_count(model::count_parameters(*m, true)).c_str(), (unsigned long long)o.seed);
  return 0;
}

// weights import: an official PyTorch checkpoint, key for key, into prix weights.
int weights_import(const Opts& o) {
  using namespace prix;
  io::Checkpoint ck = io::read_checkpoint(o.file);
  model::ModelConfig cfg;
  auto m = app::make_model(o.model, "", &cfg);
  std::printf("%s: %s, %zu tensors, sha256 %s\n", o.file.c_str(), ck.format.c_str(), ck.tensors.size(), ck.sha256.c_str());
  for (auto& [dt, n] : ck.converted) std::printf("converted %d %s tensors to F32\n", n, dt.c_str());
  if (!ck.dropped.empty()) std::printf("dropped: %s\n", join(ck.dropped, "; ").c_str());
  auto r = with_listing([&] { return model::import_checkpoint(*m, ck); });
  std::string conv;
  for (auto& [dt, n] : ck.converted) conv += (conv.empty() ? "" : ", ") + dt + ": " + std::to_string(n);
  model::save_weights(o.out, *m, cfg,
                      {{"source_file", o.file}, {"source_sha256", ck.sha256}, {"source_format", ck.format},
                       {"dropped", join(ck.dropped, "\n")}, {"converted_to_f32", conv}});
  std::printf("all %zu keys match %s: 0 missing, 0 unexpected, 0 mis-shaped\nwrote %s\n", r.filled.size(), cfg.name.c_str(),
              o.out.c_str());
  return 0;
}

// weights export: prix weights as a PyTorch file.
int weights_export(const Opts& o) {
  using namespace prix;
  auto st = read_safetensors(o.file);
  auto it = st.metadata.find("model_config");
  if (it == st.metadata.end()) throw FileError(o.file, "no model_config in the metadata (not prix weights)");
  auto cfg = model::model_config_from_yaml(it->second, o.file + ":__metadata__.model_config");
  auto m = model::create_model(cfg);
  model::load_weights(o.file, *m);
  // The official model has no status scaling: fold it into the first layer so the exported
  // weights give the same outputs there.
  const bool folded = !cfg.status_scale.empty();
  m->fold_status_scale();
  const auto form = o.format == "lightning" ? model::ExportForm::Lightning : model::ExportForm::StateDict;
  model::export_torch(*m, form, o.out);
  std::printf("wrote %s: %zu tensors, %s form%s\n", o.out.c_str(), model::state_dict(*m).size(), o.format.c_str(),
              folded ? ", status_scale folded into _status_encoding.weight" : "");
  return 0;
}

// weights info: a PyTorch file's tensors, or a safetensors file's tensors, counts and metadata.
int weights_info(const Opts& o) {
  using namespace prix;
  if (!is_safetensors_bytes(o.file)) {
    io::Checkpoint ck = io::read_checkpoint(o.file, false);
    std::printf("%s: %s, sha256 %s\n", o.file.c_str(), ck.format.c_str(), ck.sha256.c_str());
    print_tensors(ck.tensors, o.list);
    int64_t n = 0;
    for (auto& [k, t] : ck.tensors) n += t.numel();
    std::printf("tensors: %zu (official names)\nelements: %s\n", ck.tensors.size(), fmt_count(n).c_str());
    for (auto& d : ck.dropped) std::printf("not weights: %s\n", d.c_str());
    return 0;
  }
  auto st = read_safetensors(o.file);
  int64_t params = 0, buffers = 0;
  for (auto& [n, t] : st.tensors) {
    bool is_buffer = n.find("running_mean") != std::string::npos || n.find("running_var") != std::string::npos ||
                     n.find("num_batches_tracked") != std::string::npos;
    (is_buffer ? buffers : params) += t.numel();
  }
  print_tensors(st.tensors, o.list);
  std::printf("tensors: %zu\nparameters: %s\nbuffer elements: %s\n", st.tensors.size(), fmt_count(params).c_str(), fmt_count(buffers).c_str());
  for (auto& [k, val] : st.metadata) {
    if (val.find('\n') == std::string::npos) {
      std::printf("metadata %s: %s\n", k.c_str(), val.c_str());
      continue;
    }
    std::printf("metadata %s:\n", k.c_str());
    for (size_t p = 0; p < val.size();) {
      size_t e = val.find('\n', p);
      std::printf("    %s\n", val.substr(p, e - p).c_str());
      if (e == std::string::npos) break;
      p = e + 1;
    }
  }
  return 0;
}

prix::app::Verb v("weights", prix::app::tensor_verb_help("weights"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.require_subcommand(1);
  auto* init = sub.add_subcommand("init", "write a freshly initialised state dict under the official names");
  init->add_option("--model", o->model, "model config YAML or preset name")->required();
  init->add_option("--seed", o->seed, "initialisation seed")->capture_default_str();
  init->add_option("--out", o->out, "output .safetensors")->required();
  init->add_option("--encoder", o->encoder,
                   "ImageNet ResNet weights for _backbone.encoder (timm model.safetensors or torchvision resnet*.pth)");
  auto* info = sub.add_subcommand("info", "print tensors, parameter count and metadata of a weights file or PyTorch checkpoint");
  info->add_option("file", o->file, "weights .safetensors, .ckpt, .pth, .pt or .bin")->required();
  info->add_flag("--list", o->list, "list every tensor (default: only the first and last few)");
  auto* imp = sub.add_subcommand("import", "official PyTorch weights (.ckpt, .pth, .pt, .bin, .safetensors) -> prix weights");
  imp->add_option("file", o->file, "checkpoint or state dict")->required();
  imp->add_option("--model", o->model, "model config YAML or preset name the weights belong to")->required();
  imp->add_option("--out", o->out, "output .safetensors")->required();
  auto* exp = sub.add_subcommand("export", "prix weights -> a PyTorch file (torch.load(f, weights_only=True))");
  exp->add_option("file", o->file, "prix weights .safetensors (with model_config metadata)")->required();
  exp->add_option("--format", o->format, "lightning: {'state_dict': {'agent._transfuser_model.'+k: ...}}; state-dict: bare OrderedDict")
      ->check(CLI::IsMember({"lightning", "state-dict"}))
      ->capture_default_str();
  exp->add_option("--out", o->out, "output .ckpt / .pth")->required();
  return std::function<int()>([o, init, imp, exp]() -> int {
    if (init->parsed()) return weights_init(*o);
    if (imp->parsed()) return weights_import(*o);
    if (exp->parsed()) return weights_export(*o);
    return weights_info(*o);
  });
});
}  // namespace
