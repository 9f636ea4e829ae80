#include "prix/eval/paired_margin.h"

#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>

namespace prix::eval {

PairedMargin paired_margin(const std::vector<SceneResult>& a, const std::vector<SceneResult>& b) {
  std::unordered_map<std::string, double> score_b;
  for (const auto& r : b)
    if (r.valid) score_b[r.token] = r.row.score;
  std::vector<double> d;
  for (const auto& r : a) {
    if (!r.valid) continue;
    auto it = score_b.find(r.token);
    if (it != score_b.end()) d.push_back(r.row.score - it->second);
  }
  return paired_margin_of_differences(d);
}

PairedMargin paired_margin_of_differences(const std::vector<double>& d) {
  PairedMargin m;
  m.scenes = d.size();
  if (d.empty()) {
    m.mean = m.se = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  double sum = 0;
  for (double x : d) sum += x;
  m.mean = sum / d.size();
  if (d.size() < 2) {
    m.se = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  double ss = 0;
  for (double x : d) ss += (x - m.mean) * (x - m.mean);
  m.se = std::sqrt(ss / (d.size() - 1)) / std::sqrt(static_cast<double>(d.size()));
  return m;
}

}  // namespace prix::eval
