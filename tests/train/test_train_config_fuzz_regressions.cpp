// The training recipe and model config readers under the inputs of their libFuzzer target
// (fuzz/fuzz_train_config.cpp): every input the fuzzer found a bug with is kept in
// tests/fixtures/fuzz/train_config/ and replayed here through the same steps as the target, with
// the seed corpus (fuzz/corpus/train_config/: configs/train/*.yaml and configs/model/*.yaml).
// Each must end in a prix::Error or in a config that comes back unchanged through its to_yaml()
// (the trainer writes both next to a run and compares them on --resume, reloads the recipe for
// --epochs, and checkpoints carry the model config).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/model/config.h"
#include "prix/train/optim.h"
#include "prix/train/train_config.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;
using prix::model::ModelConfig;
using prix::train::TrainConfig;

// Returns true when the text was accepted as a recipe.
bool recipe_steps(const std::string& text) {
  TrainConfig c;
  try {
    c = TrainConfig::from_string(text, "fuzz/train.yaml");
  } catch (const Error&) {
    return false;
  }
  const std::string y = c.to_yaml();
  TrainConfig c2;
  EXPECT_NO_THROW(c2 = TrainConfig::from_string(y, "fuzz/train.yaml (written)")) << y;
  EXPECT_EQ(c2.to_yaml(), y);
  EXPECT_EQ(c2.anchors, c.anchors);
  EXPECT_EQ(c2.encoder_weights, c.encoder_weights);
  EXPECT_EQ(c2.optim.encoder_prefix, c.optim.encoder_prefix);
  EXPECT_EQ(c2.data.feature_cache, c.data.feature_cache);
  EXPECT_EQ(c2.optim.lr_mults, c.optim.lr_mults);
  for (int e : {0, c.schedule.warmup_epochs - 1, c.schedule.warmup_epochs, c.epochs - 1}) {
    if (e < 0 || e >= c.epochs) continue;
    double lr = -1;
    EXPECT_NO_THROW(lr = train::schedule_lr(c.schedule, c.optim.lr, e, c.epochs)) << "epoch " << e;
    EXPECT_TRUE(std::isfinite(lr) && lr >= 0) << "epoch " << e << ": " << lr;
  }
  return true;
}

// Returns true when the text was accepted as a model config.
bool model_steps(const std::string& text) {
  ModelConfig c;
  try {
    c = model::model_config_from_yaml(text, "fuzz/model.yaml");
  } catch (const Error&) {
    return false;
  }
  const std::string y = c.to_yaml();
  ModelConfig c2;
  EXPECT_NO_THROW(c2 = model::model_config_from_yaml(y, "fuzz/model.yaml (written)")) << y;
  EXPECT_EQ(c2.to_yaml(), y);
  EXPECT_EQ(c2.name, c.name);
  EXPECT_EQ(c2.cart_dropout, c.cart_dropout);
  EXPECT_EQ(c2.diff_dropout, c.diff_dropout);
  EXPECT_EQ(c2.status_scale, c.status_scale);
  return true;
}
}  // namespace

TEST(TrainConfigFuzzRegressions, KeptInputsAndSeedsEndInErrorOrARoundTrip) {
  size_t n = 0, recipes = 0, models = 0;
  for (const char* base : {"/tests/fixtures/fuzz/train_config", "/fuzz/corpus/train_config"}) {
    const fs::path dir = PRIX_SOURCE_DIR + std::string(base);
    if (!fs::exists(dir)) continue;
    for (auto& e : fs::directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      SCOPED_TRACE(e.path().string());
      const std::string text = read_file(e.path().string());
      recipes += recipe_steps(text);
      models += model_steps(text);
      ++n;
    }
  }
  EXPECT_GE(n, 16u);
  EXPECT_GE(recipes, 4u);   // every configs/train/*.yaml seed is a valid recipe
  EXPECT_GE(models, 12u);   // every configs/model/*.yaml seed is a valid model config
}

// Found by fuzz_train_config: a raw byte that is not UTF-8 (0xE4 before "cart_mode") inside a
// recipe string; yaml-cpp read it as it is and wrote it back as U+FFFD in the quoted string
// to_yaml() makes, so the reloaded encoder_prefix differed. Now every config refuses it, naming
// the field.
TEST(TrainConfigFuzzRegressions, NonUtf8StringIsAConfigErrorNamingTheField) {
  const std::string crash =
      read_file(PRIX_SOURCE_DIR + std::string("/tests/fixtures/fuzz/train_config/crash-5802eee92b2c253a9b492fd7795dbdd62a4e0aa5"));
  try {
    (void)TrainConfig::from_string(crash, "crash.yaml");
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("optimizer.encoder_prefix"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not UTF-8"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)TrainConfig::from_string("anchors: \"/data/caf\xe9.safetensors\"\n", "t"), ConfigError);
  EXPECT_THROW((void)TrainConfig::from_string("optimizer: {lr_mults: {\"head\xff.\": 2}}\n", "t"), ConfigError);
  EXPECT_THROW((void)model::model_config_from_yaml("name: \"\xc0\xaf\"\n", "t"), ConfigError);  // overlong '/'
  // UTF-8 text itself is fine, and comes back unchanged.
  const auto ok = TrainConfig::from_string("anchors: \"/data/caf\xc3\xa9 \xe2\x82\xac: x.safetensors\"\n", "t");
  EXPECT_EQ(ok.anchors, "/data/caf\xc3\xa9 \xe2\x82\xac: x.safetensors");
  EXPECT_EQ(TrainConfig::from_string(ok.to_yaml(), "t").anchors, ok.anchors);
}

// Found by review before the first fuzz run (the target's round trip checks them): to_yaml()
// wrote the model name unquoted ("name: prix: tiny #2" does not load again, so a checkpoint of
// such a model could not be read back), dropouts with 6 significant digits and status_scale with
// 9. The presets' text is unchanged.
TEST(TrainConfigFuzzRegressions, ModelConfigToYamlLoadsBackTheSameConfig) {
  const std::string dir = PRIX_SOURCE_DIR + std::string("/tests/fixtures/fuzz/train_config/");
  const ModelConfig named = model::model_config_from_yaml(read_file(dir + "review-model-name-colon.yaml"), "t");
  EXPECT_EQ(named.name, "prix: tiny #2");
  EXPECT_EQ(model::model_config_from_yaml(named.to_yaml(), "t").name, "prix: tiny #2");
  const ModelConfig digits = model::model_config_from_yaml(read_file(dir + "review-model-digits.yaml"), "t");
  const ModelConfig back = model::model_config_from_yaml(digits.to_yaml(), "t");
  EXPECT_EQ(back.cart_dropout, 0.1234567);
  EXPECT_EQ(back.diff_dropout, 0.30000000000000004);
  EXPECT_EQ(back.status_scale, digits.status_scale);
  EXPECT_NE(digits.to_yaml().find("cart_dropout: 0.1234567\n"), std::string::npos) << digits.to_yaml();
  const std::string tiny = model::load_model_config(PRIX_SOURCE_DIR + std::string("/configs/model/prix-tiny.yaml")).to_yaml();
  EXPECT_NE(tiny.find("name: prix-tiny\n"), std::string::npos) << tiny;
  EXPECT_NE(tiny.find("cart_dropout: 0.1\n"), std::string::npos) << tiny;
  EXPECT_NE(tiny.find("status_scale: [1, 1, 1, 1, 0.1, 0.1, 1, 1]\n"), std::string::npos) << tiny;
}

// Found by review while the target ran: every ConfigReader walked the parsed tree for duplicate
// keys, and an alias is the anchored node itself, so 24 nested aliases (500 bytes) were 2^24
// values to walk (a hang of minutes; the world config and checkpoint metadata go through the same
// reader). The walk is now charged against 16x the text's size; aliases themselves still work.
TEST(TrainConfigFuzzRegressions, NestedAliasesAreRefusedNotWalked) {
  const std::string bomb = read_file(PRIX_SOURCE_DIR + std::string("/tests/fixtures/fuzz/train_config/review-alias-expansion.yaml"));
  for (int which = 0; which < 2; ++which) {
    try {
      if (which == 0) (void)TrainConfig::from_string(bomb, "bomb.yaml");
      else (void)model::model_config_from_yaml(bomb, "bomb.yaml");
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("aliases"), std::string::npos) << e.what();
    }
  }
  const auto c = TrainConfig::from_string("loss: {trajectory_weight: &w 3.5, agent_box_weight: *w}\n", "t");
  EXPECT_EQ(c.loss.agent_box_weight, 3.5);
}
