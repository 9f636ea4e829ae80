// `prix forward`: eval-mode forward of a model on tensors from a safetensors file.
#include <chrono>
#include <cmath>
#include <cstdio>

#include "common.h"
#include "prix/core/error.h"
#include "prix/core/log.h"
#include "prix/torchutil/runtime.h"
#include "prix/torchutil/tensor_io.h"
#include "prix/infer/planner.h"
#include "verb.h"

namespace {
struct Opts {
  std::string model, weights, inputs, out, noise = "zero";
  int threads = 0;
  uint64_t seed = 0;
};

prix::app::Verb v("forward", prix::app::tensor_verb_help("forward"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--model", o->model, "model config YAML or preset name")->required();
  sub.add_option("--weights", o->weights, "weights .safetensors")->required();
  sub.add_option("--inputs", o->inputs, "safetensors with camera_feature [B,3,H,W], status_feature [B,8], optional noise [B,20,8,2]")
      ->required();
  sub.add_option("--out", o->out, "output safetensors")->required();
  prix::app::add_threads_option(sub, o->threads, "intra-op threads (default: all cores)");
  sub.add_option("--noise", o->noise, "diffusion noise when the inputs carry none: zero | gaussian")
      ->check(CLI::IsMember({"zero", "gaussian"}))
      ->capture_default_str();
  sub.add_option("--seed", o->seed, "seed for --noise gaussian")->capture_default_str();
  return std::function<int()>([o]() -> int {
    using namespace prix;
    const int th = app::setup_threads(o->threads);
    seed_everything(o->seed);
    model::ModelConfig cfg;
    auto m = app::make_model(o->model, o->weights, &cfg);
    std::map<std::string, std::string> md;
    auto in = load_tensors(o->inputs, &md);
    torch::Tensor cam, status, noise;
    for (auto& [k, t] : in) {
      if (k == "camera_feature") cam = t;
      else if (k == "status_feature") status = t;
      else if (k == "noise") noise = t;
    }
    if (!cam.defined()) throw FileError(o->inputs, "missing tensor 'camera_feature'");
    if (!status.defined()) throw FileError(o->inputs, "missing tensor 'status_feature'");
    auto check_float = [&](torch::Tensor& t, const char* name) {
      if (!t.is_floating_point()) throw FileError(o->inputs, std::string(name) + " must be a float tensor");
      t = t.to(torch::kFloat32);
      if (!torch::isfinite(t).all().item<bool>()) throw FileError(o->inputs, std::string(name) + " contains NaN or Inf");
    };
    check_float(cam, "camera_feature");
    check_float(status, "status_feature");
    if (cam.dim() != 4 || cam.size(1) != 3 || cam.size(2) != cfg.image_h || cam.size(3) != cfg.image_w)
      throw FileError(o->inputs, "camera_feature must be [B,3," + std::to_string(cfg.image_h) + "," +
                                     std::to_string(cfg.image_w) + "] for model " + cfg.name);
    if (status.dim() != 2 || status.size(1) != cfg.status_dim || status.size(0) != cam.size(0))
      throw FileError(o->inputs, "status_feature must be [B," + std::to_string(cfg.status_dim) + "] with B = camera batch");
    if (noise.defined()) {
      check_float(noise, "noise");
      if (noise.dim() != 4 || noise.size(0) != cam.size(0) || noise.size(1) != cfg.num_anchors ||
          noise.size(2) != cfg.num_poses || noise.size(3) != 2)
        throw FileError(o->inputs, "noise must be [B," + std::to_string(cfg.num_anchors) + "," + std::to_string(cfg.num_poses) + ",2]");
    }
    model::ForwardOptions fo;
    fo.noise = o->noise == "gaussian" ? model::NoiseMode::Gaussian : model::NoiseMode::Zero;
    fo.noise_tensor = noise;
    for (auto& w : infer::status_warnings(status)) log_warn("forward: " + w);
    torch::InferenceMode guard;
    auto t0 = std::chrono::steady_clock::now();
    auto out = m->forward(cam, status, fo);
    infer::check_outputs_finite({{"trajectory", out.trajectory},
                                 {"trajectory_modes", out.trajectory_modes},
                                 {"trajectory_scores", out.trajectory_scores},
                                 {"agent_states", out.agent_states},
                                 {"bev_semantic_map", out.bev_semantic_map}},
                                status);
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    // A model without agent / BEV heads (the ego-status MLP) leaves those outputs undefined.
    NamedTensors written;
    for (auto& [name, t] : NamedTensors{{"trajectory", out.trajectory},
                                        {"trajectory_modes", out.trajectory_modes},
                                        {"trajectory_scores", out.trajectory_scores},
                                        {"agent_states", out.agent_states},
                                        {"agent_labels", out.agent_labels},
                                        {"bev_semantic_map", out.bev_semantic_map}})
      if (t.defined()) written.emplace_back(name, t);
    save_tensors(o->out, written,
                 {{"model", cfg.name}, {"noise", noise.defined() ? "given" : o->noise}, {"seed", std::to_string(o->seed)}});
    log_info("forward of " + cfg.name + " on batch " + std::to_string(cam.size(0)) + " with " + std::to_string(th) +
             " threads: " + std::to_string(ms) + " ms; wrote " + o->out);
    return 0;
  });
});
}  // namespace
