// `prix eval --compare R1 R2`: two finished eval runs side by side, paired by scene token, with
// the mean per-scene difference of the score and of every sub-score and its paired standard
// error (paired_margin.h), from the runs' scenes.csv. Torch-free.
#pragma once
#include <string>
#include <vector>

#include "prix/eval/paired_margin.h"

namespace prix::eval {

struct ColumnComparison {
  std::string name;       // "PDMS", "NC", ...
  double mean_a = 0, mean_b = 0;  // over the paired scenes
  PairedMargin margin;    // a - b
};
struct RunComparison {
  std::string run_a, run_b, agent_a, agent_b;
  size_t scenes_a = 0, scenes_b = 0, paired = 0;  // valid scenes in each, and in both
  std::vector<ColumnComparison> columns;          // the score first, then the sub-scores both runs have
  std::vector<std::pair<std::string, double>> largest;  // tokens with the largest |score difference|, a - b
};

// Reads DIR/scenes.csv and DIR/summary.json of both runs; throws prix::Error naming the file
// when one is missing or malformed, or when the runs share no valid scene or no score column.
RunComparison compare_runs(const std::string& run_a, const std::string& run_b);
// compare.json / compare.md into `dir`.
void write_comparison(const std::string& dir, const RunComparison& c);
// The comparison as the terminal table `prix eval --compare` prints.
std::string comparison_table(const RunComparison& c);

// One CSV line split into fields (RFC 4180 quotes: "" inside quotes is one ").
std::vector<std::string> split_csv_line(const std::string& line);

}  // namespace prix::eval
