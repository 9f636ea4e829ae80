// Progress bar for long work: "label [#####.....] 42/100 12.3/s ETA 4s" redrawn in place on a
// terminal; on a pipe or file, plain lines at most every few seconds (and at the end).
#pragma once
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace prix {

class Progress {
 public:
  Progress(std::string label, int64_t total, bool enabled = true);
  ~Progress();
  void tick(int64_t n = 1, const std::string& extra = "");
  void set_extra(const std::string& extra);
  void done();

 private:
  void draw(bool final);
  std::string label_, extra_;
  int64_t total_, count_ = 0;
  bool enabled_, tty_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mu_;
};

}  // namespace prix
