// The one agent interface (NAVSIM's AbstractAgent): what an agent needs to see and
// `plan(...)`, for one frame or a batch. Every runner takes an Agent — `prix eval` (open loop),
// `prix drive` (closed loop), the demo, trainer validation, `prix plan --scene` — and no scorer
// knows which agent it scores. A new kind of agent is one class (one file) plus one line in
// parse_agent. Torch-free: the checkpoint agent lives in the tensor module
// (infer/checkpoint_agent.h) and reaches parse_agent through set_checkpoint_agent_factory.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "prix/geom/types.h"
#include "prix/scene/scene.h"
#include "prix/scene/source.h"

namespace prix::eval {

class SceneScorer;

// What an agent looks at. Sensors: the three front cameras and the ego status (command,
// velocity, acceleration, as the feature builders read them from the Scene) — a Scene handed to
// such an agent must have its camera images loaded. Privileged: the whole Scene of the moment
// (map, agents, lights, route, and where a source has it the logged future).
enum class AgentInputs { Sensors, Privileged };
const char* agent_inputs_name(AgentInputs i);  // "sensors" | "privileged"

// One frame to plan. `scorer` (optional) is the scene's SceneScorer when the caller has built
// one (open-loop scoring): pdm-closed reads its PDM-Closed result instead of running it again.
struct AgentFrame {
  const scene::Scene* scene = nullptr;
  const SceneScorer* scorer = nullptr;
};

// A plan: poses in the ego frame at t = 0 (x forward, y left, heading CCW), one per
// `interval_s` (NAVSIM: 8 poses of 0.5 s).
using Plan = std::vector<geom::Pose2>;

class Agent {
 public:
  virtual ~Agent() = default;
  // The name reports and summaries use ("expert", "constant-velocity", "checkpoint final.safetensors").
  virtual std::string name() const = 0;
  virtual AgentInputs inputs() const = 0;
  // Plans one frame; throws prix::Error (naming the scene) when it cannot.
  virtual Plan plan(const AgentFrame& frame) = 0;
  // Plans several frames; the default plans them one by one. A model agent runs one batch.
  virtual std::vector<Plan> plan_batch(const std::vector<AgentFrame>& frames);
  // Plans every scene of a split (token -> plan). The default loads each scene (with images for a
  // sensor agent) and calls plan(); a model agent streams the split through its batched loader.
  virtual std::map<std::string, Plan> plan_split(scene::SceneSourcePtr source, const std::string& split);
  // Whether a frame's Scene must carry camera images (a sensor agent that reads them; the
  // ego-status MLP is a sensor agent that reads none). Runners skip rendering / decoding when not.
  virtual bool needs_images() const { return inputs() == AgentInputs::Sensors; }
  // Whether plan() may be called from several threads at once (the built-ins: yes).
  virtual bool thread_safe() const { return true; }
  // Whether eval should plan the whole split up front with plan_split (a model agent: batching
  // is what makes it fast) rather than call plan() scene by scene while scoring.
  virtual bool prefers_split() const { return false; }
};
using AgentPtr = std::shared_ptr<Agent>;

// ---- the built-in agents ----
// The logged future of the scene (needs 8 future frames).
AgentPtr make_expert_agent();
// ((k+1) * 0.5 * |v|, 0, 0): straight on at the current speed.
AgentPtr make_constant_velocity_agent();
// PDM-Closed (nuPlan's rule-based planner, NAVSIM's reference) on the scene's map, route and
// agents: its own trajectory at 0.5 s. Uses the frame's SceneScorer when given, else builds one.
AgentPtr make_pdm_closed_agent();
// Trajectories read from a file (safetensors or JSON: runner.h read_trajectories_file, or the
// JSON `prix plan` writes): the plan of the scene's token.
AgentPtr make_file_agent(const std::string& path);

// Options a model agent takes (ignored by the others).
struct AgentOptions {
  int threads = 1;            // intra-op threads of the model
  int denoising_steps = 2;    // diffusion head (official 2)
  bool oracle_mode = false;   // diagnostic: the mode nearest to the expert
  bool progress = true;       // progress bar while planning a split
  int batch = 8;              // frames per forward pass in plan_split
};

// The `checkpoint:WEIGHTS` agent comes from the tensor module: the app installs the factory
// (light binary: loads the module on first use). Without one, parse_agent refuses checkpoint:.
using CheckpointAgentFactory = std::function<AgentPtr(const std::string& weights, const AgentOptions& opt)>;
void set_checkpoint_agent_factory(CheckpointAgentFactory f);

// The valid forms, for --help texts and the one error an unknown spec gets.
const char* agent_spec_forms();
// True for a `checkpoint:` spec (the one place that spells the prefix); `weights` gets the path.
bool is_checkpoint_spec(const std::string& spec, std::string* weights = nullptr);

// `--agent` text -> an agent: expert | constant-velocity | pdm-closed | checkpoint:WEIGHTS | FILE
// (an existing trajectories file). Anything else is one prix::Error listing the valid forms.
AgentPtr parse_agent(const std::string& spec, const AgentOptions& opt = {});

// Validates a plan: `poses` poses, all finite. Throws prix::Error naming the agent and scene.
void check_plan(const Plan& plan, size_t poses, const std::string& agent, const std::string& token);

}  // namespace prix::eval
