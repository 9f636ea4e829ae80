#include "prix/scene/source.h"

#include "prix/core/error.h"

namespace prix::scene {

std::vector<TwoStageGroup> SceneSource::two_stage_groups(const std::string& split) const {
  throw Error(name() + ": split '" + split +
              "' has no two-stage follow-up scenes (a world generated with two_stage.enabled: true has them)");
}

}  // namespace prix::scene
