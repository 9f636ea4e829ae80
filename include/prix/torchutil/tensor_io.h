// torch::Tensor <-> safetensors, and whole state dicts as safetensors files.
#pragma once
#include <torch/types.h>

#include <map>
#include <string>
#include <vector>

#include "prix/core/safetensors.h"

namespace prix {

StTensor to_st(const torch::Tensor& t);             // any CPU/GPU tensor -> bytes (contiguous CPU copy)
torch::Tensor from_st(const StTensor& t, const std::string& name_for_errors = "");

using NamedTensors = std::vector<std::pair<std::string, torch::Tensor>>;

void save_tensors(const std::string& path, const NamedTensors& tensors,
                  const std::map<std::string, std::string>& metadata = {});
// Loads all tensors; metadata (if wanted) into *metadata.
NamedTensors load_tensors(const std::string& path, std::map<std::string, std::string>* metadata = nullptr);

}  // namespace prix
