// The one `--data SPEC` parser: every verb that reads scenes gets its SceneSource here.
//
//   world:DIR     a prix dataset folder (docs/dataset-format.md): the synthetic world, or data
//                 converted into that format. A bare DIR means the same.
//   navsim:[ROOT][,split=NAME][,filter=FILE.yaml][,maps=DIR][,logs=DIR][,blobs=DIR]
//                 NAVSIM / OpenScene log pickles + camera blobs + nuPlan maps (scene/navsim.h);
//                 ROOT defaults to $OPENSCENE_DATA_ROOT, maps to $NUPLAN_MAPS_ROOT
//   nuscenes:ROOT[,version=v1.0-trainval|v1.0-mini]   nuScenes tables + keyframe images
//                 (scene/nuscenes.h); version defaults to v1.0-trainval
#pragma once
#include <string>
#include <vector>

#include "prix/scene/source.h"

namespace prix::data {

// Throws prix::Error naming the spec (unknown kind, missing folder, ...).
scene::SceneSourcePtr open_scene_source(const std::string& spec);

// The kinds open_scene_source understands, for --help texts.
const std::vector<std::string>& scene_source_kinds();

}  // namespace prix::data
