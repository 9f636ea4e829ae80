// Training checkpoints: two safetensors files written atomically (temp file + rename).
//
//   <path>                      model weights by their official names (parameters and buffers,
//                               PyTorch state_dict order via model::state_dict), and a
//                               `__metadata__` with format "prix-checkpoint", format_version,
//                               config (train YAML), model_config (model YAML, the key
//                               model::save_weights uses, so model::load_weights reads it too),
//                               seed, git_revision, epoch, step, plus "extra.<key>" entries.
//   <path minus .safetensors>.optim.safetensors
//                               AdamW state per parameter name (see TrainOptimizer::
//                               state_tensors), the CPU RNG state ("__rng__.cpu", uint8), and the
//                               same epoch/step metadata.
//
// The optimizer file is written first, then the weights; load checks that both carry the same
// epoch and step, so a crash between the two writes is detected, never silently mixed.
#pragma once
#include <torch/nn/module.h>

#include <cstdint>
#include <map>
#include <string>

#include "prix/torchutil/tensor_io.h"

namespace prix::train {

class TrainOptimizer;

constexpr int kCheckpointFormatVersion = 1;

struct CheckpointInfo {
  int format_version = kCheckpointFormatVersion;
  std::string config_yaml;        // effective train config (TrainConfig::to_yaml)
  std::string model_config_yaml;  // effective model config (ModelConfig::to_yaml); may be empty
  uint64_t seed = 0;
  std::string git_revision;  // filled by save_checkpoint from git_revision() when empty
  int64_t epoch = 0;         // epochs completed
  int64_t step = 0;          // optimizer steps completed
  std::map<std::string, std::string> extra;
};

// "run/epoch_3.safetensors" -> "run/epoch_3.optim.safetensors".
std::string optimizer_path(const std::string& weights_path);

// Parameters and buffers by name in PyTorch state_dict order, detached CPU copies.
NamedTensors model_state(const torch::nn::Module& model);
// Copies tensors into the model by name. strict: every model entry must be present and every
// file entry must exist in the model, with equal shapes (else prix::Error listing them).
void load_model_state(torch::nn::Module& model, const NamedTensors& state, bool strict = true);

// Saves weights (and, if opt != nullptr, the optimizer file with the CPU RNG state).
void save_checkpoint(const std::string& path, const torch::nn::Module& model, CheckpointInfo info,
                     const TrainOptimizer* opt = nullptr);
// Loads weights into model (strict) and, if opt != nullptr, the optimizer state; with
// restore_rng also the CPU RNG state. Returns the metadata.
CheckpointInfo load_checkpoint(const std::string& path, torch::nn::Module& model, TrainOptimizer* opt = nullptr,
                               bool restore_rng = true);
// Metadata only (cheap: header of the weights file).
CheckpointInfo read_checkpoint_info(const std::string& path);

// The revision the binary was built from (core/build_info.h), not the working directory's.
std::string git_revision();

}  // namespace prix::train
