// `prix` is two binaries: the light executable (torch-free verbs: world, convert, eval, show;
// starts in a few tens of ms) and libprix_tensor.so (the verbs that run the model: train, plan,
// forward, bench, demo, anchors, weights, and checkpoint agents for eval), loaded with dlopen only
// when a command line needs it. Loading LibTorch's ~290 shared libraries is what made every
// `prix` call take 1.3-1.6 s to start (docs/benchmarks.md, "Start-up").
#pragma once
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "prix/eval/agent.h"
#include "prix/geom/types.h"
#include "prix/scene/source.h"
#include "verb.h"

namespace prix::app {

// What the module hands the executable (apps/prix/tensor_entry.cpp). Plain C++ types only: both
// sides are built from the same headers by the same compiler.
struct TensorApi {
  int abi = 0;  // kTensorAbi of the module's build
  std::vector<VerbInfo> verbs;
  // The `checkpoint:WEIGHTS` agent (eval/agent.h's factory): a trained model behind the Agent
  // interface, for the light verbs (eval, drive). LibTorch errors arrive as prix::Error.
  eval::AgentPtr (*make_checkpoint_agent)(const std::string& weights, const eval::AgentOptions& opt) = nullptr;
};
constexpr int kTensorAbi = 3;
// Exported by the module: extern "C" const TensorApi* prix_tensor_api();
using TensorApiFn = const TensorApi* (*)();

// Names and one-line help of the module's verbs, known without loading it (`prix --help`); the
// loader checks them against the module's own list.
const std::vector<std::pair<std::string, std::string>>& tensor_verb_table();

// Whether a command line needs the module: a tensor verb, or `eval` / `drive` with a checkpoint agent.
bool needs_tensors(int argc, char** argv);

// Loads the module once (next to the executable, or $PRIX_TENSOR_MODULE). Throws prix::Error
// naming the file when it is missing, broken or of another build.
const TensorApi& tensor_api();

}  // namespace prix::app
