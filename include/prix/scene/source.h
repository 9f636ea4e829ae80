// Where scenes come from. A SceneSource is one explicit value, made from `--data SPEC`
// (data/source_spec.h) and handed to whoever needs scenes: it names itself, lists the tokens of
// a split and loads a Scene by token. Nothing downstream knows which dataset it reads. Torch-free.
#pragma once
#include <memory>
#include <utility>
#include <string>
#include <vector>

#include "prix/scene/scene.h"

namespace prix::scene {

// NAVSIM v2.2's two-stage mapping entry (its split config's reactive_all_mapping, spec
// navsim-scoring.md 2.7): an original scene, the same log 0.5 s earlier, and the synthetic
// follow-up pairs (now, its previous frame) that start where the first stage ends.
struct TwoStageGroup {
  std::string orig, prev;
  std::vector<std::pair<std::string, std::string>> followups;
};

class SceneSource {
 public:
  virtual ~SceneSource() = default;
  // What the user gave, normalised: "world:/data/w". Recorded in reports and checkpoints.
  virtual std::string name() const = 0;
  // The splits this source offers (e.g. train, val, test; navtest).
  virtual std::vector<std::string> splits() const = 0;
  // Tokens of a split, in the source's order. Throws prix::Error naming the source for an
  // unknown split.
  virtual std::vector<std::string> tokens(const std::string& split) const = 0;
  // One scene; `with_images` decodes the camera images (strictly: a corrupt image is an error).
  // Throws prix::Error / FileError naming the token and the file.
  virtual Scene load(const std::string& token, bool with_images) const = 0;
  // Cheap presence check (no parsing), so a run can refuse an incomplete split before any work.
  virtual bool has(const std::string& token) const = 0;
  // The two-stage groups of the split's scenes; a source without follow-up scenes throws
  // prix::Error saying so (the default).
  virtual std::vector<TwoStageGroup> two_stage_groups(const std::string& split) const;
};

using SceneSourcePtr = std::shared_ptr<const SceneSource>;

}  // namespace prix::scene
