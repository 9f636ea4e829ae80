// Plans every scene of a dataset split with a model (eval mode, batched): the bridge between a
// trained network and the scorers (`prix eval --agent checkpoint:...`, validation PDMS, demo).
#pragma once
#include <map>
#include <string>
#include <vector>

#include "prix/data/loader.h"
#include "prix/geom/types.h"
#include "prix/model/driving_model.h"

namespace prix::infer {

struct PredictOptions {
  int batch = 8;
  int workers = 2;
  bool progress = true;
  model::NoiseMode noise = model::NoiseMode::Zero;
  // Diagnostic: instead of the highest-scoring mode, take the mode whose regression is nearest
  // (mean xy distance) to the logged expert trajectory. Its PDMS bounds what a perfect mode
  // classifier would reach, separating classification errors from regression errors.
  bool oracle_mode = false;
  int denoising_steps = 2;  // diffusion head only (HeadOptions::denoising_steps); official 2
};

// token -> 8 poses (ego frame). The model is put in eval mode and restored to its previous mode.
std::map<std::string, std::vector<geom::Pose2>> predict_dataset(model::DrivingModel m, const data::SceneDataset& ds,
                                                                const PredictOptions& opt);

// The FeatureSpec a model preset needs (= model::feature_spec_for, model/feature_spec.h).
data::FeatureSpec feature_spec_for(const model::ModelConfig& cfg);

}  // namespace prix::infer
