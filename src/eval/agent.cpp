#include "prix/eval/agent.h"

#include <cmath>
#include <filesystem>
#include <mutex>

#include "prix/core/error.h"
#include "prix/eval/navsim_eval.h"
#include "prix/eval/runner.h"

namespace prix::eval {

namespace fs = std::filesystem;

const char* agent_inputs_name(AgentInputs i) { return i == AgentInputs::Sensors ? "sensors" : "privileged"; }

std::vector<Plan> Agent::plan_batch(const std::vector<AgentFrame>& frames) {
  std::vector<Plan> out;
  out.reserve(frames.size());
  for (auto& f : frames) out.push_back(plan(f));
  return out;
}

std::map<std::string, Plan> Agent::plan_split(scene::SceneSourcePtr source, const std::string& split) {
  std::map<std::string, Plan> out;
  const bool images = needs_images();
  for (auto& token : source->tokens(split)) {
    const scene::Scene s = source->load(token, images);
    out[token] = plan({&s, nullptr});
  }
  return out;
}

void check_plan(const Plan& plan, size_t poses, const std::string& agent, const std::string& token) {
  if (plan.size() != poses)
    throw Error(agent + ": scene " + token + ": plan has " + std::to_string(plan.size()) + " poses, expected " +
                std::to_string(poses));
  for (size_t i = 0; i < plan.size(); ++i)
    if (!std::isfinite(plan[i].x) || !std::isfinite(plan[i].y) || !std::isfinite(plan[i].heading))
      throw Error(agent + ": scene " + token + ": pose " + std::to_string(i) + " is not finite");
}

namespace {

const scene::Scene& scene_of(const AgentFrame& f) {
  if (!f.scene) throw Error("agent called without a scene");
  return *f.scene;
}

class ExpertAgent final : public Agent {
 public:
  std::string name() const override { return "expert"; }
  AgentInputs inputs() const override { return AgentInputs::Privileged; }
  Plan plan(const AgentFrame& f) override { return expert_trajectory(scene_of(f)); }
};

class ConstantVelocityAgent final : public Agent {
 public:
  std::string name() const override { return "constant-velocity"; }
  // It reads only the ego status, but no camera: it needs no images loaded.
  AgentInputs inputs() const override { return AgentInputs::Privileged; }
  Plan plan(const AgentFrame& f) override { return constant_velocity_trajectory(scene_of(f)); }
};

class PdmClosedAgent final : public Agent {
 public:
  std::string name() const override { return "pdm-closed"; }
  AgentInputs inputs() const override { return AgentInputs::Privileged; }
  Plan plan(const AgentFrame& f) override {
    if (f.scorer) return pdm_closed_trajectory(*f.scorer);
    // No scorer from the caller (a closed-loop moment): build the scene's metric cache, whose
    // observation of the other agents is the scene's future frames, as NAVSIM's is.
    const SceneScorer sc(scene_of(f), ScorerVersion::V1_1);
    return pdm_closed_trajectory(sc);
  }
};

class FileAgent final : public Agent {
 public:
  explicit FileAgent(const std::string& path) : path_(path), trajs_(read_trajectories_file(path)) {}
  std::string name() const override { return path_; }  // as given: reports name the file the user named
  AgentInputs inputs() const override { return AgentInputs::Privileged; }  // reads only the token
  Plan plan(const AgentFrame& f) override {
    const auto& s = scene_of(f);
    auto it = trajs_.find(s.token);
    if (it == trajs_.end()) throw Error(path_ + ": no trajectory for scene " + s.token);
    return it->second;
  }

 private:
  std::string path_;
  std::map<std::string, Plan> trajs_;
};

std::mutex g_factory_mutex;
CheckpointAgentFactory& factory() {
  static CheckpointAgentFactory f;
  return f;
}

}  // namespace

AgentPtr make_expert_agent() { return std::make_shared<ExpertAgent>(); }
AgentPtr make_constant_velocity_agent() { return std::make_shared<ConstantVelocityAgent>(); }
AgentPtr make_pdm_closed_agent() { return std::make_shared<PdmClosedAgent>(); }
AgentPtr make_file_agent(const std::string& path) { return std::make_shared<FileAgent>(path); }

void set_checkpoint_agent_factory(CheckpointAgentFactory f) {
  std::lock_guard<std::mutex> lock(g_factory_mutex);
  factory() = std::move(f);
}

const char* agent_spec_forms() {
  return "expert, constant-velocity, pdm-closed, checkpoint:WEIGHTS (a trained prix model or ego-status MLP) or an "
         "existing trajectories FILE (.safetensors / .json)";
}

bool is_checkpoint_spec(const std::string& spec, std::string* weights) {
  static const std::string prefix = "checkpoint:";
  if (spec.compare(0, prefix.size(), prefix) != 0) return false;
  if (weights) *weights = spec.substr(prefix.size());
  return true;
}

AgentPtr parse_agent(const std::string& spec, const AgentOptions& opt) {
  if (spec == "expert") return make_expert_agent();
  if (spec == "constant-velocity") return make_constant_velocity_agent();
  if (spec == "pdm-closed") return make_pdm_closed_agent();
  std::string weights;
  if (is_checkpoint_spec(spec, &weights)) {
    if (weights.empty()) throw Error("--agent checkpoint: needs a weights file (checkpoint:PATH)");
    if (!fs::exists(weights)) throw FileError(weights, "no such checkpoint (--agent checkpoint:PATH)");
    CheckpointAgentFactory f;
    {
      std::lock_guard<std::mutex> lock(g_factory_mutex);
      f = factory();
    }
    if (!f) throw Error("--agent " + spec + ": this program cannot run a trained model (no LibTorch module)");
    return f(weights, opt);
  }
  if (!spec.empty() && fs::is_regular_file(spec)) return make_file_agent(spec);
  throw Error("unknown agent '" + spec + "': use " + agent_spec_forms());
}

}  // namespace prix::eval
