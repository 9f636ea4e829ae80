// FLOPs per forward pass, counted from the architecture and the shapes that flow through it
// (2 FLOPs per multiply-add of every convolution, linear layer and attention product; norms,
// activations, pooling and resampling are not counted). `counted` reflects the planner options:
// value_proj once per frame or per step, the auxiliary heads or not.
#pragma once
#include <map>
#include <string>

#include "prix/model/config.h"

namespace prix::infer {

struct FlopCount {
  std::map<std::string, double> by_part;  // encoder, cart, fpn, memory, decoder, head, aux
  double total() const;
};

// The ResNet encoder alone at an H x W input (for the check against published ResNet figures).
double resnet_encoder_flops(const std::string& arch, int base_width, int H, int W);

FlopCount count_flops(const model::ModelConfig& cfg, int batch, bool value_proj_per_frame, bool aux_heads);

}  // namespace prix::infer
