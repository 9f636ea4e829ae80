#include "common.h"

#include <unistd.h>

#include <filesystem>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/runner.h"
#include "prix/infer/batch_predict.h"
#include "prix/model/weights.h"
#include "prix/train/run_folder.h"
#include "prix/viz/curves.h"

#include <thread>
#include "prix/torchutil/runtime.h"

namespace prix::app {

namespace fs = std::filesystem;

namespace {
// Where configs/ may be: the current directory, the repo of the binary (build/prix -> repo),
// the binary's folder, the source tree it was built from.
std::vector<fs::path> config_roots() {
  std::vector<fs::path> roots = {fs::current_path()};
  char buf[4096];
  ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n > 0) {
    buf[n] = 0;
    fs::path exe(buf);
    roots.push_back(exe.parent_path().parent_path());  // build/prix -> repo root
    roots.push_back(exe.parent_path());
  }
#ifdef PRIX_SOURCE_CONFIGS
  roots.push_back(fs::path(PRIX_SOURCE_CONFIGS).parent_path());
#endif
  return roots;
}
}  // namespace

std::string resolve_config(const std::string& rel) {
  for (auto& r : config_roots())
    if (fs::exists(r / rel)) return (r / rel).string();
  throw FileError(rel, "config not found (looked in the current directory and beside the prix binary)");
}

std::string resolve_model_config(const std::string& arg) {
  if (file_exists(arg)) return arg;
  for (auto& r : config_roots()) {
    for (auto cand : {r / "configs" / "model" / (arg + ".yaml"), r / "configs" / "model" / arg})
      if (fs::exists(cand)) return cand.string();
  }
  throw FileError(arg, "no such model config (give a YAML path or a preset name from configs/model/)");
}

model::DrivingModel make_model(const std::string& config_arg, const std::string& weights, model::ModelConfig* cfg_out) {
  auto cfg = model::load_model_config(resolve_model_config(config_arg));
  auto m = model::create_model(cfg);
  if (!weights.empty()) model::load_weights(weights, *m);
  m->eval();
  if (cfg_out) *cfg_out = cfg;
  return m;
}

int setup_threads(int threads) { return set_threads(threads); }

train::ValidationHook pdms_validation(int threads) {
  return [threads](model::DrivingModel& m, const data::SceneDataset& val, int) {
    infer::PredictOptions po;
    po.progress = false;
    auto plans = std::make_shared<const std::map<std::string, eval::Plan>>(infer::predict_dataset(m, val, po));
    eval::RunOptions ro;
    ro.threads = threads > 0 ? threads : (int)std::max(1u, std::thread::hardware_concurrency());
    ro.progress = false;
    ro.worst_pngs = 0;
    const auto& source = val.source();
    const auto& tokens = val.tokens();
    auto results = eval::score_scenes(tokens.size(), [&](size_t i) { return source.load(tokens[i], false); },
                                      eval::planned_function(plans, "validation"), ro);
    const auto sum = eval::summarize(results, ro.version);
    train::ValidationScore v;
    v.scenes = sum.valid;
    v.invalid = sum.invalid;
    v.pdms = sum.valid ? sum.score : 0.0;
    for (auto& k : eval::metric_names(ro.version))
      if (k != "DDC") v.sub[k] = sum.valid ? sum.metric(k) : 0.0;  // validation.csv's columns: NC, DAC, TTC, EP, C
    return v;
  };
}

void plot_run_curves(const std::string& run) {
  namespace rf = train::run_folder;
  const std::string csv = run + "/" + rf::kMetrics;
  if (!file_exists(csv)) return;
  auto series = viz::series_from_csv(csv, "step", {}, {"epoch", "lr", "samples_per_s"});
  viz::PlotStyle st;
  st.title = "training losses (" + run + ")";
  st.log_y = true;
  viz::plot_series(run + "/" + rf::kLossCurves, series, st);
  auto lr = viz::series_from_csv(csv, "step", {"lr"});
  viz::PlotStyle ls;
  ls.title = "learning rate";
  viz::plot_series(run + "/" + rf::kLrCurve, lr, ls);
}

}  // namespace prix::app
