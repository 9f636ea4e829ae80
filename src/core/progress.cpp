#include "prix/core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace prix {

Progress::Progress(std::string label, int64_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), tty_(::isatty(2)) {
  start_ = last_draw_ = std::chrono::steady_clock::now();
}
Progress::~Progress() { done(); }

void Progress::set_extra(const std::string& extra) {
  std::lock_guard<std::mutex> l(mu_);
  extra_ = extra;
}

void Progress::tick(int64_t n, const std::string& extra) {
  std::lock_guard<std::mutex> l(mu_);
  count_ += n;
  if (!extra.empty()) extra_ = extra;
  auto now = std::chrono::steady_clock::now();
  double since = std::chrono::duration<double>(now - last_draw_).count();
  if ((tty_ && since > 0.1) || (!tty_ && since > 5.0) || count_ == total_) {
    last_draw_ = now;
    draw(false);
  }
}

void Progress::done() {
  std::lock_guard<std::mutex> l(mu_);
  if (finished_) return;
  finished_ = true;
  draw(true);
}

void Progress::draw(bool final) {
  if (!enabled_) return;
  double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  double rate = el > 0 ? count_ / el : 0.0;
  double eta = (rate > 0 && total_ > 0) ? (total_ - count_) / rate : 0.0;
  char buf[512];
  std::string bar;
  if (total_ > 0) {
    int w = 24, filled = (int)(w * std::min<double>(1.0, (double)count_ / total_));
    bar = "[" + std::string(filled, '#') + std::string(w - filled, '.') + "] ";
  }
  std::snprintf(buf, sizeof buf, "%s %s%lld/%lld %.1f/s %s %.0fs %s", label_.c_str(), bar.c_str(),
                (long long)count_, (long long)total_, rate, final ? "in" : "ETA", final ? el : eta, extra_.c_str());
  if (tty_) std::fprintf(stderr, "\r\033[K%s%s", buf, final ? "\n" : "");
  else std::fprintf(stderr, "%s\n", buf);
  std::fflush(stderr);
}

}  // namespace prix
