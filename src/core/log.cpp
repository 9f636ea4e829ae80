#include "prix/core/log.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace prix {
namespace {
std::atomic<bool> g_quiet{false};
std::mutex g_mu;
}  // namespace
void set_quiet(bool q) { g_quiet = q; }
void log_info(const std::string& msg) {
  if (g_quiet) return;
  std::lock_guard<std::mutex> l(g_mu);
  std::fprintf(stderr, "[prix] %s\n", msg.c_str());
}
void log_warn(const std::string& msg) {
  std::lock_guard<std::mutex> l(g_mu);
  std::fprintf(stderr, "[prix] warning: %s\n", msg.c_str());
}
}  // namespace prix
