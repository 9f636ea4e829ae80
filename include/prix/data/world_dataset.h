// Reader of the synthetic world dataset (see prix/world/dataset.h, docs/dataset-format.md),
// re-exported here for data users:
//   auto tokens = prix::data::list_split(dir, "train");
//   prix::scene::Scene s = prix::data::load_scene(dir, tokens[0], /*load_images=*/true);
#pragma once
#include "prix/world/dataset.h"

namespace prix::data {
using world::list_split;
using world::load_scene;
}  // namespace prix::data
