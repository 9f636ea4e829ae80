// Any bytes as a training recipe YAML (src/train/train_config.cpp, TrainConfig::from_string, as
// `prix train --train` loads it) and as a model config YAML (src/model/config.cpp,
// model_config_from_yaml: ConfigReader + ModelConfig::validate, as `--model` and checkpoint
// metadata load it). What either accepts must come back unchanged through its to_yaml(): the
// trainer writes both next to every run, compares them on --resume, reloads the recipe for
// --epochs and checkpoints carry the model config. For an accepted recipe the schedule must give
// a finite lr at its first and last epochs. Only prix::Error may escape into the catch.
//
// Linked: these two sources, src/train/optim.cpp (schedule_types, schedule_lr) with LibTorch for
// optim.cpp's optimizer half, and prix_core; not the rest of prix_train.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "prix/core/error.h"
#include "prix/model/config.h"
#include "prix/train/optim.h"
#include "prix/train/train_config.h"

namespace {
[[noreturn]] void fail(const std::string& what, const std::string& yaml) {
  std::fprintf(stderr, "%s\n--- written:\n%s\n", what.c_str(), yaml.c_str());
  __builtin_trap();
}

void recipe(const std::string& text, uint8_t epochs_byte) {
  using prix::train::TrainConfig;
  TrainConfig c;
  try {
    c = TrainConfig::from_string(text, "fuzz/train.yaml");
  } catch (const prix::Error&) {
    return;
  }
  const std::string y = c.to_yaml();
  TrainConfig c2;
  try {
    c2 = TrainConfig::from_string(y, "fuzz/train.yaml (written)");
  } catch (const prix::Error& e) {
    fail(std::string("accepted recipe not reloadable from its to_yaml(): ") + e.what(), y);
  }
  if (c2.to_yaml() != y) fail("recipe to_yaml() changed after a reload:\n" + c2.to_yaml(), y);
  if (c2.anchors != c.anchors || c2.encoder_weights != c.encoder_weights || c2.optim.encoder_prefix != c.optim.encoder_prefix ||
      c2.data.feature_cache != c.data.feature_cache || c2.optim.lr_mults != c.optim.lr_mults ||
      c2.schedule.type != c.schedule.type)
    fail("recipe strings changed through to_yaml()", y);
  for (int e : {0, c.schedule.warmup_epochs - 1, c.schedule.warmup_epochs, c.epochs - 1}) {
    if (e < 0 || e >= c.epochs) continue;
    double lr = 0;
    try {
      lr = prix::train::schedule_lr(c.schedule, c.optim.lr, e, c.epochs);
    } catch (const prix::Error& ex) {
      fail("accepted recipe's schedule throws at epoch " + std::to_string(e) + ": " + ex.what(), y);
    }
    if (!std::isfinite(lr) || lr < 0) fail("accepted recipe's lr at epoch " + std::to_string(e) + " is " + std::to_string(lr), y);
  }
  // `prix train --epochs N` sets epochs and reloads the written recipe through the same checks.
  c.epochs = 1 + epochs_byte;
  try {
    (void)TrainConfig::from_string(c.to_yaml(), "fuzz/train.yaml with --epochs");
  } catch (const prix::Error&) {
  }
}

void model_config(const std::string& text) {
  using namespace prix::model;
  ModelConfig c;
  try {
    c = model_config_from_yaml(text, "fuzz/model.yaml");
  } catch (const prix::Error&) {
    return;
  }
  const std::string y = c.to_yaml();
  ModelConfig c2;
  try {
    c2 = model_config_from_yaml(y, "fuzz/model.yaml (written)");
  } catch (const prix::Error& e) {
    fail(std::string("accepted model config not reloadable from its to_yaml(): ") + e.what(), y);
  }
  if (c2.to_yaml() != y) fail("model config to_yaml() changed after a reload:\n" + c2.to_yaml(), y);
  if (c2.name != c.name || c2.cart_dropout != c.cart_dropout || c2.diff_dropout != c.diff_dropout ||
      c2.status_scale != c.status_scale)
    fail("model config values changed through to_yaml()", y);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  recipe(text, size ? data[size / 2] : 0);
  model_config(text);
  return 0;
}
