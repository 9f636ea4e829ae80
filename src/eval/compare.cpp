#include "prix/eval/compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix::eval {

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') out.back() += '"', ++i;
      else if (c == '"') quoted = false;
      else out.back() += c;
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.emplace_back();
    } else if (c != '\r') {
      out.back() += c;
    }
  }
  return out;
}

namespace {

struct Run {
  std::string agent;
  std::vector<std::string> header;
  std::map<std::string, std::vector<double>> rows;  // token -> values per header column (NaN if empty)
};

Run read_run(const std::string& dir) {
  Run r;
  const std::string sj = dir + "/summary.json", sc = dir + "/scenes.csv";
  try {
    const auto j = nlohmann::json::parse(read_file(sj));
    r.agent = j.value("agent", std::string("?"));
  } catch (const nlohmann::json::exception& e) {
    throw FileError(sj, std::string("invalid JSON: ") + e.what());
  }
  std::istringstream in(read_file(sc));
  std::string line;
  if (!std::getline(in, line)) throw FileError(sc, "empty (not a prix eval scenes.csv)");
  r.header = split_csv_line(line);
  auto col = [&](const std::string& n) { return std::find(r.header.begin(), r.header.end(), n) - r.header.begin(); };
  const size_t tok = col("token"), valid = col("valid");
  if (tok >= r.header.size() || valid >= r.header.size()) throw FileError(sc, "has no token / valid columns (not a prix eval scenes.csv)");
  int n = 1;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    const auto f = split_csv_line(line);
    if (f.size() != r.header.size())
      throw FileError(sc, "line " + std::to_string(n) + " has " + std::to_string(f.size()) + " fields, the header " +
                              std::to_string(r.header.size()));
    if (f[valid] != "1") continue;
    std::vector<double> v(f.size(), std::nan(""));
    for (size_t i = 0; i < f.size(); ++i) {
      char* end = nullptr;
      const double x = std::strtod(f[i].c_str(), &end);
      if (!f[i].empty() && end && *end == 0) v[i] = x;
    }
    if (!r.rows.emplace(f[tok], std::move(v)).second) throw FileError(sc, "token " + f[tok] + " appears twice");
  }
  return r;
}

}  // namespace

RunComparison compare_runs(const std::string& run_a, const std::string& run_b) {
  const Run a = read_run(run_a), b = read_run(run_b);
  RunComparison c;
  c.run_a = run_a, c.run_b = run_b, c.agent_a = a.agent, c.agent_b = b.agent;
  c.scenes_a = a.rows.size(), c.scenes_b = b.rows.size();
  std::vector<std::string> tokens;
  for (auto& [t, v] : a.rows)
    if (b.rows.count(t)) tokens.push_back(t);
  c.paired = tokens.size();
  if (tokens.empty()) throw Error("--compare: " + run_a + " and " + run_b + " share no valid scene (were they run on the same split?)");
  // The score column (PDMS or EPDMS) first, then the sub-scores both runs hold.
  std::vector<std::string> names;
  for (const char* s : {"EPDMS", "PDMS"})
    if (std::count(a.header.begin(), a.header.end(), s) && std::count(b.header.begin(), b.header.end(), s)) {
      names.push_back(s);
      break;
    }
  if (names.empty()) throw Error("--compare: " + run_a + " and " + run_b + " have no score column in common (PDMS or EPDMS)");
  for (const char* s : {"NC", "DAC", "DDC", "TLC", "EP", "TTC", "LK", "HC", "EC", "C"})
    if (std::count(a.header.begin(), a.header.end(), s) && std::count(b.header.begin(), b.header.end(), s)) names.push_back(s);
  for (auto& n : names) {
    const size_t ia = std::find(a.header.begin(), a.header.end(), n) - a.header.begin();
    const size_t ib = std::find(b.header.begin(), b.header.end(), n) - b.header.begin();
    std::vector<double> d;
    double sa = 0, sb = 0;
    for (auto& t : tokens) {
      const double x = a.rows.at(t)[ia], y = b.rows.at(t)[ib];
      if (std::isnan(x) || std::isnan(y)) continue;  // e.g. EC where a scene has no follow-up
      d.push_back(x - y), sa += x, sb += y;
    }
    if (d.empty()) continue;
    ColumnComparison cc;
    cc.name = n, cc.mean_a = sa / d.size(), cc.mean_b = sb / d.size();
    cc.margin = paired_margin_of_differences(d);
    c.columns.push_back(cc);
  }
  const std::string& score = names.front();
  const size_t ia = std::find(a.header.begin(), a.header.end(), score) - a.header.begin();
  const size_t ib = std::find(b.header.begin(), b.header.end(), score) - b.header.begin();
  for (auto& t : tokens) c.largest.push_back({t, a.rows.at(t)[ia] - b.rows.at(t)[ib]});
  std::stable_sort(c.largest.begin(), c.largest.end(), [](auto& x, auto& y) { return std::abs(x.second) > std::abs(y.second); });
  if (c.largest.size() > 10) c.largest.resize(10);
  return c;
}

std::string comparison_table(const RunComparison& c) {
  std::string s = "A: " + c.run_a + " (" + c.agent_a + ", " + std::to_string(c.scenes_a) + " valid scenes)\nB: " + c.run_b + " (" +
                  c.agent_b + ", " + std::to_string(c.scenes_b) + " valid scenes)\npaired scenes: " + std::to_string(c.paired) +
                  "\n\n| metric | A | B | A - B | ± SE |\n|---|---|---|---|---|\n";
  char buf[256];
  for (auto& cc : c.columns) {
    std::snprintf(buf, sizeof buf, "| %s | %.2f | %.2f | %+.2f | %.2f |\n", cc.name.c_str(), 100 * cc.mean_a, 100 * cc.mean_b,
                  100 * cc.margin.mean, 100 * cc.margin.se);
    s += buf;
  }
  s += "\nlargest per-scene differences (A - B, " + c.columns.front().name + " x 100):";
  for (auto& [t, d] : c.largest) {
    std::snprintf(buf, sizeof buf, " %s %+.1f;", t.c_str(), 100 * d);
    s += buf;
  }
  return s + "\n";
}

void write_comparison(const std::string& dir, const RunComparison& c) {
  make_dirs(dir);
  nlohmann::ordered_json j;
  j["a"] = {{"run", c.run_a}, {"agent", c.agent_a}, {"valid_scenes", c.scenes_a}};
  j["b"] = {{"run", c.run_b}, {"agent", c.agent_b}, {"valid_scenes", c.scenes_b}};
  j["paired_scenes"] = c.paired;
  j["scale"] = "0-1 (as scenes.csv); differences are A - B with their paired standard errors";
  for (auto& cc : c.columns)
    j["metrics"][cc.name] = {{"a", cc.mean_a}, {"b", cc.mean_b}, {"difference", cc.margin.mean}, {"se", cc.margin.se}};
  for (auto& [t, d] : c.largest) j["largest_differences"].push_back({{"token", t}, {"difference", d}});
  write_file_atomic(dir + "/compare.json", j.dump(1) + "\n");
  write_file_atomic(dir + "/compare.md", "# prix eval --compare\n\n" + comparison_table(c));
}

}  // namespace prix::eval
