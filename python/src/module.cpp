// The `prix._prix` extension: errors, array gates, the Python-callable agent, and the module
// itself (scene.cpp, score.cpp, drive.cpp bind the rest). Torch-free: the planner and the
// `checkpoint:` agent live in `prix._planner`, imported only when one is asked for, so that
// `import prix` does not load LibTorch (~1.5 s).
#include <cmath>
#include <cstdio>
#include <new>
#include <sstream>

#include "common.h"
#include "prix/core/error.h"

namespace prix::py {

ScorerEntry& SceneHandle::entry(eval::ScorerVersion v, eval::Traffic t) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto& e = entries_[{static_cast<int>(v), static_cast<int>(t)}];
  if (!e) e = std::make_unique<ScorerEntry>();
  return *e;
}

const eval::SceneScorer& SceneHandle::scorer(eval::ScorerVersion v, eval::Traffic t) {
  ScorerEntry& e = entry(v, t);
  std::call_once(e.once, [&] { e.scorer = std::make_shared<const eval::SceneScorer>(*scene, v, t); });
  return *e.scorer;
}

void make_readonly(pyb::array& a) {
  pyb::detail::array_proxy(a.ptr())->flags &= ~pyb::detail::npy_api::NPY_ARRAY_WRITEABLE_;
}

namespace {
std::string shape_text(const pyb::array& a) {
  std::string s = "[";
  for (pyb::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + "]";
}
std::string dtype_text(const pyb::dtype& d) { return pyb::str(pyb::object(d)).cast<std::string>(); }
std::string dtype_text(const pyb::array& a) { return dtype_text(a.dtype()); }

// ndarray as is; anything else through np.asarray(obj, dtype) (lists of numbers).
pyb::array as_array(const pyb::handle& obj, const std::string& what, const pyb::dtype& list_dtype) {
  if (pyb::isinstance<pyb::array>(obj)) return pyb::reinterpret_borrow<pyb::array>(obj);
  if (obj.is_none()) throw Error(what + ": expected an array, got None");
  try {
    return pyb::module_::import("numpy").attr("asarray")(obj, list_dtype).cast<pyb::array>();
  } catch (pyb::error_already_set& e) {
    throw Error(what + ": not an array of numbers (" + std::string(e.what()) + ")");
  }
}

template <class T>
void read_poses(const pyb::array& a, size_t row0, size_t n, std::vector<geom::Pose2>& out, const std::string& what) {
  const T* p = static_cast<const T*>(a.data()) + row0 * 3;
  out.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const double x = p[3 * i], y = p[3 * i + 1], h = p[3 * i + 2];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(h)) throw Error(what + ": pose " + std::to_string(i) + " is not finite");
    out[i] = {x, y, h};
  }
}

pyb::array float_poses_array(const pyb::handle& obj, const std::string& what, int rank) {
  pyb::array a = as_array(obj, what, pyb::dtype::of<double>());
  const bool f32 = a.dtype().is(pyb::dtype::of<float>()), f64 = a.dtype().is(pyb::dtype::of<double>());
  if (!f32 && !f64) throw Error(what + ": dtype must be float32 or float64, got " + dtype_text(a));
  if (!(a.flags() & pyb::array::c_style))
    throw Error(what + ": array is not C-contiguous (np.ascontiguousarray(...) gives a copy that is)");
  const std::string want = rank == 2 ? "[N, 3] (x, y, heading)" : "[K, N, 3] (K trajectories of x, y, heading)";
  if (a.ndim() != rank || a.shape(rank - 1) != 3 || a.shape(rank - 2) < 1 || (rank == 3 && a.shape(0) < 1))
    throw Error(what + ": must have shape " + want + ", got " + shape_text(a));
  return a;
}
}  // namespace

pyb::array checked_array(const pyb::handle& obj, const std::string& what, const pyb::dtype& dtype, int rank_min, int rank_max) {
  pyb::array a = as_array(obj, what, dtype);
  if (!a.dtype().is(dtype)) throw Error(what + ": dtype must be " + dtype_text(dtype) + ", got " + dtype_text(a));
  if (!(a.flags() & pyb::array::c_style))
    throw Error(what + ": array is not C-contiguous (np.ascontiguousarray(...) gives a copy that is)");
  if (a.ndim() < rank_min || a.ndim() > rank_max)
    throw Error(what + ": expected " + std::to_string(rank_min) + (rank_max > rank_min ? "-" + std::to_string(rank_max) : "") +
                " dimensions, got shape " + shape_text(a));
  return a;
}

std::vector<geom::Pose2> poses_from(const pyb::handle& obj, const std::string& what) {
  pyb::array a = float_poses_array(obj, what, 2);
  std::vector<geom::Pose2> out;
  if (a.dtype().is(pyb::dtype::of<float>())) read_poses<float>(a, 0, a.shape(0), out, what);
  else read_poses<double>(a, 0, a.shape(0), out, what);
  return out;
}

std::vector<std::vector<geom::Pose2>> pose_batches_from(const pyb::handle& obj, const std::string& what) {
  std::vector<std::vector<geom::Pose2>> out;
  if (pyb::isinstance<pyb::list>(obj) || pyb::isinstance<pyb::tuple>(obj)) {
    auto seq = pyb::reinterpret_borrow<pyb::sequence>(obj);
    out.reserve(seq.size());
    for (size_t i = 0; i < seq.size(); ++i) out.push_back(poses_from(seq[i], what + "[" + std::to_string(i) + "]"));
    if (out.empty()) throw Error(what + ": no trajectories");
    return out;
  }
  pyb::array a = float_poses_array(obj, what, 3);
  const size_t K = a.shape(0), N = a.shape(1);
  out.resize(K);
  const bool f32 = a.dtype().is(pyb::dtype::of<float>());
  for (size_t k = 0; k < K; ++k) {
    const std::string w = what + "[" + std::to_string(k) + "]";
    if (f32) read_poses<float>(a, k * N, N, out[k], w);
    else read_poses<double>(a, k * N, N, out[k], w);
  }
  return out;
}

eval::ScorerVersion parse_metric(const std::string& metric) {
  if (metric == "pdms") return eval::ScorerVersion::V1_1;
  if (metric == "epdms") return eval::ScorerVersion::V2_2;
  throw Error("unknown metric '" + metric + "': use pdms or epdms");
}

eval::Traffic parse_traffic(const std::optional<std::string>& traffic, eval::ScorerVersion v) {
  const std::string t = traffic.value_or("non-reactive");
  if (t != "non-reactive" && t != "reactive") throw Error("unknown traffic '" + t + "': use non-reactive or reactive");
  if (t == "reactive" && v != eval::ScorerVersion::V2_2)
    throw Error("traffic reactive needs metric epdms (NAVSIM v1.1 PDMS replays the log)");
  return t == "reactive" ? eval::Traffic::Reactive : eval::Traffic::NonReactive;
}

std::vector<std::string> row_columns(eval::ScorerVersion v) {
  std::vector<std::string> c = eval::metric_names(v);
  const std::string score = v == eval::ScorerVersion::V2_2 ? "EPDMS" : "PDMS";
  c.push_back(score);
  c.push_back("pdm_closed_" + score);
  c.push_back("ep_raw_m");
  return c;
}

std::vector<double> row_values(const eval::MetricRow& row, const eval::MetricRow& pdm_row, eval::ScorerVersion v) {
  std::vector<double> out;
  for (auto& c : eval::metric_names(v)) out.push_back(eval::metric_value(row, c));
  out.push_back(row.score);
  out.push_back(pdm_row.score);
  out.push_back(row.progress_raw);
  return out;
}

pyb::dict row_dict(const eval::MetricRow& row, const eval::MetricRow& pdm_row, eval::ScorerVersion v) {
  pyb::dict d;
  const auto cols = row_columns(v);
  const auto vals = row_values(row, pdm_row, v);
  for (size_t i = 0; i < cols.size(); ++i) d[pyb::str(cols[i])] = vals[i];
  return d;
}

// ---- the Python-callable agent ----
PythonAgent::PythonAgent(pyb::object fn, std::string name, eval::AgentInputs inputs)
    : fn_(std::move(fn)), name_(std::move(name)), inputs_(inputs) {}

PythonAgent::~PythonAgent() {
  pyb::gil_scoped_acquire gil;
  fn_ = pyb::object();
  error_.reset();
}

eval::Plan PythonAgent::plan(const eval::AgentFrame& frame) {
  // The runner's Scene lives only for this call; the callable may keep what it is given.
  auto copy = std::make_shared<const scene::Scene>(*frame.scene);
  const std::string token = copy->token;
  pyb::gil_scoped_acquire gil;
  try {
    pyb::object r = fn_(wrap_scene(std::move(copy)));
    return poses_from(r, name_ + ": plan of scene " + token);
  } catch (pyb::error_already_set& e) {
    const std::string msg = e.what();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = e;
    }
    throw Error(name_ + " raised on scene " + token + ": " + msg);
  }
}

void PythonAgent::rethrow_python_error() {
  std::optional<pyb::error_already_set> e;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    e.swap(error_);
  }
  if (e) throw *e;
}

eval::AgentPtr agent_from(const pyb::object& agent, const std::optional<std::string>& inputs, const eval::AgentOptions& opt) {
  if (pyb::isinstance<pyb::str>(agent)) return eval::parse_agent(agent.cast<std::string>(), opt);
  pyb::object fn;
  if (pyb::hasattr(agent, "plan") && !pyb::isinstance<pyb::type>(agent)) fn = agent.attr("plan");
  else if (PyCallable_Check(agent.ptr())) fn = agent;
  else throw Error(std::string("agent must be a spec (") + eval::agent_spec_forms() + "), a callable scene -> [8, 3] array, or an object with .plan(scene)");
  std::string name;
  if (pyb::hasattr(agent, "name") && pyb::isinstance<pyb::str>(agent.attr("name"))) name = agent.attr("name").cast<std::string>();
  else if (pyb::hasattr(agent, "__name__")) name = pyb::str(agent.attr("__name__")).cast<std::string>();
  else name = pyb::str(pyb::type::of(agent).attr("__name__")).cast<std::string>();
  std::string in = inputs.value_or("");
  if (in.empty() && pyb::hasattr(agent, "inputs") && pyb::isinstance<pyb::str>(agent.attr("inputs"))) in = agent.attr("inputs").cast<std::string>();
  if (in.empty()) in = "sensors";
  if (in != "sensors" && in != "privileged") throw Error("agent inputs '" + in + "': use sensors (cameras + ego status) or privileged (the whole scene)");
  return std::make_shared<PythonAgent>(fn, "python " + name, in == "sensors" ? eval::AgentInputs::Sensors : eval::AgentInputs::Privileged);
}

}  // namespace prix::py

namespace {
using namespace prix;
using namespace prix::py;

// `checkpoint:W` agents come from prix._planner (the LibTorch half): its capsule holds
// infer::make_checkpoint_agent. Both halves are built from the same headers by the same compiler
// (as the light `prix` binary and libprix_tensor.so are), so the Agent crosses between them.
using CheckpointFactoryFn = eval::AgentPtr (*)(const std::string&, const eval::AgentOptions&);
eval::AgentPtr checkpoint_agent(const std::string& weights, const eval::AgentOptions& opt) {
  CheckpointFactoryFn fn = nullptr;
  {
    pyb::gil_scoped_acquire gil;
    try {
      pyb::object cap = pyb::module_::import("prix._planner").attr("_checkpoint_agent_factory");
      fn = reinterpret_cast<CheckpointFactoryFn>(pyb::capsule(cap).get_pointer());
    } catch (pyb::error_already_set& e) {
      throw Error(std::string("checkpoint agents need prix._planner (built with LibTorch next to prix._prix): ") + e.what());
    }
  }
  return fn(weights, opt);
}
}  // namespace

PYBIND11_MODULE(_prix, m) {
  m.doc() = "prix: NAVSIM scoring, scene sources, closed-loop driving and the PRIX planner from Python (C++ inside)";
  static pyb::exception<prix::Error> error(m, "Error");
  error.doc() = "Every prix error: bad input, a missing file, an unknown token; the message is the line the prix CLI prints.";
  pyb::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const pyb::builtin_exception&) {
      throw;  // pybind11's own (TypeError, IndexError, ...)
    } catch (const std::bad_alloc&) {
      throw;  // MemoryError
    } catch (const std::exception& e) {
      // prix::Error and anything else a library throws (std::out_of_range, GEOS, ...): one line.
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  eval::set_checkpoint_agent_factory(checkpoint_agent);
  bind_scene(m);
  bind_score(m);
  bind_drive(m);
}
