#pragma once
#include <string>

#include "prix/model/config.h"

inline std::string preset_path(const std::string& name) {
  return std::string(PRIX_SOURCE_DIR) + "/configs/model/" + name + ".yaml";
}
inline prix::model::ModelConfig preset(const std::string& name) {
  return prix::model::load_model_config(preset_path(name));
}
