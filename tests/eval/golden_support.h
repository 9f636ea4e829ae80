// Shared by the NAVSIM golden-case tests: the copied golden folders under tests/fixtures/golden
// (shared/golden/navsim-v1.1 and navsim-v2.2), their expected.jsonl and their case files.
#pragma once
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace golden {

inline std::string dir_of(const char* version) { return std::string(PRIX_FIXTURES_DIR) + "/golden/" + version; }

// expected.jsonl, keyed by each line's "case".
inline std::map<std::string, nlohmann::json> load_expected(const std::string& dir) {
  std::map<std::string, nlohmann::json> out;
  std::ifstream f(dir + "/expected.jsonl");
  std::string line;
  while (std::getline(f, line))
    if (!line.empty()) {
      nlohmann::json j = nlohmann::json::parse(line);
      out[j["case"].get<std::string>()] = j;
    }
  return out;
}

// The .json case files, sorted. Called while tests are registered: a missing folder must not
// abort the whole binary (each suite's CasesArePresent fails instead).
inline std::vector<std::string> case_files(const std::string& dir) {
  std::vector<std::string> v;
  std::error_code ec;
  for (auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".json") v.push_back(e.path().string());
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace golden
