#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "prix/core/build_info.h"
#include "prix/core/error.h"
#include "prix/eval/agent.h"
#include "tensor_module.h"
#include "verb.h"

int main(int argc, char** argv) {
  using namespace prix::app;
  const bool tensors = needs_tensors(argc, argv);
  if (tensors) {
    // Two thread pools read their idle policy from the environment when they load:
    //  * libgomp (torch's intra-op pool): its default spin-wait makes every parallel region crawl
    //    when the cores are shared (data-loader threads, other processes): measured 10x slower
    //    training steps on 2 busy cores -> OMP_WAIT_POLICY=PASSIVE.
    //  * OpenBLAS (matrix products): idle workers spin on sched_yield for 2^28 cycles after every
    //    call; perf showed 45% of a prix-tiny training step there -> OPENBLAS_THREAD_TIMEOUT=4
    //    (sleep after 2^4 cycles). prix batch-1 p50 on 2 threads went 450 -> 330 ms.
    // libgomp comes with the tensor module (dlopen below, after setenv), but OpenCV already
    // brought OpenBLAS in with the executable, so re-exec once with whichever of them the user
    // has not chosen. The executable is light: the re-exec costs what its start costs (~0.1 s),
    // not LibTorch's ~1.5 s, and the torch-free verbs never pay it.
    bool reexec = false;
    if (!std::getenv("OMP_WAIT_POLICY")) reexec |= ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1) == 0;
    if (!std::getenv("OPENBLAS_THREAD_TIMEOUT")) reexec |= ::setenv("OPENBLAS_THREAD_TIMEOUT", "4", 1) == 0;
    if (reexec) ::execv("/proc/self/exe", argv);  // only returns on failure: carry on as we are
  }
  // `--agent checkpoint:W` in a light verb (eval, drive) loads the tensor module on first use.
  prix::eval::set_checkpoint_agent_factory([](const std::string& weights, const prix::eval::AgentOptions& opt) {
    return tensor_api().make_checkpoint_agent(weights, opt);
  });
  CLI::App app{"prix: the PRIX camera-only driving planner (C++/LibTorch)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("prix 0.1.0 (git ") + prix::build_git_revision() + ")");
  std::vector<VerbInfo> vs = verbs();  // the executable's own (torch-free) verbs
  try {
    if (tensors) {
      for (auto& v : tensor_api().verbs) vs.push_back(v);
    } else {
      // Listed by `prix --help`; never run without the module (needs_tensors sees them).
      for (auto& [name, help] : tensor_verb_table())
        vs.push_back({name, help, [](CLI::App&) { return std::function<int()>([] { return 1; }); }});
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "prix: error: %s\n", e.what());
    return 1;
  }
  std::sort(vs.begin(), vs.end(), [](const VerbInfo& a, const VerbInfo& b) { return a.name < b.name; });
  const std::string unknown = unknown_verb_message(argc, argv, vs);
  if (!unknown.empty()) {
    std::fprintf(stderr, "prix: error: %s\n", unknown.c_str());
    return 2;
  }
  std::vector<std::pair<CLI::App*, std::function<int()>>> runs;
  for (auto& v : vs) {
    CLI::App* sub = app.add_subcommand(v.name, v.help);
    runs.emplace_back(sub, v.setup(*sub));
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    for (auto& [sub, run] : runs)
      if (sub->parsed()) return run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "prix: error: %s\n", one_printable_line(e.what()).c_str());
    return 1;
  }
  return 0;
}
