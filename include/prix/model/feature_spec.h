// The inputs and targets a model config needs from the feature builders (data/features.h): the
// camera size, the BEV raster, agents and poses; the one mapping training, inference and the
// checkpoint agent share.
#pragma once
#include "prix/data/features.h"
#include "prix/model/config.h"

namespace prix::model {

data::FeatureSpec feature_spec_for(const ModelConfig& cfg);

}  // namespace prix::model
