// State dicts under the official names, in PyTorch's state_dict order (each module's own
// parameters, then its own buffers, then its children in registration order), stored as
// safetensors with the model config in `__metadata__` (keys: format, model_config, seed, ...).
#pragma once
#include <torch/nn/module.h>

#include <map>
#include <string>

#include "prix/model/config.h"
#include "prix/torchutil/tensor_io.h"

namespace prix::model {

class PrixModelImpl;

NamedTensors state_dict(const torch::nn::Module& m);

// Copies `tensors` into the module. Keys may carry the official Lightning prefixes
// ("agent._transfuser_model." / "_transfuser_model."), which are stripped. Missing keys,
// unexpected keys and shape mismatches are an error listing the first offending keys.
// Float16/BFloat16/Float64 values are converted to the parameter's dtype.
void load_state_dict(torch::nn::Module& m, const NamedTensors& tensors, const std::string& source);

constexpr const char* kWeightsFormat = "prix-weights/1";

void save_weights(const std::string& path, const torch::nn::Module& m, const ModelConfig& cfg,
                  std::map<std::string, std::string> extra_metadata = {});
// Loads a weights file into m (metadata into *meta if given).
void load_weights(const std::string& path, torch::nn::Module& m, std::map<std::string, std::string>* meta = nullptr);

}  // namespace prix::model
