// Feature / target tensors for PRIX from any Scene (wraps features.h). Shapes for the default
// FeatureSpec: camera [3, 256, 1024] float32 in [0, 1]; status [8] float32; trajectory [8, 3]
// float32; agent_states [30, 5] float32; agent_labels [30] bool; bev_semantic_map [128, 256]
// int64. Batch them with torch::stack.
#pragma once
#include <torch/types.h>

#include "prix/data/features.h"

namespace prix::data {

struct SceneFeatures {
  torch::Tensor camera;  // [3, H, W]
  torch::Tensor status;  // [8]
};
struct SceneTargets {
  torch::Tensor trajectory;        // [T, 3]
  torch::Tensor agent_states;      // [A, 5]
  torch::Tensor agent_labels;      // [A] bool
  torch::Tensor bev_semantic_map;  // [Hb, Wb] int64
};

SceneFeatures build_features(const scene::Scene& s, const FeatureSpec& spec = {});
SceneTargets build_targets(const scene::Scene& s, const FeatureSpec& spec = {});

}  // namespace prix::data
