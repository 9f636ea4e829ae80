// Precompiled header for the LibTorch-heavy targets (model, data, train, infer, their tests, the
// `prix` command). Parsing torch/torch.h costs ~30 s per translation unit; precompiling it once
// keeps a clean build on 2 cores within minutes.
#pragma once
#include <torch/torch.h>
#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <vector>
