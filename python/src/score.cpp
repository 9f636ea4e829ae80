// prix.Scorer (one trajectory, or many in parallel on C++ threads with the GIL released, each
// scene's metric inputs built once), prix.evaluate (`prix eval` in-process: a split or golden
// cases, scenes.csv's rows, one-stage EC / two-stage aggregation, optionally the report files)
// and NAVSIM's leaderboard submission pickle.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>
#include <unistd.h>

#include "common.h"
#include "prix/core/error.h"
#include "prix/data/source_spec.h"
#include "prix/eval/navsim_submission.h"
#include "prix/eval/nuscenes_scene.h"
#include "prix/core/atomic_file.h"
#include <filesystem>
#include <nlohmann/json.hpp>
#include "prix/eval/runner.h"

namespace prix::py {
namespace {
using Poses = std::vector<geom::Pose2>;

int resolve_threads(int threads) {
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  if (threads < 0 || threads > 4 * cores)
    throw Error("threads " + std::to_string(threads) + " out of range: 0 (all cores) or 1 to " + std::to_string(4 * cores));
  return threads == 0 ? cores : threads;
}

double interval_of(const scene::Scene& s) { return s.trajectory_interval_s > 0 ? s.trajectory_interval_s : 0.5; }

struct Rows {
  eval::MetricRow row, pdm_row;
};

// One trajectory of one scene, exactly as score_scenes scores it (pose count check, v2.2 EC with
// a carried previous frame as score_previous_frame does it).
Rows score_one(SceneHandle& h, const Poses& traj, const Poses* prev_traj, eval::ScorerVersion v, eval::Traffic t) {
  const scene::Scene& s = *h.scene;
  const double interval = interval_of(s);
  const size_t want = (size_t)std::lround(4.0 / interval);
  if (traj.size() != want)
    throw Error("scene " + s.token + ": trajectory has " + std::to_string(traj.size()) + " poses, expected " + std::to_string(want) +
                " (4 s at " + std::to_string(interval).substr(0, 4) + " s)");
  const eval::SceneScorer& sc = h.scorer(v, t);
  eval::ScoredTrajectory st = sc.score(traj, interval);
  if (v == eval::ScorerVersion::V2_2 && s.previous_frame) {
    const scene::Scene& prev = *s.previous_frame;
    const double dt = static_cast<double>(s.current().time_us - prev.current().time_us) / 1e6;
    if (!(dt > 0 && dt < 0.55))
      throw Error("scene " + s.token + ": previous frame must start 0 < dt < 0.55 s before the scene (got " + std::to_string(dt) + " s)");
    ScorerEntry& e = h.entry(v, t);
    std::call_once(e.prev_once, [&] {
      e.prev_scorer = std::make_shared<const eval::SceneScorer>(prev, eval::ScorerVersion::V2_2, t);
      if (!prev.trajectory.empty()) e.prev_default_sim = e.prev_scorer->score(prev.trajectory, interval_of(prev)).simulated;
    });
    const eval::States* prev_sim = e.prev_default_sim ? &*e.prev_default_sim : nullptr;
    eval::States given;
    if (prev_traj) {
      given = e.prev_scorer->score(*prev_traj, interval_of(prev)).simulated;
      prev_sim = &given;
    }
    if (prev_sim) {
      st.row.ec = eval::extended_comfort(st.simulated, *prev_sim, dt).ec;
      st.row.score = eval::epdms_final(st.row);
    }
  }
  return {st.row, st.pdm_row};
}

struct Scorer {
  eval::ScorerVersion version;
  eval::Traffic traffic;
  int threads;
};

// Runs fn(i) for i in [0, n) on `threads` threads (the caller's included); the first exception
// (lowest index) is rethrown after all have joined.
template <class Fn>
void parallel_for(size_t n, int threads, Fn fn) {
  std::atomic<size_t> next{0};
  std::mutex m;
  size_t err_index = SIZE_MAX;
  std::exception_ptr err;
  auto work = [&] {
    for (;;) {
      const size_t i = next.fetch_add(1);
      if (i >= n) break;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (i < err_index) err_index = i, err = std::current_exception();
      }
    }
  };
  const int k = (int)std::min<size_t>(std::max(1, threads), std::max<size_t>(1, n));
  std::vector<std::thread> pool;
  for (int t = 1; t < k; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (err) std::rethrow_exception(err);
}

// `--agent case`: golden cases carry their own trajectory.
class CaseAgent final : public eval::Agent {
 public:
  std::string name() const override { return "case"; }
  eval::AgentInputs inputs() const override { return eval::AgentInputs::Privileged; }
  eval::Plan plan(const eval::AgentFrame& f) override {
    if (f.scene->trajectory.empty()) throw Error("case " + f.scene->token + " carries no trajectory");
    return f.scene->trajectory;
  }
};

std::map<std::string, Poses> trajectories_from(const pyb::dict& d) {
  std::map<std::string, Poses> out;
  for (auto& [k, v] : d) {
    if (!pyb::isinstance<pyb::str>(k)) throw Error("trajectories: keys must be scene tokens (str)");
    const std::string tok = k.cast<std::string>();
    if (tok.empty()) throw Error("trajectories: empty token");
    out[tok] = poses_from(v, "trajectories['" + tok + "']");
  }
  return out;
}

eval::NavsimSubmission submission_from(const pyb::dict& first, const std::optional<pyb::dict>& second, const std::string& format,
                                       const eval::SubmissionMeta& meta) {
  eval::NavsimSubmission sub;
  sub.meta = meta;
  sub.format = eval::parse_submission_format(format);
  sub.first_stage = trajectories_from(first);
  if (second) sub.second_stage = trajectories_from(*second);
  return sub;
}

pyb::dict summary_dict(const std::vector<eval::SceneResult>& res, eval::ScorerVersion v) {
  const eval::ScoreSummary s = eval::summarize(res, v);
  pyb::dict d, metrics;
  d["valid"] = s.valid, d["invalid"] = s.invalid;
  d["score"] = s.score;
  d[v == eval::ScorerVersion::V2_2 ? "EPDMS" : "PDMS"] = s.score;
  for (auto& [k, x] : s.metrics) metrics[pyb::str(k)] = x;
  d["metrics"] = metrics;
  return d;
}

// data: a --data spec (opened here) or a prix.Source (its SceneSource shared).
scene::SceneSourcePtr source_of(const pyb::object& data) {
  if (pyb::isinstance<SourceHandle>(data)) return data.cast<const SourceHandle&>().source;
  if (!pyb::isinstance<pyb::str>(data)) throw Error("data: a --data spec (str) or a prix.Source");
  const std::string spec = data.cast<std::string>();
  pyb::gil_scoped_release nogil;
  return data::open_scene_source(spec);
}

// `prix eval --metric nuscenes --data ...` (apps/prix/eval.cpp eval_nuscenes_data): the open-loop
// L2 / collision metrics of a nuScenes source in every convention, written to `out` by the same
// writer; the binding reads summary.json and scenes.csv back.
void nuscenes_report(const scene::SceneSourcePtr& source, const std::string& split, const eval::AgentPtr& planner,
                     const std::shared_ptr<const std::map<std::string, Poses>>& given, const std::string& agent_label,
                     const std::string& out) {
  const auto ids = source->tokens(split);
  if (ids.empty()) throw Error(source->name() + ": split '" + split + "' holds no keyframes of the scenes present");
  std::shared_ptr<const std::map<std::string, eval::Plan>> planned = given;
  if (!planned && planner && planner->prefers_split())
    planned = std::make_shared<const std::map<std::string, eval::Plan>>(planner->plan_split(source, split));
  std::vector<eval::NuscCase> cases;
  for (auto& id : ids) {
    const scene::Scene s = source->load(id, false);
    std::vector<geom::Vec2> pred;
    if (!planner && !planned) {
      pred = s.lidar_future;  // the expert: the logged LIDAR_TOP future itself
    } else if (planned) {
      auto it = planned->find(id);
      if (it == planned->end()) throw Error(agent_label + ": no trajectory for scene " + id);
      pred = eval::plan_in_lidar_frame(s, it->second);
    } else {
      pred = eval::plan_in_lidar_frame(s, planner->plan({&s, nullptr}));
    }
    cases.push_back(eval::nusc_case_from_scene(s, pred));
  }
  eval::write_nuscenes_report(out, cases);
  const std::string path = out + "/summary.json";
  auto j = nlohmann::json::parse(read_file(path));
  j["data"] = source->name();
  j["split"] = split;
  j["agent"] = agent_label;
  j["keyframes"] = cases.size();
  write_file_atomic(path, j.dump(1) + "\n");
}
}  // namespace

void bind_score(pyb::module_& m) {
  pyb::class_<Scorer>(m, "Scorer",
      "NAVSIM scoring: metric 'pdms' (v1.1) or 'epdms' (v2.2); traffic 'non-reactive' (default) or 'reactive' (EPDMS only). "
      "Results are keyed by `prix eval`'s scenes.csv columns.")
      .def(pyb::init([](const std::string& metric, std::optional<std::string> traffic, int threads) {
             const auto v = parse_metric(metric);
             return Scorer{v, parse_traffic(traffic, v), resolve_threads(threads)};
           }), pyb::arg("metric") = "pdms", pyb::arg("traffic") = pyb::none(), pyb::arg("threads") = 0)
      .def_property_readonly("metric", [](const Scorer& s) { return s.version == eval::ScorerVersion::V2_2 ? "epdms" : "pdms"; })
      .def_property_readonly("traffic", [](const Scorer& s) { return s.traffic == eval::Traffic::Reactive ? "reactive" : "non-reactive"; })
      .def_property_readonly("threads", [](const Scorer& s) { return s.threads; })
      .def_property_readonly("columns", [](const Scorer& s) { return row_columns(s.version); }, "the keys of a result, in scenes.csv order")
      .def("score", [](const Scorer& self, const pyb::object& scene, const pyb::object& trajectory, const pyb::object& previous) {
        SceneHandlePtr h = scene_of(scene, "scene");
        const Poses traj = poses_from(trajectory, "trajectory");
        std::optional<Poses> prev;
        if (!previous.is_none()) prev = poses_from(previous, "previous_trajectory");
        Rows r;
        {
          pyb::gil_scoped_release nogil;
          r = score_one(*h, traj, prev ? &*prev : nullptr, self.version, self.traffic);
        }
        return row_dict(r.row, r.pdm_row, self.version);
      }, pyb::arg("scene"), pyb::arg("trajectory"), pyb::arg("previous_trajectory") = pyb::none(),
         "one [N, 3] trajectory (x, y, heading; ego frame at t = 0; N = 8 at 0.5 s) -> {column: value}; "
         "EPDMS of a scene carrying its previous frame: EC against that frame's own (or the given) trajectory")
      .def("score_many", [](const Scorer& self, const pyb::object& scenes, const pyb::object& trajectories, std::optional<int> threads) {
        std::vector<SceneHandlePtr> hs;
        if (pyb::isinstance<SceneHandle>(scenes)) {
          hs.push_back(scene_of(scenes, "scenes"));
        } else {
          if (!pyb::isinstance<pyb::sequence>(scenes) || pyb::isinstance<pyb::str>(scenes))
            throw Error("scenes: a prix.Scene or a list of them (one per trajectory)");
          auto seq = pyb::reinterpret_borrow<pyb::sequence>(scenes);
          for (size_t i = 0; i < seq.size(); ++i) hs.push_back(scene_of(seq[i], "scenes[" + std::to_string(i) + "]"));
          if (hs.empty()) throw Error("scenes: empty list");
        }
        const auto trajs = pose_batches_from(trajectories, "trajectories");
        const size_t K = trajs.size();
        if (hs.size() != 1 && hs.size() != K)
          throw Error("scenes: " + std::to_string(hs.size()) + " scenes for " + std::to_string(K) + " trajectories (give one scene, or one per trajectory)");
        const int nthreads = threads ? resolve_threads(*threads) : self.threads;
        const auto cols = row_columns(self.version);
        std::vector<double> vals(K * cols.size());
        {
          pyb::gil_scoped_release nogil;
          // Each distinct scene's scorer first (in parallel), then every trajectory.
          std::vector<SceneHandle*> uniq;
          for (auto& h : hs) uniq.push_back(h.get());
          std::sort(uniq.begin(), uniq.end());
          uniq.erase(std::unique(uniq.begin(), uniq.end()), uniq.end());
          parallel_for(uniq.size(), nthreads, [&](size_t i) {
            try {
              uniq[i]->scorer(self.version, self.traffic);
            } catch (const std::exception& e) {
              throw Error("scene " + uniq[i]->scene->token + ": " + e.what());
            }
          });
          parallel_for(K, nthreads, [&](size_t k) {
            SceneHandle& h = *hs[hs.size() == 1 ? 0 : k];
            try {
              const Rows r = score_one(h, trajs[k], nullptr, self.version, self.traffic);
              const auto v = row_values(r.row, r.pdm_row, self.version);
              std::copy(v.begin(), v.end(), vals.begin() + k * cols.size());
            } catch (const std::exception& e) {
              throw Error("trajectories[" + std::to_string(k) + "]: " + e.what());
            }
          });
        }
        pyb::dict out;
        for (size_t c = 0; c < cols.size(); ++c) {
          pyb::array_t<double> a((pyb::ssize_t)K);
          double* p = a.mutable_data();
          for (size_t k = 0; k < K; ++k) p[k] = vals[k * cols.size() + c];
          out[pyb::str(cols[c])] = a;
        }
        return out;
      }, pyb::arg("scenes"), pyb::arg("trajectories"), pyb::arg("threads") = pyb::none(),
         "K trajectories ([K, N, 3] array or a list of [N, 3]) on one scene or on one scene each -> {column: [K] float64}, "
         "scored on C++ threads with the GIL released; each scene's metric inputs are built once and kept on the Scene")
      .def("__repr__", [](const Scorer& s) {
        return std::string("<prix.Scorer ") + (s.version == eval::ScorerVersion::V2_2 ? "epdms" : "pdms") +
               (s.traffic == eval::Traffic::Reactive ? " reactive" : "") + ">";
      });

  m.def("evaluate", [](const pyb::object& data, const std::string& split_in, const pyb::object& agent_obj,
                       const std::optional<pyb::dict>& trajectories, const std::optional<pyb::list>& scenes, const std::string& metric,
                       std::optional<std::string> traffic, int threads, bool two_stage, std::optional<std::string> out, int worst,
                       std::optional<std::string> inputs, int denoising_steps) {
    const auto t0 = std::chrono::steady_clock::now();
    if (metric == "nuscenes") {
      if (data.is_none() || two_stage) throw Error("metric nuscenes scores a nuScenes source: give data (and no two_stage)");
      if (!agent_obj.is_none() && trajectories) throw Error("give agent or trajectories, not both");
      if (agent_obj.is_none() && !trajectories) throw Error("metric nuscenes needs agent (expert, constant-velocity, checkpoint:W, a callable) or trajectories");
      eval::AgentOptions ao;
      ao.threads = 1, ao.progress = false, ao.denoising_steps = denoising_steps;
      eval::AgentPtr planner;
      std::string label = "trajectories";
      if (!agent_obj.is_none()) {
        label = pyb::isinstance<pyb::str>(agent_obj) ? agent_obj.cast<std::string>() : "";
        if (label == "pdm-closed") throw Error("metric nuscenes needs agent expert, constant-velocity, checkpoint:WEIGHTS, a trajectories file or a callable");
        if (label != "expert") planner = agent_from(agent_obj, inputs, ao);
        if (label.empty()) label = planner->name();
      }
      std::shared_ptr<const std::map<std::string, Poses>> given;
      if (trajectories) given = std::make_shared<const std::map<std::string, Poses>>(trajectories_from(*trajectories));
      auto* py_agent = dynamic_cast<PythonAgent*>(planner.get());
      const scene::SceneSourcePtr nsrc = source_of(data);
      std::string dir = out.value_or("");
      bool temp = dir.empty();
      if (temp) {
        dir = (std::filesystem::temp_directory_path() / ("prix-nuscenes-" + std::to_string(::getpid()) + "-" +
                                                         std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()))).string();
      }
      try {
        pyb::gil_scoped_release nogil;
        nuscenes_report(nsrc, split_in, planner, given, label, dir);
      } catch (...) {
        if (temp) std::filesystem::remove_all(dir);
        if (py_agent) py_agent->rethrow_python_error();
        throw;
      }
      pyb::dict outd;
      outd["summary"] = pyb::module_::import("json").attr("loads")(read_file(dir + "/summary.json"));
      pyb::list rows;
      auto reader = pyb::module_::import("csv").attr("DictReader")(pyb::module_::import("io").attr("StringIO")(read_file(dir + "/scenes.csv")));
      for (auto r : reader) {
        pyb::dict row;
        for (auto [k, v] : pyb::reinterpret_borrow<pyb::dict>(r)) {
          const std::string key = k.cast<std::string>(), val = v.cast<std::string>();
          if (key == "case") row["token"] = val;
          else if (key == "evaluated") row[pyb::str(key)] = val == "1";
          else row[pyb::str(key)] = val.empty() ? std::nan("") : std::stod(val);
        }
        rows.append(row);
      }
      outd["rows"] = rows;
      if (temp) std::filesystem::remove_all(dir);
      return outd;
    }
    eval::RunOptions opt;
    opt.version = parse_metric(metric);
    opt.threads = resolve_threads(threads == 0 ? 1 : threads);
    opt.progress = false;
    if (worst < 0) throw Error("worst must be >= 0");
    opt.worst_pngs = worst;
    if (two_stage && (data.is_none() || opt.version != eval::ScorerVersion::V2_2))
      throw Error("two_stage is NAVSIM v2.2's EPDMS aggregation: it needs data and metric epdms");
    if (!traffic) traffic = two_stage ? "reactive" : "non-reactive";  // NAVSIM's defaults
    opt.traffic = parse_traffic(traffic, opt.version);
    if (data.is_none() == !scenes) throw Error("give exactly one of data (a spec or prix.Source) or scenes (e.g. prix.read_cases(...))");
    if (!agent_obj.is_none() && trajectories) throw Error("give agent or trajectories, not both");
    std::string split = split_in;
    scene::SceneSourcePtr source;
    std::vector<SceneHandlePtr> hs;
    if (!data.is_none()) {
      source = source_of(data);
    } else {
      for (size_t i = 0; i < scenes->size(); ++i) hs.push_back(scene_of((*scenes)[i], "scenes[" + std::to_string(i) + "]"));
    }
    std::vector<eval::TwoStageEntry> groups;
    if (two_stage) {
      {
        pyb::gil_scoped_release nogil;
        groups = source->two_stage_groups(split);
      }
      if (groups.empty()) throw Error("two_stage: split '" + split + "' of " + source->name() + " has no scenes");
      split += "_two_stage";
    }
    eval::AgentOptions ao;
    ao.threads = 1;
    ao.progress = false;
    ao.denoising_steps = denoising_steps;
    eval::AgentPtr agent;  // null with trajectories
    std::string agent_label;
    if (trajectories) {
      agent_label = "trajectories";
    } else if (agent_obj.is_none()) {
      if (source) throw Error(std::string("evaluate: data needs agent or trajectories: ") + eval::agent_spec_forms());
      agent = std::make_shared<CaseAgent>();
      agent_label = "case";
    } else {
      agent = agent_from(agent_obj, inputs, ao);
      agent_label = pyb::isinstance<pyb::str>(agent_obj) ? agent_obj.cast<std::string>() : agent->name();
    }
    auto* py_agent = dynamic_cast<PythonAgent*>(agent.get());
    std::shared_ptr<const std::map<std::string, Poses>> plans;
    if (trajectories) plans = std::make_shared<const std::map<std::string, Poses>>(trajectories_from(*trajectories));
    std::vector<eval::SceneResult> res;
    try {
      pyb::gil_scoped_release nogil;
      std::vector<std::string> ids;
      if (source) ids = source->tokens(split);
      else
        for (auto& h : hs) ids.push_back(h->scene->token);
      eval::AgentFn fn;
      if (plans) fn = eval::planned_function(plans, "trajectories");
      else if (source) fn = eval::split_scoring_function(agent, source, split);  // a model plans the split first, batched
      else fn = eval::scoring_function(agent);
      if (source)
        res = eval::score_scenes(ids.size(), [&](size_t i) { return source->load(ids[i], false); }, fn, opt,
                                 [&](size_t i) { return ids[i]; });
      else
        res = eval::score_scenes(hs.size(), [&](size_t i) { return *hs[i]->scene; }, fn, opt, [&](size_t i) { return ids[i]; });
    } catch (...) {
      if (py_agent) py_agent->rethrow_python_error();  // the callable's own exception, if it was one
      throw;
    }
    if (py_agent) py_agent->rethrow_python_error();
    pyb::dict outd;
    if (two_stage) {  // rewrites the rows' EC and scores (spec 2.7): the table is read after it
      const eval::TwoStageSummary ts = eval::aggregate_two_stage(res, groups);
      pyb::dict t;
      t["epdms"] = ts.epdms, t["stage1"] = ts.stage1, t["stage2"] = ts.stage2, t["entries"] = ts.entries, t["used"] = ts.used;
      t["left_out_scenes"] = ts.left_out_scenes;
      outd["two_stage"] = t;
    }
    pyb::list rows;
    const auto cols = row_columns(opt.version);
    for (auto& r : res) {
      pyb::dict row;
      row["token"] = r.token, row["name"] = r.name, row["valid"] = r.valid, row["error"] = r.error;
      const auto vals = r.valid ? row_values(r.row, r.pdm_row, opt.version) : std::vector<double>(cols.size(), std::nan(""));
      for (size_t c = 0; c < cols.size(); ++c) row[pyb::str(cols[c])] = vals[c];
      rows.append(row);
    }
    outd["rows"] = rows;
    outd["summary"] = summary_dict(res, opt.version);
    if (out) {
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::map<std::string, std::string> extra = {{"agent", agent_label}};
      if (source) extra["data"] = source->name(), extra["split"] = split, extra["traffic"] = *traffic;
      pyb::gil_scoped_release nogil;
      eval::write_navsim_report(*out, res, opt, extra, wall);
    }
    return outd;
  },
  pyb::arg("data") = pyb::none(), pyb::arg("split") = "test", pyb::arg("agent") = pyb::none(), pyb::arg("trajectories") = pyb::none(),
  pyb::arg("scenes") = pyb::none(), pyb::arg("metric") = "pdms", pyb::arg("traffic") = pyb::none(), pyb::arg("threads") = 1,
  pyb::arg("two_stage") = false, pyb::arg("out") = pyb::none(), pyb::arg("worst") = 0, pyb::arg("inputs") = pyb::none(),
  pyb::arg("denoising_steps") = 2,
  "`prix eval` in-process: every scene of a split (data + split) or the given scenes, scored as scenes.csv scores them "
  "(one-stage EC between consecutive scenes of a log for EPDMS, two-stage aggregation with two_stage=True). "
  "agent: a spec or a callable; or trajectories {token: [8, 3]}; scenes without either score their carried trajectory. "
  "-> {'rows': [...], 'summary': {...}[, 'two_stage': {...}]}; out=DIR also writes summary.json / scenes.csv / summary.md.");

  auto meta_of = [](const std::string& team, const std::string& authors, const std::string& email, const std::string& inst,
                    const std::string& country) {
    eval::SubmissionMeta m;
    m.team_name = team, m.authors = authors, m.email = email, m.institution = inst, m.country = country;
    return m;
  };
  m.def("submission_pickle", [meta_of](const pyb::dict& first, const std::optional<pyb::dict>& second, const std::string& format,
                                       const std::string& team, const std::string& authors, const std::string& email,
                                       const std::string& inst, const std::string& country) {
    const std::string bytes = eval::navsim_submission_pickle(submission_from(first, second, format, meta_of(team, authors, email, inst, country)));
    return pyb::bytes(bytes);
  }, pyb::arg("trajectories"), pyb::arg("second_stage") = pyb::none(), pyb::arg("format") = "navsim-v1", pyb::arg("team_name") = "",
     pyb::arg("authors") = "", pyb::arg("email") = "", pyb::arg("institution") = "", pyb::arg("country") = "",
     "NAVSIM's leaderboard submission pickle (bytes) of {token: [8, 3]}; format navsim-v1 (predictions) or navsim-v2 "
     "(first_stage_predictions = trajectories, second_stage_predictions = second_stage)");
  m.def("write_submission", [meta_of](const std::string& path, const pyb::dict& first, const std::optional<pyb::dict>& second,
                                      const std::string& format, const std::string& team, const std::string& authors,
                                      const std::string& email, const std::string& inst, const std::string& country) {
    const auto sub = submission_from(first, second, format, meta_of(team, authors, email, inst, country));
    pyb::gil_scoped_release nogil;
    eval::write_navsim_submission(path, sub);
  }, pyb::arg("path"), pyb::arg("trajectories"), pyb::arg("second_stage") = pyb::none(), pyb::arg("format") = "navsim-v1",
     pyb::arg("team_name") = "", pyb::arg("authors") = "", pyb::arg("email") = "", pyb::arg("institution") = "", pyb::arg("country") = "",
     "writes submission_pickle(...) atomically to path");
}

}  // namespace prix::py
