// Scene <-> JSON text (the per-scene format of the world dataset, docs/dataset-format.md).
// Camera pixels are not stored in the JSON (only image_path); everything else round-trips
// exactly (doubles are written with shortest round-trip precision).
#pragma once
#include <string>

#include "prix/scene/scene.h"

namespace prix::scene {

constexpr int kSceneFormatVersion = 1;

std::string scene_to_json(const Scene& s, int indent = -1);
// Throws prix::Error naming `source` and the bad field.
Scene scene_from_json(const std::string& text, const std::string& source);

// Applies a rigid transform to every global quantity of the scene (map, ego poses, agents,
// agent velocities, route): p -> T * p. Ego-frame quantities and cameras are unchanged.
void transform_scene(Scene& s, const geom::Pose2& T);

}  // namespace prix::scene
