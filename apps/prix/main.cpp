#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstdio>
#include <exception>

#include <c10/util/Exception.h>

#include <string>

#include "prix/core/build_info.h"
#include "prix/core/error.h"
#include "prix/torchutil/runtime.h"
#include "verb.h"

namespace prix::app {
std::vector<VerbInfo>& verbs() {
  static std::vector<VerbInfo> v;
  return v;
}
CLI::Validator threads_range() {
  const long cores = std::max(1L, ::sysconf(_SC_NPROCESSORS_ONLN));
  return CLI::Validator(
      [cores](std::string& s) -> std::string {
        long n = 0;
        try {
          size_t used = 0;
          n = std::stol(s, &used);
          if (used != s.size()) return "--threads: '" + s + "' is not a whole number";
        } catch (const std::exception&) {
          return "--threads: '" + s + "' is not a whole number";
        }
        if (n < 0 || n > 4 * cores)
          return "--threads " + s + " is outside 0 ... " + std::to_string(4 * cores) + " (0 = default, at most 4 x the " +
                 std::to_string(cores) + " cores)";
        return "";
      },
      "0.." + std::to_string(4 * cores));
}
}  // namespace prix::app

int main(int argc, char** argv) {
  // Two thread pools read their idle policy from the environment when they load, before main():
  //  * libgomp (torch's intra-op pool): its default spin-wait makes every parallel region crawl
  //    when the cores are shared (data-loader threads, other processes): measured 10x slower
  //    training steps on 2 busy cores -> OMP_WAIT_POLICY=PASSIVE.
  //  * OpenBLAS (matrix products): idle workers spin on sched_yield for 2^28 cycles after every
  //    call; perf showed 45% of a prix-tiny training step there -> OPENBLAS_THREAD_TIMEOUT=4
  //    (sleep after 2^4 cycles). prix batch-1 p50 on 2 threads went 450 -> 330 ms.
  // Re-exec once with whichever of them the user has not chosen.
  bool reexec = false;
  if (!std::getenv("OMP_WAIT_POLICY")) reexec |= ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1) == 0;
  if (!std::getenv("OPENBLAS_THREAD_TIMEOUT"))
    reexec |= ::setenv("OPENBLAS_THREAD_TIMEOUT", "4", 1) == 0;
  if (reexec) ::execv("/proc/self/exe", argv);  // only returns on failure: carry on as we are
  prix::tune_allocator();
  using namespace prix::app;
  CLI::App app{"prix: the PRIX camera-only driving planner (C++/LibTorch)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("prix 0.1.0 (git ") + prix::build_git_revision() + ")");
  auto& vs = verbs();
  std::sort(vs.begin(), vs.end(), [](const VerbInfo& a, const VerbInfo& b) { return a.name < b.name; });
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
  } catch (const c10::Error& e) {
    // LibTorch appends a C++ backtrace; the user gets the message alone, on one line.
    std::string msg = e.what_without_backtrace();
    for (auto& ch : msg)
      if (ch == '\n') ch = ' ';
    std::fprintf(stderr, "prix: error: %s\n", msg.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "prix: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
