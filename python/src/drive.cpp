// prix.drive: one closed-loop rollout in the synthetic world (eval/closed_loop.h drive_route),
// the agent a spec or a Python callable, scored with nuPlan's CLS and Bench2Drive's statistics.
// The result is the route's JSON (what `prix drive` writes to R/routes/<agent>/<token>.json)
// as a dict, plus cls and driving_score.
#include "common.h"
#include "prix/core/error.h"
#include "prix/data/source_spec.h"
#include "prix/eval/closed_loop.h"
#include "prix/eval/drive_runner.h"

namespace prix::py {
namespace {
// world:DIR or a bare DIR -> DIR (the closed loop re-simulates the world: no other source).
std::string world_dir(const std::string& spec) {
  std::string dir = spec.rfind("world:", 0) == 0 ? spec.substr(6) : spec;
  if (dir.empty() || spec.rfind("navsim:", 0) == 0 || spec.rfind("nuscenes:", 0) == 0)
    throw Error("data " + spec + ": drive needs a synthetic world dataset (world:DIR): it re-simulates the world");
  return dir;
}
}  // namespace

void bind_drive(pyb::module_& m) {
  m.def("drive", [](const std::string& data, const pyb::object& tokens_obj, const pyb::object& agent_obj, double duration_s,
                    double replan_hz, const std::string& traffic, bool hide_hazards, std::optional<std::string> inputs,
                    int denoising_steps) -> pyb::object {
    eval::DriveOptions opt;
    opt.duration_s = duration_s;
    opt.replan_hz = replan_hz;
    opt.traffic = world::parse_traffic_mode(traffic);
    opt.hide_hazards = hide_hazards;
    eval::check_drive_options(opt);
    const bool one = pyb::isinstance<pyb::str>(tokens_obj);
    std::vector<std::string> tokens;
    if (one) tokens.push_back(tokens_obj.cast<std::string>());
    else if (pyb::isinstance<pyb::sequence>(tokens_obj)) tokens = tokens_obj.cast<std::vector<std::string>>();
    else throw Error("token: a scene token (str) or a list of them");
    const std::string dir = world_dir(data);
    world::WorldConfig cfg;
    {
      pyb::gil_scoped_release nogil;
      cfg = eval::world_config_of_dataset(dir);
      const auto source = data::open_scene_source("world:" + dir);
      for (auto& t : tokens)
        if (!source->has(t)) throw Error(source->name() + " has no scene '" + t + "'");
    }
    eval::AgentOptions ao;
    ao.threads = 1;  // as `prix drive`: plans do not depend on a thread count
    ao.denoising_steps = denoising_steps;
    ao.progress = false;
    const eval::AgentPtr agent = agent_from(agent_obj, inputs, ao);
    auto* py_agent = dynamic_cast<PythonAgent*>(agent.get());
    std::vector<std::string> json;
    std::vector<std::pair<double, double>> scores;
    try {
      pyb::gil_scoped_release nogil;
      for (auto& t : tokens) {
        const eval::RouteResult r = eval::drive_route(cfg, t, *agent, opt);
        json.push_back(eval::route_to_json(r));
        scores.emplace_back(r.cls(), r.driving_score());
      }
    } catch (...) {
      if (py_agent) py_agent->rethrow_python_error();
      throw;
    }
    if (py_agent) py_agent->rethrow_python_error();
    pyb::object loads = pyb::module_::import("json").attr("loads");
    pyb::list out;
    for (size_t i = 0; i < json.size(); ++i) {
      pyb::dict d = loads(json[i]);
      d["agent"] = agent->name();
      d["cls"] = scores[i].first;
      d["driving_score"] = scores[i].second;
      out.append(d);
    }
    if (one) return out[0];
    return std::move(out);
  }, pyb::arg("data"), pyb::arg("token"), pyb::arg("agent"), pyb::arg("duration_s") = 15.0, pyb::arg("replan_hz") = 2.0,
     pyb::arg("traffic") = "reactive", pyb::arg("hide_hazards") = false, pyb::arg("inputs") = pyb::none(),
     pyb::arg("denoising_steps") = 2,
     "closed-loop rollout(s) of a world scene (token: str, or a list of tokens -> a list): the agent (a spec, a callable "
     "scene -> [8, 3], or an object with .plan) drives, the traffic answers (reactive | log-replay). -> the route as "
     "`prix drive` writes routes/<agent>/<token>.json, plus cls (nuPlan, 0-100) and driving_score (Bench2Drive, 0-100). "
     "A Python exception in the agent is re-raised; a bad plan (shape, NaN) fails the route as in `prix drive`.");
}

}  // namespace prix::py
