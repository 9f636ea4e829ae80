// Helpers shared by the verbs: config lookup, model construction, thread setup.
#pragma once
#include <map>
#include <memory>
#include <vector>

#include "prix/geom/types.h"
#include <string>

#include "prix/model/config.h"
#include "prix/model/driving_model.h"
#include "prix/scene/source.h"
#include "prix/train/trainer.h"

namespace prix::app {

// A model config path, or a preset name ("prix-tiny") looked up in ./configs/model and in the
// configs/ folder next to the executable's source tree.
std::string resolve_model_config(const std::string& arg);
// A file under the repository, e.g. "configs/train/tiny.yaml": the current directory first, then
// beside the binary (the same places as the model presets).
std::string resolve_config(const std::string& rel);

// Builds the model from a config (and weights, if given), in eval mode, with `threads` set.
model::DrivingModel make_model(const std::string& config_arg, const std::string& weights, model::ModelConfig* cfg_out);

// The trainer's validation (train::ValidationHook): the model plans the validation split the way
// `prix eval --agent checkpoint:` plans (infer::predict_dataset) and the plans are scored with
// NAVSIM v1.1 PDMS through the agent interface and eval::summarize, so validation.csv and eval of
// the same weights give the same numbers. `threads` scenes are scored at once (<= 0: all cores).
train::ValidationHook pdms_validation(int threads);
// loss_curves.png and lr.png of a run folder from its metrics.csv (train/run_folder.h).
void plot_run_curves(const std::string& run_dir);

// Sets torch's intra-op threads (<= 0: all cores) and returns the count.
int setup_threads(int threads);

}  // namespace prix::app
