// SceneDataset: a status-only dataset (no cameras) holds its samples in memory after the first
// build, so that the ego-status MLP's 40 epochs do not re-read every scene; what it returns is
// what a fresh build returns, and each call gets its own tensors.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "prix/data/loader.h"
#include "prix/data/source_spec.h"
#include "prix/world/dataset.h"
#include "prix/world/world.h"
#include "../common/scratch.h"

using namespace prix;
namespace fs = std::filesystem;

namespace {
fs::path small_world(const std::string& name) {
  const fs::path dir = fs::path(prix::test_support::scratch_path(name));
  fs::remove_all(dir);
  world::WorldConfig wc;
  wc.camera_width = 240, wc.camera_height = 135;
  world::DatasetOptions d;
  d.out = dir.string(), d.scenes = 12, d.seed = 17, d.progress = false;
  world::generate_dataset(wc, d);
  return dir;
}

void expect_same(const data::Sample& a, const data::Sample& b) {
  EXPECT_EQ(a.token, b.token);
  EXPECT_TRUE(torch::equal(a.status, b.status));
  EXPECT_TRUE(torch::equal(a.trajectory, b.trajectory));
  EXPECT_TRUE(torch::equal(a.agent_states, b.agent_states));
  EXPECT_TRUE(torch::equal(a.agent_labels, b.agent_labels));
  EXPECT_EQ(a.bev_semantic_map.scalar_type(), b.bev_semantic_map.scalar_type());
  EXPECT_TRUE(torch::equal(a.bev_semantic_map, b.bev_semantic_map));
}
}  // namespace

TEST(SceneDataset, StatusOnlySamplesAreKeptInMemoryAndEqualAFreshBuild) {
  const fs::path dir = small_world("loader_memo_world");
  data::FeatureSpec spec;
  data::SceneDataset memo(data::open_scene_source(dir.string()), "train", spec, false);
  data::SceneDataset fresh(data::open_scene_source(dir.string()), "train", spec, false);
  ASSERT_GE(memo.size(), 3u);
  const data::Sample first = memo.get(1);
  EXPECT_EQ(memo.cache_builds(), 1u);
  // Once the scenes are gone a second get can only come from memory; it equals what a second
  // dataset built from the scenes before they were deleted.
  const data::Sample reference = fresh.get(1);
  fs::remove_all(dir / "scenes");
  const data::Sample again = memo.get(1);
  EXPECT_EQ(memo.cache_builds(), 1u);
  expect_same(first, reference);
  expect_same(again, reference);
  EXPECT_THROW(fresh.get(2), std::exception);  // nothing to build from
}

TEST(SceneDataset, MemorySamplesAreCopiesPerCall) {
  const fs::path dir = small_world("loader_copy_world");
  data::SceneDataset ds(data::open_scene_source(dir.string()), "train", data::FeatureSpec{}, false);
  data::Sample a = ds.get(0);
  const data::Sample reference = ds.get(0);
  a.status.add_(100.0);
  a.trajectory.zero_();
  a.bev_semantic_map.fill_(3);
  expect_same(ds.get(0), reference);
  auto batch = ds.collate({0, 1, 2}, 2);
  EXPECT_TRUE(torch::equal(batch.status[0], reference.status));
}

TEST(SceneDataset, CameraSamplesAreNotKeptInMemory) {
  const fs::path dir = small_world("loader_camera_world");
  data::SceneDataset ds(data::open_scene_source(dir.string()), "train", data::FeatureSpec{}, true);
  ds.get(0);
  fs::remove_all(dir / "scenes");
  EXPECT_THROW(ds.get(0), std::exception);  // rebuilt from the scene every time (or a disk cache)
}

// Class-balanced sampling: every scene appears repeats[command] times, in the split's order; the
// oracle is each scene's command read on its own from the source.
TEST(SceneDataset, RepeatByCommandRepeatsEachSceneByItsOwnCommand) {
  const fs::path dir = small_world("repeat_world");
  auto source = data::open_scene_source(dir.string());
  data::FeatureSpec spec;
  data::SceneDataset ds(source, "train", spec, false);
  const auto before = ds.tokens();
  const std::vector<int> repeats = {3, 1, 2, 0};
  std::vector<std::string> expected;
  for (const auto& t : before) {
    const int cmd = static_cast<int>(source->load(t, false).command);
    for (int k = 0; k < repeats[static_cast<size_t>(cmd)]; ++k) expected.push_back(t);
  }
  ASSERT_FALSE(expected.empty());
  ds.repeat_by_command(repeats);
  EXPECT_EQ(ds.tokens(), expected);
  EXPECT_EQ(ds.size(), expected.size());
  // A repeated position builds the same sample as the scene's first copy.
  for (size_t i = 1; i < ds.size(); ++i)
    if (ds.token(i) == ds.token(i - 1)) {
      expect_same(ds.get(i), ds.get(i - 1));
      break;
    }
  data::SceneDataset bad(source, "train", spec, false);
  EXPECT_THROW(bad.repeat_by_command({1, 1, 1}), prix::Error);
  EXPECT_THROW(bad.repeat_by_command({1, -1, 1, 1}), prix::Error);
  EXPECT_THROW(bad.repeat_by_command({0, 0, 0, 0}), prix::Error);
  EXPECT_EQ(bad.tokens(), before);  // a refused call changes nothing
  fs::remove_all(dir);
}
