// `prix train --epochs N` over the shipped tiny recipe (issue 35): a one-epoch smoke run is run,
// not refused for its warm-up, and the change is said.
#include <gtest/gtest.h>

#include <cmath>

#include "prix/core/error.h"
#include "prix/train/optim.h"
#include "prix/train/train_config.h"

using namespace prix;
using namespace prix::train;

namespace {
TrainConfig tiny() { return TrainConfig::from_file(std::string(PRIX_SOURCE_DIR) + "/configs/train/tiny.yaml"); }
}  // namespace

TEST(EpochsOverride, OneEpochIsASmokeRunAtTheBaseRate) {
  TrainConfig c = tiny();
  ASSERT_EQ(c.schedule.type, "warmup_cos");
  ASSERT_EQ(c.schedule.warmup_epochs, 1);
  const std::string note = override_epochs(c, 1, "tiny.yaml with --epochs 1");
  EXPECT_EQ(note, "--epochs 1: a one-epoch smoke run: no warm-up (the recipe's is 1 epoch(s)), constant learning rate at the recipe's base");
  EXPECT_EQ(c.epochs, 1);
  EXPECT_EQ(c.schedule.type, "constant");
  EXPECT_EQ(schedule_lr(c.schedule, 1e-4, 0, 1), 1e-4);
}

TEST(EpochsOverride, AShorterRunShortensTheWarmUpAndKeepsTheRest) {
  TrainConfig c = tiny();
  c.schedule.warmup_epochs = 3;
  c = TrainConfig::from_string(c.to_yaml(), "t");
  EXPECT_EQ(override_epochs(c, 3, "t"), "--epochs 3: warm-up shortened from 3 to 2 epoch(s) to fit the run");
  EXPECT_EQ(c.schedule.warmup_epochs, 2);
  // A run long enough keeps the recipe's schedule, and says nothing.
  TrainConfig d = tiny();
  EXPECT_EQ(override_epochs(d, 5, "t"), "");
  EXPECT_EQ(d.schedule.type, "warmup_cos");
  EXPECT_EQ(d.schedule.warmup_epochs, 1);
  EXPECT_EQ(d.epochs, 5);
  EXPECT_THROW(override_epochs(d, 0, "t"), Error);
}
