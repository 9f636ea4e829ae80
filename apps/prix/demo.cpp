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
#include "prix/core/run_lock.h"
#include "prix/data/builders.h"
#include "prix/data/source_spec.h"
#include "prix/eval/agent.h"
#include "prix/eval/curation.h"
#include "prix/eval/drive_runner.h"
#include "prix/eval/paired_margin.h"
#include "prix/eval/runner.h"
#include "prix/report/demo_summary.h"
#include "prix/report/drive_report.h"
#include "prix/report/report.h"
#include "prix/torchutil/runtime.h"
#include "prix/train/anchors.h"
#include "prix/train/local_ranks.h"
#include "prix/train/train_config.h"
#include "prix/train/trainer.h"
#include "prix/viz/scene_picture.h"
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
// Training for the closed loop (docs/closed-loop.md, "Training for the closed loop"): each
// training scene also gets, with probability 0.3, the same episode's frame 4 s later (slower,
// closer to the hazard, stopped behind it or waiting at the light: states the closed loop reaches
// and t = 0 scenes never show), and prix-tiny trains 15 epochs instead of its recipe's 18, so
// that its training costs about what it did (~1070 scenes x 15 epochs = 822 x 18 + 8%).
constexpr double kDemoLaterFrameS = 4.0, kDemoLaterFrameProbability = 0.3;
constexpr int kDemoTinyEpochs = 15;

struct Opts {
  std::string out;
  uint64_t seed = 0;
  int threads = 0, scenes = 0, epochs = 0, procs = 0;
  bool quick = false, no_curate = false;
};

using Trajs = std::map<std::string, std::vector<geom::Pose2>>;

// The open-loop agents (summary.json "agents", report.html, the per-kind table), and the
// baselines prix-tiny's margins are given over.
const char* const kOpenLoopAgents[] = {"prix-tiny", "ego-status-mlp", "constant-velocity", "expert"};
const std::vector<std::string> kMarginBaselines = {"ego-status-mlp", "constant-velocity"};
std::vector<std::string> open_loop_agents() { return {std::begin(kOpenLoopAgents), std::end(kOpenLoopAgents)}; }

// One demo run: its settings, then the stages in order (world -> anchors -> trainings ->
// open-loop scoring -> closed loop -> pictures -> report), each calling the library function
// the matching verb calls (world::generate_dataset as `prix world generate`, train::compute_anchors
// as `prix anchors`, train::run_training_local as `prix train`, eval::score_scenes as `prix eval`,
// eval::drive_split as `prix drive`), so the demo cannot drift from the verbs.
class DemoRun {
 public:
  explicit DemoRun(const Opts& o) : o_(o), t0_(Clock::now()), last_(t0_) {}

  int run() {
    check_and_plan();
    make_world();
    make_anchors();
    train_models();
    score_open_loop();
    drive_closed_loop();
    draw_pictures();
    write_outputs();
    return 0;
  }

 private:
  struct Training {
    std::string name, recipe;
    int procs, threads;
  };

  void lap(const std::string& what) {
    const double s = std::chrono::duration<double>(Clock::now() - last_).count();
    timing_[what] = s;
    last_ = Clock::now();
    log_info("demo: " + what + " done in " + std::to_string((int)s) + " s");
  }

  // The training recipe `rel` as the demo runs it (the global batch shared by `procs`
  // processes, the demo's anchors, seed and feature cache), written beside the run; the
  // recipe's own checks (e.g. the warm-up must be shorter than --epochs) run on the result.
  std::string recipe(const std::string& rel, const std::string& name, int epochs, int procs) {
    auto tc = train::TrainConfig::from_file(app::resolve_config(rel));
    if (tc.batch_size % procs != 0)
      throw Error("demo: --procs " + std::to_string(procs) + " does not divide " + rel + "'s batch_size " +
                  std::to_string(tc.batch_size));
    tc.batch_size /= procs;
    tc.anchors = anchors_;
    tc.seed = o_.seed;
    tc.data.feature_cache = out_ + "/cache";
    if (epochs > 0) tc.epochs = epochs;
    if (o_.quick) tc.val_every_epochs = 0, tc.schedule.type = "constant";
    const std::string p = out_ + "/" + name + ".train.yaml";
    tc = train::TrainConfig::from_string(tc.to_yaml(), rel + (epochs > 0 ? " with --epochs " + std::to_string(epochs) : ""));
    write_file_atomic(p, tc.to_yaml());
    return p;
  }

  // 0. settings, checked before any work (a bad --epochs or a world too small fails at once)
  void check_and_plan() {
    if (o_.epochs < 0) throw Error("demo: --epochs " + std::to_string(o_.epochs) + " must be positive (0 = the recipe's)");
    if (o_.scenes < 0) throw Error("demo: --scenes " + std::to_string(o_.scenes) + " must be positive (0 = the default)");
    threads_ = set_threads(o_.threads);
    scenes_ = o_.scenes > 0 ? o_.scenes : (o_.quick ? 120 : kDemoScenes);
    // The k-means anchors need num_anchors training trajectories: refuse a world too small for
    // them before generating it (the train split is ~ 1 - val - test of the scenes).
    num_anchors_ = model::load_model_config(app::resolve_model_config("prix-tiny")).num_anchors;
    const double train_share = (1.0 - kDemoValFraction - kDemoTestFraction) * 0.8;
    if ((int)std::floor(scenes_ * train_share) < num_anchors_)
      throw Error("demo: --scenes " + std::to_string(scenes_) + " gives about " + std::to_string((int)std::floor(scenes_ * train_share)) +
                  " training scenes, fewer than the " + std::to_string(num_anchors_) +
                  " anchors k-means needs (prix-tiny num_anchors); use --scenes " +
                  std::to_string((int)std::ceil(num_anchors_ / train_share)) + " or more");
    // prix-tiny's thin convolutions do not split across intra-op threads (2 threads trained at 21
    // samples/s, 1 at 19.5): two single-thread processes on the same global batch train at 35.
    if (o_.procs < 0 || o_.procs > threads_)
      throw Error("demo: --procs " + std::to_string(o_.procs) + " must be in [1, " + std::to_string(threads_) + "] (the threads)");
    procs_ = o_.procs > 0 ? o_.procs : (threads_ >= 2 ? 2 : 1);
    // --quick writes elsewhere by default: its world (another size) must not meet a full run's.
    out_ = fs::absolute(!o_.out.empty() ? o_.out : (o_.quick ? "runs/demo-quick" : "runs/demo")).string();
    make_dirs(out_);
    log_info("demo: " + std::to_string(scenes_) + " scenes, seed " + std::to_string(o_.seed) + ", " + std::to_string(threads_) +
             " threads (prix-tiny on " + std::to_string(procs_) + " process(es)), report in " + out_);
    anchors_ = out_ + "/anchors.safetensors";
    world_ = out_ + "/world";
    curated_ = !o_.no_curate;
    // How each model trains: prix-tiny on `procs` processes sharing the threads; the blind MLP on
    // one process and one thread (its matrices are too small to share: with two intra-op threads
    // its 40 epochs took 56 s, the pool's workers spin-waiting between ops, with one 10 s).
    trainings_ = {{"prix-tiny", recipe("configs/train/tiny.yaml", "prix-tiny", o_.quick ? 1 : o_.epochs > 0 ? o_.epochs : kDemoTinyEpochs, procs_), procs_,
                   std::max(1, threads_ / procs_)},
                  {"ego-status-mlp", recipe("configs/train/ego-mlp.yaml", "ego-status-mlp", o_.quick ? 2 : 0, 1), 1, 1}};
  }

  // 1. world (prix world generate --curate)
  void make_world() {
    auto wc = world::load_world_config(app::resolve_config("configs/world/default.yaml"));
    wc.curation.enabled = curated_;
    wc.val_fraction = kDemoValFraction, wc.test_fraction = kDemoTestFraction;
    wc.later_frames.enabled = true;
    wc.later_frames.offsets_s = {kDemoLaterFrameS};
    wc.later_frames.probability = kDemoLaterFrameProbability;
    world::DatasetOptions d;
    d.out = world_, d.scenes = scenes_, d.seed = o_.seed, d.threads = threads_;
    if (wc.curation.enabled) d.filter = eval::curation_filter(wc.curation);
    const auto st = world::generate_dataset(wc, d);
    curation_ = st.curation;
    if (wc.curation.enabled)
      log_info("demo: curation kept " + std::to_string(st.curation.kept) + " of " + std::to_string(st.curation.candidates) +
               " candidate scenes");
    lap("world");
    source_ = data::open_scene_source("world:" + world_);
  }

  // 2. anchors (prix anchors), k from the model's num_anchors
  void make_anchors() {
    train::KMeansOptions k;
    k.k = num_anchors_, k.seed = o_.seed;
    auto a = train::compute_anchors(train::load_trajectories(*source_, "train"), k);
    train::save_anchors(anchors_, a, {{"data", world_}, {"split", "train"}, {"seed", std::to_string(o_.seed)}});
    lap("anchors");
  }

  // 3. training (prix train)
  void train_models() {
    for (auto& t : trainings_) {
      train::TrainRunOptions r;
      r.model_config = app::resolve_model_config(t.name);  // the model preset of the same name
      r.train_config = t.recipe;
      r.data = source_->name();
      r.source = source_;
      r.out_dir = out_ + "/runs/" + t.name;
      r.threads = t.threads;
      r.validate = app::pdms_validation(t.threads);  // what `prix train` validates with
      fs::remove_all(r.out_dir);  // a demo run starts clean (use `prix train --resume` to continue)
      RunLock lock(r.out_dir);  // what `prix train` holds
      runs_[t.name] = train::run_training_local(r, t.procs);
      app::plot_run_curves(r.out_dir);
      lap("train " + t.name);
    }
  }

  // 4. open loop (prix eval): both models plan the test split, every agent is scored
  void score_open_loop() {
    set_threads(threads_);
    tokens_ = source_->tokens("test");
    // The agents through the one Agent interface, as `prix eval --agent` builds them.
    eval::AgentOptions agent_opt;
    agent_opt.threads = threads_;
    agent_opt.progress = false;
    agents_ = {{"prix-tiny", eval::parse_agent("checkpoint:" + runs_["prix-tiny"].final_weights, agent_opt)},
               {"ego-status-mlp", eval::parse_agent("checkpoint:" + runs_["ego-status-mlp"].final_weights, agent_opt)},
               {"constant-velocity", eval::parse_agent("constant-velocity")},
               {"expert", eval::parse_agent("expert")}};
    for (auto& name : {"prix-tiny", "ego-status-mlp"}) planned_[name] = agents_[name]->plan_split(source_, "test");
    scene_info_.assign(tokens_.size(), {});
    eval::RunOptions ro;
    ro.threads = threads_;
    ro.progress = false;
    for (std::string agent : kOpenLoopAgents) {
      const eval::AgentFn fn = planned_.count(agent)
                                   ? eval::planned_function(std::make_shared<const Trajs>(planned_[agent]), agent)
                                   : eval::scoring_function(agents_[agent]);
      auto te = Clock::now();
      auto res = eval::score_scenes(tokens_.size(), [&](size_t i) {
        auto s = source_->load(tokens_[i], false);
        scene_info_[i] = {s.scenario, s.weather};
        return s;
      }, fn, ro);
      agent_fns_[agent] = fn;
      eval::write_navsim_report(out_ + "/eval/" + agent, res, ro, {{"agent", agent}, {"data", world_}, {"split", "test"}},
                                std::chrono::duration<double>(Clock::now() - te).count());
      scored_[agent] = std::move(res);
    }
    // Per agent, per scenario kind (where the cameras help) and prix-tiny's paired margins.
    const auto ol = report::open_loop_summary(scored_, open_loop_agents(), "prix-tiny", kMarginBaselines);
    for (const char* k : {"agents", "by_kind", "margins"}) summary_[k] = ol[k];
    lap("score");
  }

  // 5. closed loop (prix drive): the same agents, plus pdm-closed, drive the first test scenes
  // for 15 s (docs/closed-loop.md); their plans move the ego, the world answers, the cameras follow.
  void drive_closed_loop() {
    const auto wcfg = eval::world_config_of_dataset(world_);
    const size_t n = std::min(tokens_.size(), (size_t)(o_.quick ? kQuickDriveScenes : kDemoDriveScenes));
    const std::vector<std::string> drive_tokens(tokens_.begin(), tokens_.begin() + (long)n);
    agents_["pdm-closed"] = eval::parse_agent("pdm-closed");
    eval::DriveRunOptions dro;
    dro.threads = threads_;
    dro.progress = false;
    std::vector<std::pair<std::string, std::vector<eval::RouteResult>>> driven;
    for (std::string a : {"prix-tiny", "ego-status-mlp", "constant-velocity", "pdm-closed"}) {
      dro.routes_dir = out_ + "/drive/routes/" + a;
      fs::remove_all(dro.routes_dir);
      driven.push_back({a, eval::drive_split(wcfg, drive_tokens, *agents_[a], dro)});
    }
    eval::write_drive_outputs(out_ + "/drive", driven, {source_->name(), "test", dro.drive});
    std::vector<report::DrivenAgent> da;
    for (auto& [a, routes] : driven) da.push_back({a, agents_[a].get(), &routes});
    report::report_drive_run(out_ + "/drive", wcfg, da, dro.drive, o_.quick ? 1 : 2,
                             {{"data", source_->name()}, {"split", "test"}, {"scenes", std::to_string(n)}}, "prix demo: closed loop");
    const auto cl = report::closed_loop_summary(driven, "prix-tiny");
    summary_["closed_loop"] = cl["agents"];  // keyed by the agent names of "agents"
    summary_["closed_loop_margins"] = cl["margins"];
    summary_["closed_loop_by_kind"] = cl["by_kind"];
    summary_["closed_loop_scenes"] = n;
    lap("closed loop");
  }

  // 6. pictures: planned vs expert on camera + BEV for a few test scenes of different kinds
  void draw_pictures() {
    make_dirs(out_ + "/pictures");
    std::set<std::string> kinds;
    for (auto& tok : tokens_) {
      if (pictures_.size() >= 6) break;
      auto s = source_->load(tok, true);
      if (kinds.count(s.scenario)) continue;
      kinds.insert(s.scenario);
      auto img = viz::scene_picture(s, {{eval::expert_trajectory(s), cv::Scalar(60, 200, 60), "expert", false},
                                        {planned_["prix-tiny"].at(tok), cv::Scalar(0, 220, 255), "prix-tiny", true},
                                        {planned_["ego-status-mlp"].at(tok), cv::Scalar(220, 80, 220), "ego-status-mlp", true}});
      const std::string p = "pictures/" + s.scenario + "_" + tok + ".png";
      viz::write_png(out_ + "/" + p, img);
      pictures_.push_back(p);
    }
    lap("pictures");
  }

  // 7. summary.json, report.html, summary.md
  void write_outputs() {
    const double wall = std::chrono::duration<double>(Clock::now() - t0_).count();
    auto& summary = summary_;
    summary["wall_s"] = wall;
    summary["seed"] = o_.seed;
    summary["threads"] = threads_;
    summary["scenes"] = {{"total", scenes_}, {"train", source_->tokens("train").size()}, {"val", source_->tokens("val").size()},
                         {"test", tokens_.size()}};
    summary["quick"] = o_.quick;
    if (curated_)
      summary["curation"] = {{"rule", "constant velocity PDMS < 0.8 and expert PDMS >= 0.8 (NAVSIM's curation)"},
                             {"candidates", curation_.candidates}, {"kept", curation_.kept}};
    summary["metric"] = "PDMS, navsim-v1.1 rules, 0-100 scale, test split";
    for (auto& t : trainings_) {
      const auto& r = runs_[t.name];
      summary["training"][t.name] = {{"epochs", r.epochs},      {"steps", r.steps},   {"samples_per_s", r.samples_per_s},
                                     {"processes", t.procs}, {"wall_s", r.wall_s}, {"weights", r.final_weights}};
    }
    summary["timing_s"] = timing_;
    summary["pictures"] = pictures_;
    summary["report"] = "report.html";
    write_file_atomic(out_ + "/summary.json", summary.dump(2) + "\n");
    write_html();
    const std::string md = report::demo_markdown(summary, open_loop_agents(), kMarginBaselines);
    write_file_atomic(out_ + "/summary.md", md);
    std::printf("\n%s", md.substr(0, md.find("\n## Training")).c_str());
    std::printf("report: %s/report.html (summary.md, summary.json, pictures/, runs/, eval/; closed loop: drive/report.html)\n", out_.c_str());
  }

  void write_html() {
    report::ReportInput in;
    in.title = "prix demo";
    in.meta = {{"dataset", source_->name() + (curated_ ? " (curated)" : "")}, {"split", "test"}, {"seed", std::to_string(o_.seed)}};
    if (o_.quick) in.meta.push_back({"run", "--quick (pipeline check, not the planner)"});
    for (std::string a : kOpenLoopAgents) in.agents.push_back({a, &scored_[a], agent_fns_[a]});
    in.scenes = scene_info_;
    in.load_scene = [&](size_t i) { return source_->load(tokens_[i], true); };
    for (auto& t : trainings_)
      for (auto& c : report::training_charts(out_ + "/runs/" + t.name, t.name)) in.charts.push_back(std::move(c));
    report::ReportOptions rep_opt;
    rep_opt.seed = o_.seed;
    auto st = report::write_html_report(out_, in, rep_opt);
    for (auto& w : st.warnings) log_warn("demo: report: " + w);
  }

  const Opts& o_;
  Clock::time_point t0_, last_;
  int threads_ = 0, scenes_ = 0, procs_ = 1, num_anchors_ = 20;
  bool curated_ = true;
  std::string out_, anchors_, world_;
  std::vector<Training> trainings_;
  world::CurationCounts curation_;
  scene::SceneSourcePtr source_;
  std::map<std::string, train::TrainRunResult> runs_;
  std::vector<std::string> tokens_, pictures_;
  std::map<std::string, eval::AgentPtr> agents_;
  std::map<std::string, Trajs> planned_;
  std::map<std::string, std::vector<eval::SceneResult>> scored_;  // agent -> per-scene results
  std::map<std::string, eval::AgentFn> agent_fns_;
  std::vector<report::SceneInfo> scene_info_;
  nlohmann::ordered_json timing_, summary_;
};

prix::app::Verb v("demo", prix::app::tensor_verb_help("demo"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--out", o->out, "report directory (default runs/demo, with --quick runs/demo-quick)");
  sub.add_option("--seed", o->seed, "seed of the world and of training")->capture_default_str();
  prix::app::add_threads_option(sub, o->threads, "threads (default: all cores)");
  sub.add_option("--scenes", o->scenes, "world size (default 1800: ~800 training, ~100 validation, ~900 test scenes; --quick 120)");
  sub.add_option("--epochs", o->epochs, "prix-tiny epochs (default 15: configs/train/tiny.yaml's recipe, whose 18 the demo lowers for its closed-loop training frames; --quick 1)");
  sub.add_option("--procs", o->procs,
                 "prix-tiny trains on this many data-parallel processes, the threads shared out and the recipe's batch "
                 "split over them (default: 2 when there are 2 threads or more, else 1)");
  sub.add_flag("--quick", o->quick, "smoke run of seconds (120-scene world, 1 epoch): checks the pipeline, not the planner");
  sub.add_flag("--no-curate", o->no_curate,
               "use every generated scene (default: NAVSIM's curation, only scenes constant velocity fails and the expert passes)");
  return std::function<int()>([o]() -> int { return DemoRun(*o).run(); });
});
}  // namespace
