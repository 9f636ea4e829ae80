// `prix eval`: score agents with PDMS (NAVSIM v1.1), EPDMS (v2.2) or the nuScenes metrics.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <set>

#include <nlohmann/json.hpp>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/run_lock.h"
#include "prix/core/safe_name.h"
#include "prix/data/source_spec.h"
#include "prix/eval/cases.h"
#include "prix/eval/compare.h"
#include "prix/eval/drive_runner.h"
#include "prix/eval/navsim_submission.h"
#include "prix/eval/nuscenes_scene.h"
#include "prix/eval/runner.h"
#include "prix/eval/submission_recorder.h"
#include "prix/report/report.h"
#include "tensor_module.h"
#include "verb.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;
using namespace prix::eval;
using prix::eval::AgentFrame;

struct Opts {
  std::string cases, data, split = "test", agent, metric, out, traffic;
  std::vector<std::string> agents;  // --agent, repeatable  // traffic "": the mode's default
  bool two_stage = false;
  int threads = 1, worst = 5, bench = 0;
  report::ReportOptions report;
  bool no_report = false;
  bool no_progress = false;
  bool oracle_mode = false;
  int denoising_steps = 2;  // official 2
  const CLI::Option* denoising_steps_opt = nullptr;  // given on the command line: its count()
  bool allow_invalid = false;
  std::string submission, submission_format;
  std::vector<std::string> compare;  // two finished runs
  SubmissionMeta meta;
};

// Golden cases carry their own trajectory (`--agent case`, the default with --cases).
class CaseAgent final : public Agent {
 public:
  std::string name() const override { return "case"; }
  AgentInputs inputs() const override { return AgentInputs::Privileged; }
  Plan plan(const AgentFrame& f) override {
    if (f.scene->trajectory.empty()) throw Error("case " + f.scene->token + " carries no trajectory");
    return f.scene->trajectory;
  }
};

AgentOptions agent_options(const Opts& o) {
  AgentOptions a;
  a.threads = o.threads;
  a.progress = !o.no_progress;
  a.oracle_mode = o.oracle_mode;
  a.denoising_steps = o.denoising_steps;
  return a;
}

AgentPtr make_agent(const Opts& o, bool cases_mode) {
  if (o.agent.empty() || o.agent == "case") {
    if (!cases_mode) throw Error(std::string("--agent is required with --data: ") + agent_spec_forms());
    return std::make_shared<CaseAgent>();
  }
  return parse_agent(o.agent, agent_options(o));
}

// The agent's plan of a scene without a scorer, for the submission's scenes the scorer refused (a
// test split without a logged future). Null for pdm-closed, which plans from the scorer's cache.
using ScenePlan = std::function<Plan(const scene::Scene&)>;

// --submission: every scene of the split the agent planned (scored or not: a leaderboard split has
// no logged future to score against), as NAVSIM's run_create_submission_pickle.py would write it.
void write_submission(const Opts& o, SubmissionFormat format, const std::vector<std::string>& ids,
                      const std::vector<SceneResult>& res, const SubmissionRecorder& recorded, const ScenePlan& plan,
                      const scene::SceneSource& source) {
  const auto c = recorded.collect(ids, res, plan, source, format, o.meta);
  const NavsimSubmission& sub = c.submission;
  write_navsim_submission(o.submission, sub);
  if (format == SubmissionFormat::NavsimV1)
    std::printf("submission: %zu scenes (%s) -> %s\n", sub.first_stage.size(), submission_format_name(format), o.submission.c_str());
  else
    std::printf("submission: %zu first-stage + %zu second-stage scenes (%s) -> %s\n", sub.first_stage.size(), sub.second_stage.size(),
                submission_format_name(format), o.submission.c_str());
  if (c.missing)
    std::fprintf(stderr, "prix eval: submission: %zu of %zu scene(s) have no trajectory and are left out; first: %s\n", c.missing,
                 ids.size(), c.first_missing.c_str());
}

// Invalid scenes are left out of the means (never scored as zero) and listed in scenes.csv with
// their token and reason. A mean over fewer scenes than asked for is not the split's score, so the
// exit code says so unless --allow-invalid (the count is in summary.json either way).
int report_invalid(const std::vector<SceneResult>& res, bool allow_invalid) {
  int bad = 0;
  const SceneResult* first = nullptr;
  for (auto& r : res)
    if (!r.valid) {
      ++bad;
      if (!first) first = &r;
    }
  if (!bad) return 0;
  std::fprintf(stderr, "prix eval: %d of %zu scene(s) invalid (left out of the means, reasons in scenes.csv); first: %s%s%s\n",
               bad, res.size(), first->token.c_str(), first->token.empty() ? "" : ": ", first->error.c_str());
  if (allow_invalid) return 0;
  std::fprintf(stderr, "prix eval: exit 1 because of invalid scenes (--allow-invalid accepts them)\n");
  return 1;
}

// DIR/report.html (docs/eval.md): the page a researcher opens first.
void write_report(const Opts& o, const std::vector<SceneResult>& res, const std::string& agent_name, const AgentFn& agent,
                  ScorerVersion version,
                  std::vector<std::pair<std::string, std::string>> meta, const std::vector<report::SceneInfo>& info,
                  std::function<scene::Scene(size_t)> load) {
  if (o.no_report) return;
  report::ReportInput in;
  in.title = "prix eval";
  in.version = version;
  in.meta = std::move(meta);
  in.agents = {{agent_name, &res, agent}};
  in.scenes = info;
  in.load_scene = std::move(load);
  auto st = report::write_html_report(o.out, in, o.report);
  for (auto& w : st.warnings) std::fprintf(stderr, "prix eval: report: %s\n", w.c_str());
  std::printf("report: %s/report.html (%.1f MB, %zu picture scenes)\n", o.out.c_str(), st.html_bytes / 1e6, st.picture_scenes);
}

// --metric nuscenes on a scene source (nuscenes:ROOT or a folder converted from it): the open-loop
// L2 / collision metrics in both conventions, labelled (spec nuscenes.md, docs/datasets.md).
int eval_nuscenes_data(const Opts& o) {
  const auto source = data::open_scene_source(o.data);
  const auto ids = source->tokens(o.split);
  if (ids.empty()) throw Error(source->name() + ": split '" + o.split + "' holds no keyframes of the scenes present");
  const std::string& agent = o.agent;
  if (agent.empty() || agent == "pdm-closed" || agent == "case")
    throw Error("--metric nuscenes with --data needs --agent expert, constant-velocity, checkpoint:WEIGHTS or a trajectories file");
  // The expert is the logged LIDAR_TOP future itself (spec nuscenes.md), not a rear-axle plan.
  AgentPtr planner = agent == "expert" ? nullptr : parse_agent(agent, agent_options(o));
  std::shared_ptr<const std::map<std::string, Plan>> planned;
  if (planner && planner->prefers_split())
    planned = std::make_shared<const std::map<std::string, Plan>>(planner->plan_split(source, o.split));
  std::vector<NuscCase> cases;
  for (auto& id : ids) {
    const scene::Scene s = source->load(id, false);
    std::vector<geom::Vec2> pred;
    if (!planner) {
      pred = s.lidar_future;
    } else if (planned) {
      auto it = planned->find(id);
      if (it == planned->end()) throw Error(planner->name() + ": no trajectory for scene " + id);
      pred = plan_in_lidar_frame(s, it->second);
    } else {
      pred = plan_in_lidar_frame(s, planner->plan({&s, nullptr}));
    }
    cases.push_back(nusc_case_from_scene(s, pred));
  }
  write_nuscenes_report(o.out, cases);
  {  // what was scored, beside the numbers
    const std::string path = o.out + "/summary.json";
    auto j = nlohmann::json::parse(read_file(path));
    j["data"] = source->name();
    j["split"] = o.split;
    j["agent"] = agent;
    j["keyframes"] = cases.size();
    write_file_atomic(path, j.dump(1) + "\n");
  }
  std::vector<NuscSample> sd;
  std::vector<NuscGridSample> vad, stp3;
  for (auto& c : cases) sd.push_back(sparsedrive_sample(c)), vad.push_back(vad_sample(c)), stp3.push_back(stp3_sample(c));
  const NuscSummary a = summarize(sd);
  std::printf("nuscenes: %zu keyframes of %s split %s, agent %s -> %s\n", cases.size(), source->name().c_str(), o.split.c_str(),
              agent.c_str(), o.out.c_str());
  std::printf("  %-44s %5s  L2 1s %.4f 2s %.4f 3s %.4f avg %.4f | Col%% 1s %.3f 2s %.3f 3s %.3f avg %.3f\n",
              "SparseDrive (box-based, planning_eval.py)", std::to_string(a.evaluated_samples).c_str(), a.l2_1s, a.l2_2s,
              a.l2_3s, a.l2_avg, a.col_1s, a.col_2s, a.col_3s, a.col_avg);
  for (auto& [label, v] : {std::pair<const char*, const std::vector<NuscGridSample>*>{"VAD (grid-based, metric_stp3.py)", &vad},
                           {"ST-P3 (grid-based, stp3/metrics.py)", &stp3}}) {
    const NuscGridSummary g = summarize_grid(*v);
    std::printf("  %-44s %5s  L2 1s %.4f 2s %.4f 3s %.4f avg %.4f | Col%% 1s %.3f 2s %.3f 3s %.3f avg %.3f\n", label,
                std::to_string(g.evaluated_samples).c_str(), g.l2_1s, g.l2_2s, g.l2_3s, g.l2_avg, g.col_1s, g.col_2s, g.col_3s,
                g.col_avg);
  }
  std::printf("  (evaluated = keyframes with a complete 3 s future; averaged up to t; GT collision rate in summary.json)\n");
  return 0;
}

// A trajectories FILE with plans for scenes the split does not hold (another split, a typo, a
// stale file): said once, with the count and the first of them, instead of ignored in silence.
void warn_unused_trajectories(const Opts& o, const std::vector<std::string>& ids) {
  if (o.agent.empty() || o.agent == "expert" || o.agent == "constant-velocity" || o.agent == "pdm-closed" ||
      o.agent == "case" || is_checkpoint_spec(o.agent))
    return;
  const auto trajs = read_trajectories_file(o.agent);
  const std::set<std::string> in_split(ids.begin(), ids.end());
  size_t extra = 0;
  std::string first;
  for (auto& [token, poses] : trajs)
    if (!in_split.count(token) && !extra++) first = token;
  if (extra)
    std::fprintf(stderr, "prix eval: %s: %zu of %zu trajectories are for scenes not in split '%s' (not scored); first: %s\n",
                 o.agent.c_str(), extra, trajs.size(), o.split.c_str(), app::one_printable_line(first).c_str());
}

// One agent scored on a --data split: the report folder as it has always been. With `collect`
// (several --agent), the results go there and report.html is left to the caller.
struct Collected {
  std::string name;
  std::vector<SceneResult> res;
  AgentFn fn;
};
int eval_data(Opts& o, const RunOptions& opt, SubmissionFormat sub_format, std::chrono::steady_clock::time_point t0,
              std::vector<Collected>* collect, std::vector<report::SceneInfo>* info_out = nullptr) {
    const auto source = data::open_scene_source(o.data);
    // Two-stage: the split's groups (checked before any work), scored as the split <split>_two_stage.
    std::vector<TwoStageEntry> groups;
    if (o.two_stage) {
      groups = source->two_stage_groups(o.split);
      if (groups.empty()) throw Error("--two-stage: split '" + o.split + "' of " + source->name() + " has no scenes");
      o.split += "_two_stage";
    }
    const AgentPtr planner = make_agent(o, false);
    AgentFn agent;
    ScenePlan plan;
    if (planner->prefers_split()) {  // a trained model: plan every scene of the split first (batched), then score
      auto planned_split = std::make_shared<const std::map<std::string, Plan>>(planner->plan_split(source, o.split));
      agent = planned_function(planned_split, planner->name());
      plan = [planned_split, name = planner->name()](const scene::Scene& s) {
        auto it = planned_split->find(s.token);
        if (it == planned_split->end()) throw Error(name + ": no trajectory for scene " + s.token);
        return it->second;
      };
    } else {
      agent = scoring_function(planner);
      if (o.agent != "pdm-closed") plan = [planner](const scene::Scene& s) { return planner->plan({&s, nullptr}); };
    }
    const SubmissionRecorder recorded;
    if (!o.submission.empty()) agent = recorded.wrap(agent);
    const auto ids = source->tokens(o.split);
    warn_unused_trajectories(o, ids);
    std::vector<report::SceneInfo> info(ids.size());
    auto res = score_scenes(ids.size(), [&](size_t i) {
          auto s = source->load(ids[i], false);
          info[i] = {s.scenario, s.weather};
          return s;
        }, agent, opt, [&](size_t i) { return ids[i]; });
    std::map<std::string, std::string> extra = {{"data", source->name()}, {"split", o.split}, {"agent", o.agent},
                                                {"traffic", o.traffic}};
    if (o.denoising_steps_opt->count() > 0) extra["denoising_steps"] = std::to_string(o.denoising_steps);
    if (o.two_stage) {
      const TwoStageSummary ts = aggregate_two_stage(res, groups);
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.6f", ts.epdms), extra["two_stage_epdms"] = buf;
      std::snprintf(buf, sizeof buf, "%.6f", ts.stage1), extra["two_stage_stage1_mean"] = buf;
      std::snprintf(buf, sizeof buf, "%.6f", ts.stage2), extra["two_stage_stage2_weighted_mean"] = buf;
      extra["two_stage_entries"] = std::to_string(ts.used) + " of " + std::to_string(ts.entries);
      std::printf("two-stage EPDMS %.4f (%.2f on 0-100) over %d of %d groups (stage 1 mean %.4f, stage 2 weighted mean %.4f)%s\n",
                  ts.epdms, 100 * ts.epdms, ts.used, ts.entries, ts.stage1, ts.stage2,
                  ts.left_out_scenes ? (", " + std::to_string(ts.left_out_scenes) + " scene(s) without a valid pair left out").c_str()
                                     : "");
    }
    double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!o.submission.empty()) extra["submission"] = o.submission;
    write_navsim_report(o.out, res, opt, extra, wall);
    if (collect) {
      collect->push_back({planner->name(), res, agent});
      if (info_out) *info_out = info;
    } else {
      write_report(o, res, planner->name(), agent, opt.version,
                 {{"dataset", source->name()}, {"split", o.split}, {"agent", o.agent},
                  {"seed", std::to_string(o.report.seed) + " (picture sample)"}},
                 info, [&](size_t i) { return source->load(ids[i], true); });
    }
    double s = 0;
    int n = 0;
    for (auto& r : res)
      if (r.valid) s += r.row.score, ++n;
    if (n)
      std::printf("%d/%zu valid scenes, mean score %.4f (%.2f on 0-100) -> %s\n", n, res.size(), s / n, 100 * s / n, o.out.c_str());
    else  // as summary.json says (null): no mean exists, and 0 would read as one
      std::printf("0/%zu valid scenes, mean score n/a (no valid scene) -> %s\n", res.size(), o.out.c_str());
    if (!o.submission.empty()) write_submission(o, sub_format, ids, res, recorded, plan, *source);
    return report_invalid(res, o.allow_invalid);
}

// Several --agent on one split: each agent's report folder in OUT/<agent>/, and one summary.json
// and one report.html with all of them at OUT.
int eval_data_agents(Opts& o, const RunOptions& opt, SubmissionFormat sub_format, std::chrono::steady_clock::time_point t0) {
  if (!o.submission.empty()) throw Error("--submission writes one agent's plans: give one --agent");
  if (o.two_stage) throw Error("--two-stage scores one agent at a time: give one --agent");
  std::vector<Collected> all;
  std::vector<report::SceneInfo> info;
  nlohmann::ordered_json summary;
  summary["data"] = o.data, summary["split"] = o.split, summary["agents"] = nlohmann::ordered_json::object();
  int rc = 0;
  for (auto& a : o.agents) {
    Opts one = o;
    one.agent = a;
    one.agents = {a};
    one.out = join_under(o.out, eval::drive_agent_folder(a), "--agent", "agent folder");
    one.no_report = true;
    std::printf("agent %s -> %s\n", a.c_str(), one.out.c_str());
    rc |= eval_data(one, opt, sub_format, t0, &all, &info);
    const ScoreSummary sm = summarize(all.back().res, opt.version);
    nlohmann::ordered_json j;
    j["score"] = sm.valid ? nlohmann::ordered_json(sm.score) : nlohmann::ordered_json(nullptr);
    for (auto& [k, v] : sm.metrics) j["metrics"][k] = v;
    j["valid_scenes"] = sm.valid, j["invalid_scenes"] = sm.invalid, j["folder"] = eval::drive_agent_folder(a);
    summary["agents"][all.back().name] = j;
  }
  write_file_atomic(o.out + "/summary.json", summary.dump(1) + "\n");
  if (!o.no_report) {
    const auto source = data::open_scene_source(o.data);
    const auto ids = source->tokens(o.split);
    report::ReportInput in;
    in.title = "prix eval";
    in.version = opt.version;
    in.meta = {{"dataset", source->name()}, {"split", o.split}, {"agents", std::to_string(all.size())},
               {"seed", std::to_string(o.report.seed) + " (picture sample)"}};
    for (auto& c : all) in.agents.push_back({c.name, &c.res, c.fn});
    in.scenes = info;
    in.load_scene = [&](size_t i) { return source->load(ids[i], true); };
    auto st = report::write_html_report(o.out, in, o.report);
    for (auto& w : st.warnings) std::fprintf(stderr, "prix eval: report: %s\n", w.c_str());
    std::printf("report: %s/report.html (%zu agents, %.1f MB)\n", o.out.c_str(), all.size(), st.html_bytes / 1e6);
  }
  return rc;
}

// --compare R1 R2: two finished runs side by side (eval/compare.h).
int eval_compare(const Opts& o) {
  if (!o.cases.empty() || !o.data.empty() || !o.agent.empty())
    throw Error("--compare R1 R2 reads two finished runs: it takes no --data, --cases or --agent");
  const RunComparison c = compare_runs(o.compare[0], o.compare[1]);
  write_comparison(o.out, c);
  std::printf("%s-> %s/compare.md, compare.json\n", comparison_table(c).c_str(), o.out.c_str());
  return 0;
}

// The options checked before any work: the scoring rules (metric, traffic, two-stage), the
// submission's, the agents'. Returns the scorer's options and the submission format.
RunOptions checked_run_options(Opts& o, SubmissionFormat& sub_format) {
  if (o.cases.empty() == o.data.empty()) throw Error("give exactly one of --cases DIR or --data DIR (or --compare R1 R2)");
  if (!o.metric.empty() && o.metric != "pdms" && o.metric != "epdms" && o.metric != "nuscenes")
    throw Error("unknown --metric '" + o.metric + "': use pdms, epdms or nuscenes");
  RunOptions opt;
  if (o.threads == 0) o.threads = 1;
  opt.threads = o.threads;
  opt.progress = !o.no_progress;
  opt.worst_pngs = o.worst;
  opt.bench_repeats = o.bench;
  opt.version = o.metric == "epdms" ? ScorerVersion::V2_2 : ScorerVersion::V1_1;
  if (o.two_stage && (o.data.empty() || o.metric != "epdms"))
    throw Error("--two-stage is NAVSIM v2.2's EPDMS aggregation: it needs --data and --metric epdms");
  if (o.traffic.empty()) o.traffic = o.two_stage ? "reactive" : "non-reactive";  // NAVSIM's defaults
  if (o.traffic != "non-reactive" && o.traffic != "reactive")
    throw Error("unknown --traffic '" + o.traffic + "': use non-reactive or reactive");
  if (o.traffic == "reactive" && opt.version != ScorerVersion::V2_2)
    throw Error("--traffic reactive needs --metric epdms (NAVSIM v1.1 PDMS replays the log)");
  opt.traffic = o.traffic == "reactive" ? Traffic::Reactive : Traffic::NonReactive;
  sub_format = opt.version == ScorerVersion::V2_2 ? SubmissionFormat::NavsimV2 : SubmissionFormat::NavsimV1;
  if (!o.submission_format.empty()) sub_format = parse_submission_format(o.submission_format);
  if (!o.submission.empty()) {
    if (o.data.empty() || o.metric == "nuscenes")
      throw Error("--submission writes NAVSIM's leaderboard file: it needs --data and --metric pdms or epdms");
    if (o.agent.empty() || o.agent == "case") throw Error("--submission needs --agent");
    NavsimSubmission probe;  // bad metadata (not UTF-8) fails here, before any work
    probe.meta = o.meta;
    navsim_submission_pickle(probe);
    std::vector<std::string> unset;
    for (auto& [name, v] : {std::pair<const char*, const std::string*>{"--team-name", &o.meta.team_name},
                            {"--authors", &o.meta.authors}, {"--email", &o.meta.email},
                            {"--institution", &o.meta.institution}, {"--country", &o.meta.country}})
      if (v->empty()) unset.push_back(name);
    if (!unset.empty()) {
      std::string l;
      for (auto& u : unset) l += (l.empty() ? "" : ", ") + u;
      std::fprintf(stderr, "prix eval: submission: %s not set (empty in the file; the leaderboard asks for them)\n", l.c_str());
    }
  } else if (!o.submission_format.empty()) {
    throw Error("--submission-format needs --submission FILE");
  }
  if (o.denoising_steps_opt->count() > 0 &&
      std::none_of(o.agents.begin(), o.agents.end(), [](const std::string& a) { return is_checkpoint_spec(a); }))
    throw Error("--denoising-steps applies to a trained model: it needs --agent checkpoint:WEIGHTS");
  return opt;
}

// --cases DIR: golden scoring cases (navsim-case/1 and nuscenes-plan-case/1), each with the
// trajectory it carries or the --agent's.
int eval_cases(const Opts& o, const RunOptions& opt, std::chrono::steady_clock::time_point t0) {
  std::vector<std::string> files;
  if (fs::is_directory(o.cases)) {
    for (auto& e : fs::directory_iterator(o.cases)) {
      auto ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".json" || ext == ".jsonl") && !case_file_format(e.path().string()).empty())
        files.push_back(e.path().string());
    }
    std::sort(files.begin(), files.end());
  } else if (fs::exists(o.cases)) {
    files.push_back(o.cases);
  }
  if (files.empty()) throw Error(o.cases + ": no case files (navsim-case/1 or nuscenes-plan-case/1 JSON)");
  std::vector<NavsimCase> nav;
  std::vector<NuscCase> nus;
  for (auto& f : files) {
    std::string fmt = case_file_format(f);
    if (fmt == "navsim-case/1")
      for (auto& c : read_navsim_cases(f)) nav.push_back(std::move(c));
    else if (fmt == "nuscenes-plan-case/1")
      for (auto& c : read_nuscenes_cases(f)) nus.push_back(std::move(c));
    else  // a file named on the command line that is not a case file (a folder skips such files)
      throw FileError(f, "not a navsim-case/1 or nuscenes-plan-case/1 file (its first object has no known \"format\")");
  }
  if (!nus.empty() && (o.metric.empty() || o.metric == "nuscenes")) {
    write_nuscenes_report(nav.empty() ? o.out : o.out + "/nuscenes", nus);
    std::printf("nuscenes: %zu cases -> %s\n", nus.size(), (nav.empty() ? o.out : o.out + "/nuscenes").c_str());
  }
  if (!nav.empty() && o.metric != "nuscenes") {
    const AgentPtr planner = make_agent(o, true);
    const AgentFn agent = scoring_function(planner);
    auto res = score_scenes(nav.size(), [&](size_t i) { return nav[i].scene; }, agent, opt);
    double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    write_navsim_report(o.out, res, opt, {{"cases", o.cases}, {"agent", o.agent.empty() ? "case" : o.agent}}, wall);
    std::vector<report::SceneInfo> info;
    for (auto& c : nav) info.push_back({c.scene.scenario, c.scene.weather});
    write_report(o, res, planner->name(), agent, opt.version,
                 {{"dataset", "golden cases " + o.cases}, {"agent", o.agent.empty() ? "case" : o.agent},
                  {"seed", std::to_string(o.report.seed) + " (picture sample)"}},
                 info, [&](size_t i) { return nav[i].scene; });
    double s = 0;
    int n = 0;
    for (auto& r : res)
      if (r.valid) s += r.row.score, ++n;
    const char* metric = opt.version == ScorerVersion::V2_2 ? "epdms" : "pdms";
    if (n)
      std::printf("%s: %d/%zu valid cases, mean score %.6f -> %s\n", metric, n, res.size(), s / n, o.out.c_str());
    else
      std::printf("%s: 0/%zu valid cases, mean score n/a (no valid case) -> %s\n", metric, res.size(), o.out.c_str());
    return report_invalid(res, o.allow_invalid);
  }
  return 0;
}

prix::app::Verb v("eval", "score agents with PDMS / EPDMS / nuScenes", [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--cases", o->cases, "folder (or file) of golden cases: navsim-case/1 or nuscenes-plan-case/1");
  sub.add_option("--data", o->data, "scene source: world:DIR (or a dataset folder), navsim:ROOT[,split=,filter=,maps=] or nuscenes:ROOT[,version=v1.0-mini]");
  sub.add_option("--split", o->split, "split to score (with --data)")->capture_default_str();
  sub.add_option("--agent", o->agents,
                 "expert | constant-velocity | pdm-closed | checkpoint:WEIGHTS | FILE (.safetensors / .json); default with "
                 "--cases: the case's own trajectory. Several (--agent A --agent B, with --data): each in OUT/<agent>/, one "
                 "summary.json and report.html with all")
      ->take_all();
  sub.add_option("--metric", o->metric, "pdms | epdms | nuscenes (default: pdms; nuscenes for nuScenes cases)");
  sub.add_option("--traffic", o->traffic,
                 "EPDMS traffic: non-reactive (log replay; one-stage default) or reactive (NAVSIM v2.2's IDM vehicles; "
                 "--two-stage default)");
  sub.add_flag("--two-stage", o->two_stage,
               "NAVSIM v2.2's two-stage EPDMS: score each scene of --split, its frame 0.5 s earlier and its synthetic "
               "follow-ups, and weight the follow-ups by where the agent's plan ends (a world generated with "
               "two_stage.enabled: true; needs --data and --metric epdms)");
  sub.add_option("--out", o->out, "report folder (summary.json, scenes.csv, summary.md, report.html)")->required();
  prix::app::add_threads_option(sub, o->threads, "scenes scored in parallel (default 1)");
  sub.add_option("--worst", o->worst, "PNG pictures of the N worst scenes")->capture_default_str()->check(CLI::Range(0, 1000));
  sub.add_flag("--no-progress", o->no_progress, "no progress bar");
  sub.add_option("--report-images", o->report.worst_images, "report.html: pictures of the N worst scenes")
      ->capture_default_str()->check(CLI::Range(0, 100000));
  sub.add_option("--report-sample", o->report.sample_images, "report.html: pictures of N more scenes drawn at random")
      ->capture_default_str()->check(CLI::Range(0, 100000));
  sub.add_option("--report-seed", o->report.seed, "seed of that sample")->capture_default_str();
  sub.add_flag("--no-report", o->no_report, "no report.html");
  sub.add_flag("--allow-invalid", o->allow_invalid,
               "exit 0 even when some scenes are invalid (missing, unreadable, bad trajectory); they stay out of the means");
  sub.add_flag("--oracle-mode", o->oracle_mode,
               "diagnostic for checkpoint agents: plan with the mode nearest to the expert instead of the top-scoring one "
               "(bounds what a perfect mode classifier would score)");
  o->denoising_steps_opt = sub.add_option("--denoising-steps", o->denoising_steps,
                 "checkpoint agents with the diffusion head: denoising steps at inference (official 2: timesteps 10, 0; "
                 "the paper ablates 1 / 2 / 4)")
      ->capture_default_str()->check(CLI::Range(1, 20));
  sub.add_option("--submission", o->submission,
                 "also write NAVSIM's leaderboard submission pickle (every planned scene of the split; with --data)");
  sub.add_option("--submission-format", o->submission_format,
                 "navsim-v1 (\"predictions\", PDMS leaderboard) | navsim-v2 (first/second-stage predictions, EPDMS); "
                 "default: navsim-v2 with --metric epdms, else navsim-v1");
  sub.add_option("--team-name", o->meta.team_name, "submission: team name (default empty; the leaderboard wants it set)");
  sub.add_option("--authors", o->meta.authors, "submission: authors (default empty)");
  sub.add_option("--email", o->meta.email, "submission: contact e-mail (default empty)");
  sub.add_option("--institution", o->meta.institution, "submission: institution (default empty)");
  sub.add_option("--country", o->meta.country, "submission: country / region (default empty)");
  sub.add_option("--compare", o->compare,
                 "put two finished eval runs side by side instead of scoring: R1 R2 (their scenes.csv), paired by scene, "
                 "with the per-scene differences' means and standard errors -> OUT/compare.md / compare.json")
      ->expected(2);
  sub.add_option("--bench", o->bench, "also score N perturbed copies of every trajectory and report trajectories/s/core")
      ->check(CLI::Range(0, 10000000));
  return std::function<int()>([o]() -> int {
    // One run per --out: two evals into one folder would mix their files (the `prix train` rule).
    make_dirs(o->out);
    RunLock lock(o->out);
    if (o->agents.size() == 1) o->agent = o->agents[0];
    if (o->agents.size() > 1 && o->data.empty()) throw Error("several --agent need --data (one split, every agent on it)");
    if (o->agents.size() > 1 && o->metric == "nuscenes") throw Error("--metric nuscenes scores one --agent at a time");
    if (!o->compare.empty()) return eval_compare(*o);
    SubmissionFormat sub_format = SubmissionFormat::NavsimV1;
    const RunOptions opt = checked_run_options(*o, sub_format);
    const auto t0 = std::chrono::steady_clock::now();
    if (!o->cases.empty()) return eval_cases(*o, opt, t0);
    if (o->metric == "nuscenes") return eval_nuscenes_data(*o);
    if (o->agents.size() <= 1) return eval_data(*o, opt, sub_format, t0, nullptr);
    return eval_data_agents(*o, opt, sub_format, t0);
  });
});
}  // namespace
