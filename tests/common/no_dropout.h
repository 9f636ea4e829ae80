// Sets every dropout layer of a module to p = 0, so a training-mode forward is a fixed function
// (tests that fit, compare or repeat forwards).
#pragma once
#include <torch/nn/module.h>
#include <torch/nn/modules/dropout.h>

#include "prix/model/dropout.h"

namespace prix::test_support {

inline void disable_dropout(torch::nn::Module& m) {
  for (auto& mod : m.modules()) {
    if (auto* d = mod->as<torch::nn::DropoutImpl>()) d->options.p(0.0);
    if (auto* d = mod->as<prix::model::DropoutImpl>()) d->p = 0.0;
  }
}

}  // namespace prix::test_support
