// The `checkpoint:WEIGHTS` agent: a trained DrivingModel (PRIX, its presets, the ego-status MLP)
// behind the eval::Agent interface. Loaded once; plans one frame, a batch of frames, or a whole
// split streamed through the batched loader (the path `prix eval` has always scored, so its
// numbers do not move). Every path runs the same eval-mode forward as infer::predict_dataset.
#pragma once
#include <memory>
#include <mutex>
#include <string>

#include "prix/data/features.h"
#include "prix/eval/agent.h"
#include "prix/model/driving_model.h"

namespace prix::infer {

class CheckpointAgent final : public eval::Agent {
 public:
  // weights: a prix weights / checkpoint safetensors with model_config metadata.
  CheckpointAgent(const std::string& weights, const eval::AgentOptions& opt);
  std::string name() const override { return name_; }
  // The ego-status MLP reads no camera: it is still a sensor agent (status only), but needs no images.
  eval::AgentInputs inputs() const override { return eval::AgentInputs::Sensors; }
  eval::Plan plan(const eval::AgentFrame& frame) override;
  std::vector<eval::Plan> plan_batch(const std::vector<eval::AgentFrame>& frames) override;
  std::map<std::string, eval::Plan> plan_split(scene::SceneSourcePtr source, const std::string& split) override;
  bool needs_images() const override { return reads_camera(); }
  bool thread_safe() const override { return true; }  // forward passes are serialised inside
  bool prefers_split() const override { return true; }
  bool reads_camera() const;
  const model::DrivingModel& model() const { return model_; }

 private:
  std::string weights_, name_;
  eval::AgentOptions opt_;
  model::DrivingModel model_{nullptr};
  data::FeatureSpec spec_;
  std::mutex mutex_;
};

// The factory parse_agent uses (installed by the tensor module / the tensor verbs).
eval::AgentPtr make_checkpoint_agent(const std::string& weights, const eval::AgentOptions& opt);

}  // namespace prix::infer
