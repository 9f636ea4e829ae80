// The training targets a batch carries (data/loader.h builds them from each scene; the losses,
// train/losses.h, compare the model's outputs with them). Shapes for the main preset (B = batch,
// T = 8 poses, A = 30 agent slots, BEV 128 x 256). In `data` because the loader builds them; the
// model area names them model::PrixTargets (model/outputs.h).
#pragma once
#include <torch/types.h>

namespace prix::data {

struct Targets {
  torch::Tensor trajectory;        // [B,T,3] float
  torch::Tensor agent_states;      // [B,A,5] float
  torch::Tensor agent_labels;      // [B,A] bool or float (1 = valid vehicle)
  torch::Tensor bev_semantic_map;  // [B,Hb,Wb] int64 class ids
};

}  // namespace prix::data
