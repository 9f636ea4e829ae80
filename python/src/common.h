// Shared pieces of the `prix` Python extension (python/src/*.cpp -> prix/_prix*.so): the Scene
// handle that Python objects and NumPy views share, array checks that turn bad input into
// prix::Error (raised as prix.Error), and the Python-callable agent. Torch-free.
#pragma once
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "prix/eval/agent.h"
#include "prix/eval/navsim_eval.h"
#include "prix/scene/scene.h"
#include "prix/scene/source.h"

namespace prix::py {
namespace pyb = pybind11;

// A scene's scorer for one (version, traffic), built on first use and then shared by every
// trajectory scored against the scene (the metric cache and PDM-Closed are the expensive part).
// For v2.2 scenes that carry their previous frame (golden cases) the previous frame's scorer and
// its simulated states under its own carried trajectory are kept too (EC).
struct ScorerEntry {
  std::once_flag once;
  std::shared_ptr<const eval::SceneScorer> scorer;
  std::once_flag prev_once;
  std::shared_ptr<const eval::SceneScorer> prev_scorer;
  std::optional<eval::States> prev_default_sim;  // previous frame scored with its carried trajectory
};

// One Scene as Python sees it. The Scene is immutable once wrapped: NumPy views into it are
// read-only and keep this object alive (their base).
struct SceneHandle {
  explicit SceneHandle(std::shared_ptr<const scene::Scene> s) : scene(std::move(s)) {}
  std::shared_ptr<const scene::Scene> scene;
  // Thread-safe: builds the entry's scorer once (other threads for the same key wait).
  ScorerEntry& entry(eval::ScorerVersion v, eval::Traffic t);
  const eval::SceneScorer& scorer(eval::ScorerVersion v, eval::Traffic t);

 private:
  std::mutex mutex_;
  std::map<std::pair<int, int>, std::unique_ptr<ScorerEntry>> entries_;
};
using SceneHandlePtr = std::shared_ptr<SceneHandle>;

// prix.Source: one SceneSource (const, shared by every call and thread).
struct SourceHandle {
  scene::SceneSourcePtr source;
};

// Marks an array read-only (views into a const Scene).
void make_readonly(pyb::array& a);

// Poses from a trajectory given as an [N, 3] array (float32 / float64, C-contiguous) or a nested
// list. `what` names it in errors ("trajectory", "trajectories[3]"). Every value must be finite.
std::vector<geom::Pose2> poses_from(const pyb::handle& obj, const std::string& what);
// [K, N, 3] (one array) or a list of [N, 3]: K trajectories.
std::vector<std::vector<geom::Pose2>> pose_batches_from(const pyb::handle& obj, const std::string& what);
// An array of the given dtype (C-contiguous) or prix::Error naming `what`: the one gate for
// arrays handed to C++ (wrong dtype, non-contiguous, wrong rank).
pyb::array checked_array(const pyb::handle& obj, const std::string& what, const pyb::dtype& dtype, int rank_min, int rank_max);

// An agent whose plan() calls a Python callable with a prix.Scene and reads back an [8, 3]
// array. The GIL is taken in plan(); a Python exception from the callable makes plan() throw
// prix::Error (the runner's "agent failed") and is kept, so the binding can re-raise the first one
// when the run returns.
class PythonAgent final : public eval::Agent {
 public:
  PythonAgent(pyb::object fn, std::string name, eval::AgentInputs inputs);
  ~PythonAgent() override;
  std::string name() const override { return name_; }
  eval::AgentInputs inputs() const override { return inputs_; }
  eval::Plan plan(const eval::AgentFrame& frame) override;
  // A sensor agent plans the split up front (Agent::plan_split loads the scenes with images), as
  // `prix eval` does for a model: the scoring loop loads scenes without them.
  bool prefers_split() const override { return inputs_ == eval::AgentInputs::Sensors; }
  // Re-raises (GIL held) the first Python exception the callable raised, if any.
  void rethrow_python_error();

 private:
  pyb::object fn_;
  std::string name_;
  eval::AgentInputs inputs_;
  std::mutex mutex_;
  std::optional<pyb::error_already_set> error_;
};

// spec string -> parse_agent; a callable (or an object with .plan) -> PythonAgent. `inputs`
// overrides the callable's `inputs` attribute ("sensors" | "privileged"; default sensors).
eval::AgentPtr agent_from(const pyb::object& agent, const std::optional<std::string>& inputs,
                          const eval::AgentOptions& opt);

eval::ScorerVersion parse_metric(const std::string& metric);
eval::Traffic parse_traffic(const std::optional<std::string>& traffic, eval::ScorerVersion v);

// The scenes.csv numbers of a row: metric columns, PDMS/EPDMS, pdm_closed_*, ep_raw_m.
pyb::dict row_dict(const eval::MetricRow& row, const eval::MetricRow& pdm_row, eval::ScorerVersion v);
std::vector<std::string> row_columns(eval::ScorerVersion v);
std::vector<double> row_values(const eval::MetricRow& row, const eval::MetricRow& pdm_row, eval::ScorerVersion v);

// Module parts (each binds its own classes and functions).
void bind_scene(pyb::module_& m);
void bind_score(pyb::module_& m);
void bind_drive(pyb::module_& m);

// The prix.Scene object of a scene (shared, so views can take it as their base).
pyb::object wrap_scene(std::shared_ptr<const scene::Scene> s);
SceneHandlePtr scene_of(const pyb::handle& obj, const std::string& what);

}  // namespace prix::py
