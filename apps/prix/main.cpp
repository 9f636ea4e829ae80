#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstdio>
#include <exception>

#include <c10/util/Exception.h>

#include <string>

#include "prix/core/error.h"
#include "verb.h"

namespace prix::app {
std::vector<VerbInfo>& verbs() {
  static std::vector<VerbInfo> v;
  return v;
}
}  // namespace prix::app

int main(int argc, char** argv) {
  // libgomp reads OMP_WAIT_POLICY when it loads, before main(). Its default (spin) makes every
  // parallel region crawl when the cores are shared (data-loader threads, other processes):
  // measured 10x slower training steps on 2 busy cores. Re-exec once with the passive policy
  // unless the user chose one.
  if (!std::getenv("OMP_WAIT_POLICY")) {
    ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    ::execv("/proc/self/exe", argv);  // only returns on failure: then carry on as we are
  }
  using namespace prix::app;
  CLI::App app{"prix: the PRIX camera-only driving planner (C++/LibTorch)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "prix 0.1.0");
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
