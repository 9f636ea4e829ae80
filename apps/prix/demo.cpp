// `prix demo`: the whole story on the built-in synthetic world, on a laptop. Generates a world,
// makes anchors, trains prix-tiny and the blind ego-status MLP, scores both and the
// constant-velocity and expert agents with PDMS on the held-out test split, and writes a report
// folder (summary.json / summary.md, loss curves, per-agent score reports, pictures of planned
// vs expert trajectories on camera and BEV views).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <set>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/log.h"
#include "prix/data/builders.h"
#include "prix/data/source_spec.h"
#include "prix/eval/agent.h"
#include "prix/eval/curation.h"
#include "prix/eval/drive_runner.h"
#include "prix/eval/paired_margin.h"
#include "prix/eval/runner.h"
#include "prix/report/drive_report.h"
#include "prix/report/report.h"
#include "prix/torchutil/runtime.h"
#include "prix/train/anchors.h"
#include "prix/train/local_ranks.h"
#include "prix/train/train_config.h"
#include "prix/train/trainer.h"
#include "prix/viz/bev.h"
#include "prix/viz/camera_overlay.h"
#include "prix/viz/png.h"
#include "prix/world/dataset.h"
#include "prix/world/world.h"
#include "verb.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;
using Clock = std::chrono::steady_clock;

// The demo's world: 1800 curated scenes, of which ~50% test, ~5.5% validation, ~44.5% (~800)
// training. The margin between two agents on a test split is a mean of per-scene differences
// whose spread is ~0.36 PDMS (0 / 1 outcomes), so on ~290 test scenes (the previous 1200-scene
// world, 25% test) its standard error was ~2.1 points, as large as the seed-to-seed spread of
// the margin; ~900 test scenes bring it to ~1.2 (docs/training.md, "A test split that can tell
// the margin"). Training sees as many scenes as before; the test split costs only world
// generation and scoring (~40 s more here).
constexpr int kDemoScenes = 1800;
constexpr double kDemoValFraction = 0.055, kDemoTestFraction = 0.50;
// The closed-loop table: the first test scenes, each driven 15 s (docs/closed-loop.md, "The
// demo's table" gives the cost per agent).
constexpr int kDemoDriveScenes = 120, kQuickDriveScenes = 6;

struct Opts {
  std::string out;
  uint64_t seed = 0;
  int threads = 0, scenes = 0, epochs = 0, procs = 0;
  bool quick = false, no_curate = false;
};

using Trajs = std::map<std::string, std::vector<geom::Pose2>>;

nlohmann::ordered_json agent_summary(const std::vector<eval::SceneResult>& res) {
  const auto sum = eval::summarize(res, eval::ScorerVersion::V1_1);
  nlohmann::ordered_json j;
  j["PDMS"] = 100.0 * (sum.valid ? sum.score : 0.0);
  for (auto& [k, v] : sum.metrics) j[k] = 100.0 * (sum.valid ? v : 0.0);
  j["scenes"] = sum.valid;
  j["invalid"] = sum.invalid;
  return j;
}

// summary.json's "closed_loop": per agent the drive summary, prix-tiny's margins over the others
// (CLS and Driving Score, paired by scene, with their standard errors) and the same per scenario kind.
nlohmann::ordered_json closed_loop_summary(const std::vector<std::pair<std::string, std::vector<eval::RouteResult>>>& driven) {
  nlohmann::ordered_json j;
  std::map<std::string, const std::vector<eval::RouteResult>*> by;
  for (auto& [a, routes] : driven) {
    by[a] = &routes;
    j["agents"][a] = nlohmann::ordered_json::parse(eval::drive_summary_json(eval::summarize_routes(routes)));
  }
  auto margin = [](const std::vector<eval::RouteResult>& x, const std::vector<eval::RouteResult>& y, bool cls) {
    std::vector<double> d;
    for (size_t i = 0; i < x.size() && i < y.size(); ++i)
      d.push_back(cls ? x[i].cls() - y[i].cls() : x[i].driving_score() - y[i].driving_score());
    return eval::paired_margin_of_differences(d);
  };
  for (auto& [a, routes] : driven) {
    if (a == "prix-tiny") continue;
    const auto c = margin(*by["prix-tiny"], routes, true), d = margin(*by["prix-tiny"], routes, false);
    j["margins"]["prix-tiny - " + a] = {{"cls", c.mean}, {"cls_se", c.se}, {"driving_score", d.mean}, {"driving_score_se", d.se},
                                        {"scenes", c.scenes}};
  }
  std::map<std::string, std::map<std::string, std::vector<eval::RouteResult>>> kinds;
  for (auto& [a, routes] : driven)
    for (auto& r : routes) kinds[r.scenario][a].push_back(r);
  for (auto& [kind, per] : kinds)
    for (auto& [a, routes] : per) {
      const auto s = eval::summarize_routes(routes);
      j["by_kind"][kind][a] = {{"cls", s.cls}, {"driving_score", s.driving_score}, {"scenes", s.routes}};
    }
  return j;
}

// The closed-loop table of summary.md.
std::string closed_loop_markdown(const nlohmann::ordered_json& cl) {
  std::string md = "\n### Closed loop (15 s per scene at 2 Hz replanning, reactive traffic; docs/closed-loop.md)\n\n"
                   "| agent | CLS-R | Driving Score | success % | route completion % | comfort % | collisions | red lights | off road |\n"
                   "|---|---|---|---|---|---|---|---|---|\n";
  char buf[512];
  for (auto& [a, j] : cl["agents"].items()) {
    auto inf = [&](const char* k) { return j["infractions"].contains(k) ? j["infractions"][k].get<int>() : 0; };
    const int coll = inf("collision_vehicle") + inf("collision_pedestrian") + inf("collision_bicycle") + inf("collision_static");
    std::snprintf(buf, sizeof buf, "| %s | %.1f | %.1f | %.1f | %.1f | %.1f | %d | %d | %d |\n", a.c_str(), j["cls"].get<double>(),
                  j["driving_score"].get<double>(), j["success_rate"].get<double>(), j["route_completion"].get<double>(),
                  j["comfort"].get<double>(), coll, inf("red_light"), inf("off_road"));
    md += buf;
  }
  md += "\nReplays (time slider, cameras) of each agent's worst routes: `drive/report.html`; videos in `drive/videos/`; "
        "every route in `drive/routes.csv`.\n";
  md += "\nprix-tiny's closed-loop margin (paired by scene, ± standard error):";
  for (auto& [k, m] : cl["margins"].items()) {
    std::snprintf(buf, sizeof buf, " %s: CLS %+.1f ± %.1f, DS %+.1f ± %.1f;", k.substr(std::string("prix-tiny - ").size()).c_str(),
                  m["cls"].get<double>(), m["cls_se"].get<double>(), m["driving_score"].get<double>(),
                  m["driving_score_se"].get<double>());
    md += buf;
  }
  md += "\n\n| kind | scenes | prix-tiny CLS / DS | ego-status-mlp CLS / DS | constant-velocity CLS / DS | pdm-closed CLS / DS |\n"
        "|---|---|---|---|---|---|\n";
  for (auto& [kind, per] : cl["by_kind"].items()) {
    md += "| " + kind + " | " + std::to_string(per.begin().value()["scenes"].get<int>()) + " |";
    for (const char* a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "pdm-closed"}) {
      if (!per.contains(a)) {
        md += " - |";
        continue;
      }
      std::snprintf(buf, sizeof buf, " %.1f / %.1f |", per[a]["cls"].get<double>(), per[a]["driving_score"].get<double>());
      md += buf;
    }
    md += "\n";
  }
  return md;
}

// Camera view with trajectories above the BEV picture of the same scene.
cv::Mat scene_picture(const scene::Scene& s, const std::vector<std::pair<std::string, std::pair<std::vector<geom::Pose2>, cv::Scalar>>>& t) {
  auto rgb = data::stitched_camera(s, 1024, 256);
  cv::Mat cam(256, 1024, CV_8UC3, rgb.data()), bgr;
  cv::cvtColor(cam, bgr, cv::COLOR_RGB2BGR);
  std::vector<viz::BevTrajectory> extra;
  int y = 20;
  for (auto& [name, pc] : t) {
    viz::draw_trajectory_on_camera(bgr, s.cameras, pc.first, pc.second, 2);
    extra.push_back({pc.first, pc.second, name, name != "expert"});
    cv::putText(bgr, name, {10, y}, cv::FONT_HERSHEY_SIMPLEX, 0.55, pc.second, 2, cv::LINE_AA);
    y += 22;
  }
  viz::BevStyle st;
  st.width = 1024, st.height = 520;
  cv::Mat bev = viz::draw_bev(s, st, extra);
  cv::Mat out;
  cv::vconcat(bgr, bev, out);
  return out;
}

prix::app::Verb v("demo", prix::app::tensor_verb_help("demo"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--out", o->out, "report directory (default runs/demo, with --quick runs/demo-quick)");
  sub.add_option("--seed", o->seed, "seed of the world and of training")->capture_default_str();
  prix::app::add_threads_option(sub, o->threads, "threads (default: all cores)");
  sub.add_option("--scenes", o->scenes, "world size (default 1800: ~800 training, ~100 validation, ~900 test scenes; --quick 120)");
  sub.add_option("--epochs", o->epochs, "prix-tiny epochs (default from configs/train/tiny.yaml; --quick 1)");
  sub.add_option("--procs", o->procs,
                 "prix-tiny trains on this many data-parallel processes, the threads shared out and the recipe's batch "
                 "split over them (default: 2 when there are 2 threads or more, else 1)");
  sub.add_flag("--quick", o->quick, "smoke run of seconds (120-scene world, 1 epoch): checks the pipeline, not the planner");
  sub.add_flag("--no-curate", o->no_curate,
               "use every generated scene (default: NAVSIM's curation, only scenes constant velocity fails and the expert passes)");
  return std::function<int()>([o]() -> int {
    const auto t0 = Clock::now();
    if (o->epochs < 0) throw Error("demo: --epochs " + std::to_string(o->epochs) + " must be positive (0 = the recipe's)");
    if (o->scenes < 0) throw Error("demo: --scenes " + std::to_string(o->scenes) + " must be positive (0 = the default)");
    const int threads = set_threads(o->threads);
    const int scenes = o->scenes > 0 ? o->scenes : (o->quick ? 120 : kDemoScenes);
    // The k-means anchors need num_anchors training trajectories: refuse a world too small for
    // them before generating it (the train split is ~ 1 - val - test of the scenes).
    const int num_anchors = model::load_model_config(app::resolve_model_config("prix-tiny")).num_anchors;
    {
      const int k = num_anchors;
      const int train_scenes = (int)std::floor(scenes * (1.0 - kDemoValFraction - kDemoTestFraction) * 0.8);
      if (train_scenes < k)
        throw Error("demo: --scenes " + std::to_string(scenes) + " gives about " + std::to_string(train_scenes) +
                    " training scenes, fewer than the " + std::to_string(k) + " anchors k-means needs (prix-tiny num_anchors); "
                    "use --scenes " + std::to_string((int)std::ceil(k / ((1.0 - kDemoValFraction - kDemoTestFraction) * 0.8))) + " or more");
    }
    // prix-tiny's thin convolutions do not split across intra-op threads (2 threads trained at 21
    // samples/s, 1 at 19.5): two single-thread processes on the same global batch train at 35.
    if (o->procs < 0 || o->procs > threads)
      throw Error("demo: --procs " + std::to_string(o->procs) + " must be in [1, " + std::to_string(threads) + "] (the threads)");
    const int procs = o->procs > 0 ? o->procs : (threads >= 2 ? 2 : 1);
    // --quick writes elsewhere by default: its world (another size) must not meet a full run's.
    const std::string out = fs::absolute(!o->out.empty() ? o->out : (o->quick ? "runs/demo-quick" : "runs/demo")).string();
    make_dirs(out);
    log_info("demo: " + std::to_string(scenes) + " scenes, seed " + std::to_string(o->seed) + ", " + std::to_string(threads) +
             " threads (prix-tiny on " + std::to_string(procs) + " process(es)), report in " + out);
    nlohmann::ordered_json timing;
    auto lap = [&, last = Clock::now()](const std::string& what) mutable {
      double s = std::chrono::duration<double>(Clock::now() - last).count();
      timing[what] = s;
      last = Clock::now();
      log_info("demo: " + what + " done in " + std::to_string((int)s) + " s");
    };
    const std::string anchors = out + "/anchors.safetensors";
    // 0. the training recipes (prix-tiny and the blind baseline, with the demo's anchors and a
    // feature cache), checked before any work so that a bad --epochs fails at once
    auto recipe = [&](const std::string& rel, const std::string& name, int epochs, int procs) {
      auto tc = train::TrainConfig::from_file(app::resolve_config(rel));
      // The recipe's batch is the global batch: each of the processes takes its share.
      if (tc.batch_size % procs != 0)
        throw Error("demo: --procs " + std::to_string(procs) + " does not divide " + rel + "'s batch_size " +
                    std::to_string(tc.batch_size));
      tc.batch_size /= procs;
      tc.anchors = anchors;
      tc.seed = o->seed;
      tc.data.feature_cache = out + "/cache";
      if (epochs > 0) tc.epochs = epochs;
      if (o->quick) tc.val_every_epochs = 0, tc.schedule.type = "constant";
      // The recipe's own checks (e.g. the warm-up must be shorter than --epochs) run on the result.
      const std::string p = out + "/" + name + ".train.yaml";
      tc = train::TrainConfig::from_string(tc.to_yaml(), rel + (epochs > 0 ? " with --epochs " + std::to_string(epochs) : ""));
      write_file_atomic(p, tc.to_yaml());
      return p;
    };
    // How each model trains: prix-tiny on `procs` processes sharing the threads; the blind MLP on
    // one process and one thread (its matrices are too small to share: with two intra-op threads
    // its 40 epochs took 56 s, the pool's workers spin-waiting between ops, with one 10 s).
    struct Training {
      std::string name, recipe;
      int procs, threads;
    };
    const std::vector<Training> trainings = {
        {"prix-tiny", recipe("configs/train/tiny.yaml", "prix-tiny", o->quick ? 1 : o->epochs, procs), procs,
         std::max(1, threads / procs)},
        {"ego-status-mlp", recipe("configs/train/ego-mlp.yaml", "ego-status-mlp", o->quick ? 2 : 0, 1), 1, 1}};
    // 1. world
    const std::string world = out + "/world";
    world::CurationCounts curation;
    const bool curated = !o->no_curate;
    {
      auto wc = world::load_world_config(app::resolve_config("configs/world/default.yaml"));
      wc.curation.enabled = curated;
      wc.val_fraction = kDemoValFraction, wc.test_fraction = kDemoTestFraction;
      world::DatasetOptions d;
      d.out = world, d.scenes = scenes, d.seed = o->seed, d.threads = threads;
      if (wc.curation.enabled) d.filter = eval::curation_filter(wc.curation);
      const auto st = world::generate_dataset(wc, d);
      curation = st.curation;
      if (wc.curation.enabled)
        log_info("demo: curation kept " + std::to_string(st.curation.kept) + " of " + std::to_string(st.curation.candidates) +
                 " candidate scenes");
    }
    lap("world");
    const auto source = data::open_scene_source("world:" + world);
    // 2. anchors
    {
      train::KMeansOptions k;
      k.k = num_anchors, k.seed = o->seed;  // the model's num_anchors (prix-tiny: 20)
      auto a = train::compute_anchors(train::load_trajectories(*source, "train"), k);
      train::save_anchors(anchors, a, {{"data", world}, {"split", "train"}, {"seed", std::to_string(o->seed)}});
    }
    lap("anchors");
    std::map<std::string, train::TrainRunResult> runs;
    // 3. training
    for (auto& t : trainings) {
      train::TrainRunOptions r;
      r.model_config = app::resolve_model_config(t.name);  // the model preset of the same name
      r.train_config = t.recipe;
      r.data = source->name();
      r.out_dir = out + "/runs/" + t.name;
      r.threads = t.threads;
      fs::remove_all(r.out_dir);  // a demo run starts clean (use `prix train --resume` to continue)
      runs[t.name] = train::run_training_local(r, t.procs);
      lap("train " + t.name);
    }
    // 4. plan the test split with both models, score every agent
    set_threads(threads);
    const auto tokens = source->tokens("test");
    // The four agents through the one Agent interface, as `prix eval --agent` builds them.
    eval::AgentOptions agent_opt;
    agent_opt.threads = threads;
    agent_opt.progress = false;
    std::map<std::string, eval::AgentPtr> agents_by_name = {
        {"prix-tiny", eval::parse_agent("checkpoint:" + runs["prix-tiny"].final_weights, agent_opt)},
        {"ego-status-mlp", eval::parse_agent("checkpoint:" + runs["ego-status-mlp"].final_weights, agent_opt)},
        {"constant-velocity", eval::parse_agent("constant-velocity")},
        {"expert", eval::parse_agent("expert")}};
    std::map<std::string, Trajs> planned;
    for (auto& name : {"prix-tiny", "ego-status-mlp"}) planned[name] = agents_by_name[name]->plan_split(source, "test");
    nlohmann::ordered_json summary;
    summary["agents"] = nlohmann::ordered_json::object();
    std::map<std::string, std::vector<eval::SceneResult>> scored;  // agent -> per-scene results
    std::map<std::string, eval::AgentFn> agent_fns;
    std::vector<report::SceneInfo> scene_info(tokens.size());
    eval::RunOptions ro;
    ro.threads = threads;
    ro.progress = false;
    for (std::string agent : {"prix-tiny", "ego-status-mlp", "constant-velocity", "expert"}) {
      const eval::AgentFn fn = planned.count(agent)
                                   ? eval::planned_function(std::make_shared<const Trajs>(planned[agent]), agent)
                                   : eval::scoring_function(agents_by_name[agent]);
      auto te = Clock::now();
      auto res = eval::score_scenes(tokens.size(), [&](size_t i) {
        auto s = source->load(tokens[i], false);
        scene_info[i] = {s.scenario, s.weather};
        return s;
      }, fn, ro);
      agent_fns[agent] = fn;
      eval::write_navsim_report(out + "/eval/" + agent, res, ro, {{"agent", agent}, {"data", world}, {"split", "test"}},
                                std::chrono::duration<double>(Clock::now() - te).count());
      summary["agents"][agent] = agent_summary(res);
      scored[agent] = std::move(res);
    }
    // Per scenario kind: where the cameras help (SceneResult::name is the scenario kind).
    std::map<std::string, std::map<std::string, std::vector<eval::SceneResult>>> by_kind;  // kind -> agent -> results
    for (auto& [agent, res] : scored)
      for (auto& r : res) by_kind[r.name][agent].push_back(r);
    for (auto& [kind, per_agent] : by_kind)
      for (auto& [agent, res] : per_agent) summary["by_kind"][kind][agent] = agent_summary(res);
    // The margins the benchmark is about, with their paired standard errors (how far a rerun on
    // another test split of the same size could move them).
    const std::vector<std::string> margin_baselines = {"ego-status-mlp", "constant-velocity"};
    for (const auto& other : margin_baselines) {
      const auto m = eval::paired_margin(scored["prix-tiny"], scored[other]);
      summary["margins"]["prix-tiny - " + other] = {{"PDMS", 100.0 * m.mean}, {"se", 100.0 * m.se}, {"scenes", m.scenes}};
    }
    lap("score");
    // 5. closed loop: the same agents, plus pdm-closed, drive the first test scenes for 15 s
    // (docs/closed-loop.md); their plans move the ego, the world answers, the cameras follow.
    nlohmann::ordered_json closed;
    {
      const auto wcfg = eval::world_config_of_dataset(world);
      const size_t n = std::min(tokens.size(), (size_t)(o->quick ? kQuickDriveScenes : kDemoDriveScenes));
      const std::vector<std::string> drive_tokens(tokens.begin(), tokens.begin() + (long)n);
      agents_by_name["pdm-closed"] = eval::parse_agent("pdm-closed");
      eval::DriveRunOptions dro;
      dro.threads = threads;
      dro.progress = false;
      std::vector<std::pair<std::string, std::vector<eval::RouteResult>>> driven;
      for (std::string a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "pdm-closed"}) {
        dro.routes_dir = out + "/drive/routes/" + a;
        fs::remove_all(dro.routes_dir);
        driven.push_back({a, eval::drive_split(wcfg, drive_tokens, *agents_by_name[a], dro)});
      }
      eval::write_drive_outputs(out + "/drive", driven, {source->name(), "test", dro.drive});
      std::vector<report::DrivenAgent> da;
      for (auto& [a, routes] : driven) da.push_back({a, agents_by_name[a].get(), &routes});
      report::report_drive_run(out + "/drive", wcfg, da, dro.drive, o->quick ? 1 : 2,
                               {{"data", source->name()}, {"split", "test"}, {"scenes", std::to_string(n)}}, "prix demo: closed loop");
      closed = closed_loop_summary(driven);
      summary["closed_loop"] = closed["agents"];  // keyed by the agent names of "agents"
      summary["closed_loop_margins"] = closed["margins"];
      summary["closed_loop_by_kind"] = closed["by_kind"];
      summary["closed_loop_scenes"] = n;
    }
    lap("closed loop");
    // 5. pictures: planned vs expert on camera + BEV for a few test scenes of different kinds
    make_dirs(out + "/pictures");
    std::vector<std::string> pictures;
    std::set<std::string> kinds;
    for (auto& tok : tokens) {
      if (pictures.size() >= 6) break;
      auto s = source->load(tok, true);
      if (kinds.count(s.scenario)) continue;
      kinds.insert(s.scenario);
      auto img = scene_picture(s, {{"expert", {eval::expert_trajectory(s), cv::Scalar(60, 200, 60)}},
                                   {"prix-tiny", {planned["prix-tiny"].at(tok), cv::Scalar(0, 220, 255)}},
                                   {"ego-status-mlp", {planned["ego-status-mlp"].at(tok), cv::Scalar(220, 80, 220)}}});
      const std::string p = "pictures/" + s.scenario + "_" + tok + ".png";
      viz::write_png(out + "/" + p, img);
      pictures.push_back(p);
    }
    lap("pictures");
    // 6. report
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    summary["wall_s"] = wall;
    summary["seed"] = o->seed;
    summary["threads"] = threads;
    summary["scenes"] = {{"total", scenes}, {"train", source->tokens("train").size()}, {"val", source->tokens("val").size()},
                         {"test", tokens.size()}};
    summary["quick"] = o->quick;
    if (curated)
      summary["curation"] = {{"rule", "constant velocity PDMS < 0.8 and expert PDMS >= 0.8 (NAVSIM's curation)"},
                             {"candidates", curation.candidates}, {"kept", curation.kept}};
    summary["metric"] = "PDMS, navsim-v1.1 rules, 0-100 scale, test split";
    for (auto& t : trainings) {
      const auto& r = runs[t.name];
      summary["training"][t.name] = {{"epochs", r.epochs},      {"steps", r.steps},   {"samples_per_s", r.samples_per_s},
                                     {"processes", t.procs}, {"wall_s", r.wall_s}, {"weights", r.final_weights}};
    }
    summary["timing_s"] = timing;
    summary["pictures"] = pictures;
    summary["report"] = "report.html";
    write_file_atomic(out + "/summary.json", summary.dump(2) + "\n");
    {
      report::ReportInput in;
      in.title = "prix demo";
      in.meta = {{"dataset", source->name() + (curated ? " (curated)" : "")}, {"split", "test"}, {"seed", std::to_string(o->seed)}};
      if (o->quick) in.meta.push_back({"run", "--quick (pipeline check, not the planner)"});
      for (std::string a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "expert"}) in.agents.push_back({a, &scored[a], agent_fns[a]});
      in.scenes = scene_info;
      in.load_scene = [&](size_t i) { return source->load(tokens[i], true); };
      for (auto& t : trainings)
        for (auto& c : report::training_charts(out + "/runs/" + t.name, t.name)) in.charts.push_back(std::move(c));
      report::ReportOptions rep_opt;
      rep_opt.seed = o->seed;
      auto st = report::write_html_report(out, in, rep_opt);
      for (auto& w : st.warnings) log_warn("demo: report: " + w);
    }
    std::string md = "# prix demo\n\nSynthetic world, " + std::to_string(scenes) + " scenes (seed " + std::to_string(o->seed) +
                     "), PDMS (NAVSIM v1.1 rules) on the " + std::to_string(tokens.size()) + "-scene test split, 0-100.\n\n" +
                     (curated ? "Curated as NAVSIM curates its splits: of " + std::to_string(curation.candidates) +
                                    " generated scenes, the " + std::to_string(curation.kept) +
                                    " that constant velocity fails (PDMS < 0.8) and the expert passes (PDMS >= 0.8) are kept.\n\n"
                              : std::string("Not curated (--no-curate): every generated scene.\n\n")) +
                     "| agent | PDMS | NC | DAC | DDC | TTC | EP | C |\n|---|---|---|---|---|---|---|---|\n";
    char buf[256];
    for (auto& [name, j] : summary["agents"].items()) {
      std::snprintf(buf, sizeof buf, "| %s | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f |\n", name.c_str(), j["PDMS"].get<double>(),
                    j["NC"].get<double>(), j["DAC"].get<double>(), j["DDC"].get<double>(), j["TTC"].get<double>(), j["EP"].get<double>(),
                    j["C"].get<double>());
      md += buf;
    }
    md += "\nprix-tiny's margin (mean of the per-scene differences ± its paired standard error):";
    for (size_t i = 0; i < margin_baselines.size(); ++i) {
      const auto& j = summary["margins"]["prix-tiny - " + margin_baselines[i]];
      std::snprintf(buf, sizeof buf, " over %s %+.1f ± %.1f PDMS%s", margin_baselines[i].c_str(), j["PDMS"].get<double>(),
                    j["se"].get<double>(), i + 1 < margin_baselines.size() ? ";" : ".\n");
      md += buf;
    }
    const std::vector<std::string> agents = {"prix-tiny", "ego-status-mlp", "constant-velocity", "expert"};
    md += "\n### PDMS per scenario kind\n\n| kind | scenes |";
    for (auto& a : agents) md += " " + a + " |";
    md += "\n|---|---|";
    for (size_t i = 0; i < agents.size(); ++i) md += "---|";
    md += "\n";
    for (auto& [kind, j] : summary["by_kind"].items()) {
      md += "| " + kind + " | " + std::to_string(j["prix-tiny"]["scenes"].get<int>()) + " |";
      for (auto& a : agents) {
        std::snprintf(buf, sizeof buf, " %.1f |", j[a]["PDMS"].get<double>());
        md += buf;
      }
      md += "\n";
    }
    md += closed_loop_markdown(closed);
    std::snprintf(buf, sizeof buf, "\nWall time %.0f s on %d threads.\n\n", wall, threads);
    md += buf;
    md += "## Training\n\n![prix-tiny losses](runs/prix-tiny/loss_curves.png)\n\n![ego-status MLP losses](runs/ego-status-mlp/loss_curves.png)\n\n";
    md += "## Planned (yellow: prix-tiny, magenta: ego-status MLP) vs expert (green)\n\n";
    for (auto& p : pictures) md += "![](" + p + ")\n\n";
    md += "Per-agent reports (scenes.csv with the reason of every zero, worst scenes): `eval/<agent>/`.\n";
    write_file_atomic(out + "/summary.md", md);
    std::printf("\n%s", md.substr(0, md.find("\n## Training")).c_str());
    std::printf("report: %s/report.html (summary.md, summary.json, pictures/, runs/, eval/; closed loop: drive/report.html)\n", out.c_str());
    return 0;
  });
});
}  // namespace
