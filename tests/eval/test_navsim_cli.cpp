// What a NAVSIM user runs, end to end on the NAVSIM-format fixture: `prix eval --data navsim:...`
// with the expert and constant velocity, `prix convert navsim` (the converted folder scores the
// same), `prix train` a few steps of prix-tiny, and clear errors for bad specs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "../common/navsim_fixture.h"
#include "../common/run_command.h"
#include "prix/core/atomic_file.h"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using prix::test_support::navsim_fixture_dir;
using prix::test_support::run_command;

std::string prix() { return PRIX_BINARY; }
std::string work(const std::string& name) {
  const std::string d = std::string(PRIX_BUILD_DIR) + "/test-navsim-cli/" + name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
std::string source(const std::string& filter) {
  const std::string f = navsim_fixture_dir();
  return "navsim:" + f + ",split=mini,filter=" + f + "/filters/" + filter + ".yaml";
}
const json& expected() {
  static const json j = json::parse(prix::read_file(navsim_fixture_dir() + "/expected.json"));
  return j;
}

// token -> the scenes.csv row after the token column
std::map<std::string, std::string> rows(const std::string& csv_path) {
  std::ifstream in(csv_path);
  std::string line;
  std::getline(in, line);
  std::map<std::string, std::string> out;
  while (std::getline(in, line)) {
    const size_t c = line.find(',');
    std::string tok = line.substr(0, c);
    if (tok.size() >= 2 && tok.front() == '"') tok = tok.substr(1, tok.size() - 2);
    out[tok] = line.substr(c + 1);
  }
  return out;
}

TEST(NavsimCli, EvalExpertAndConstantVelocity) {
  const std::string out = work("eval");
  std::vector<std::string> want;
  for (auto& t : expected()["filters"]["all_interval1"]) want.push_back(t.get<std::string>());
  for (const std::string agent : {"expert", "constant-velocity"}) {
    const std::string dir = out + "/" + agent;
    auto r = run_command(prix() + " eval --data '" + source("all_interval1") + "' --split all_interval1 --agent " + agent +
                         " --out " + dir + " --no-progress --report-images 1 --report-sample 0 --worst 1");
    ASSERT_EQ(r.code, 0) << r.out;
    const json s = json::parse(prix::read_file(dir + "/summary.json"));
    EXPECT_EQ(s["valid_scenes"].get<int>(), static_cast<int>(want.size()));
    EXPECT_EQ(s["invalid_scenes"].get<int>(), 0);
    auto rs = rows(dir + "/scenes.csv");
    ASSERT_EQ(rs.size(), want.size());
    for (auto& t : want) EXPECT_TRUE(rs.count(t)) << t;
    // The logged expert on a map it follows: no collision, always on the drivable area.
    if (agent == "expert") {
      EXPECT_DOUBLE_EQ(s["metrics"]["NC"].get<double>(), 1.0) << s.dump();
      EXPECT_DOUBLE_EQ(s["metrics"]["DAC"].get<double>(), 1.0) << s.dump();
      EXPECT_GT(s["PDMS"].get<double>(), 0.85);
    }
    EXPECT_TRUE(fs::exists(dir + "/report.html"));
  }
}

// EPDMS v2.2 over a log split: EC pairs each scene with the scene of the same log 0.5 s earlier
// (frame_interval 1), so exactly the first scene of each log has no EC (n/a, empty cell).
TEST(NavsimCli, EpdmsPairsConsecutiveTokensForEc) {
  const std::string dir = work("epdms");
  auto r = run_command(prix() + " eval --data '" + source("all_interval1") + "' --split all_interval1 --agent constant-velocity" +
                       " --metric epdms --out " + dir + " --no-progress --no-report --worst 0");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream in(dir + "/scenes.csv");
  std::string header, line;
  std::getline(in, header);
  std::vector<std::string> cols;
  {
    std::stringstream ss(header);
    std::string c;
    while (std::getline(ss, c, ',')) cols.push_back(c);
  }
  const size_t ec = std::find(cols.begin(), cols.end(), "EC") - cols.begin();
  ASSERT_LT(ec, cols.size()) << header;
  std::set<std::string> first_of_log;
  // all_interval1 lists log A's 27 scenes (current frames 3-29), then log B's (frames 5-29).
  for (int first : {0, 27}) first_of_log.insert(expected()["filters"]["all_interval1"][first].get<std::string>());
  int na = 0, scored = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) f.push_back(c);
    std::string tok = f[0].substr(1, f[0].size() - 2);
    const bool empty = f.at(ec).empty();
    EXPECT_EQ(empty, first_of_log.count(tok) == 1) << tok << ": " << line;
    (empty ? na : scored)++;
  }
  EXPECT_EQ(na, 2);
  EXPECT_EQ(scored, 50);
}

TEST(NavsimCli, ConvertedFolderScoresTheSame) {
  const std::string out = work("convert");
  const std::string f = navsim_fixture_dir();
  auto r = run_command(prix() + " convert navsim --logs " + f + "/navsim_logs/mini --blobs " + f + "/sensor_blobs/mini --maps " +
                       f + "/maps --filter " + f + "/filters/navmini_fixture.yaml --out " + out + "/ds --no-progress");
  ASSERT_EQ(r.code, 0) << r.out;
  std::string split = prix::read_file(out + "/ds/splits/navmini_fixture.txt");
  std::string want;
  for (auto& t : expected()["filters"]["navmini_fixture"]) want += t.get<std::string>() + "\n";
  EXPECT_EQ(split, want);
  const json m = json::parse(prix::read_file(out + "/ds/manifest.json"));
  EXPECT_EQ(m["source"]["kind"], "navsim");
  EXPECT_EQ(m["scenes"].get<int>(), 4);
  for (const std::string& data : std::vector<std::string>{source("navmini_fixture"), "world:" + out + "/ds"}) {
    const std::string dir = out + "/" + (data.rfind("navsim:", 0) == 0 ? "direct" : "converted");
    r = run_command(prix() + " eval --data '" + data + "' --split navmini_fixture --agent constant-velocity --out " + dir +
                    " --no-progress --no-report --worst 0");
    ASSERT_EQ(r.code, 0) << r.out;
  }
  EXPECT_EQ(rows(out + "/direct/scenes.csv"), rows(out + "/converted/scenes.csv"));
  // Images are referenced, not copied: the converted scene still plans from the blobs.
  EXPECT_FALSE(fs::exists(out + "/ds/scenes/" + expected()["filters"]["navmini_fixture"][0].get<std::string>() + "/cam_f0.jpg"));
}

TEST(NavsimCli, TrainsPrixTinyAFewSteps) {
  const std::string out = work("train");
  auto r = run_command(prix() + " train --model prix-tiny --train " + std::string(PRIX_SOURCE_DIR) +
                       "/configs/train/tiny.yaml --data '" + source("navmini_fixture") +
                       "' --train-split navmini_fixture --val-split navmini_fixture --epochs 2 --out " + out + "/run");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(out + "/run/checkpoints/final.safetensors")) << r.out;
  EXPECT_NE(r.out.find("validation PDMS"), std::string::npos) << r.out;
  // ... and plans one of its scenes straight from the logs and the 1920x1080 blobs.
  const std::string token = expected()["filters"]["navmini_fixture"][2].get<std::string>();
  r = run_command(prix() + " plan --checkpoint " + out + "/run/checkpoints/final.safetensors --data '" +
                  source("navmini_fixture") + "' --scene " + token + " --out " + out + "/plan.json");
  ASSERT_EQ(r.code, 0) << r.out;
  const json plan = json::parse(prix::read_file(out + "/plan.json"));
  EXPECT_EQ(plan["scene"].get<std::string>(), token) << plan.dump();
  const std::string dump = plan.dump();
  EXPECT_EQ(dump.find("null"), std::string::npos) << dump;  // finite poses
  EXPECT_NE(dump.find("poses"), std::string::npos) << dump;
}

TEST(NavsimCli, BadSpecsAreOneClearError) {
  const std::string out = work("bad");
  struct Case {
    std::string data, says;
  } cases[] = {
      {"navsim:" + navsim_fixture_dir() + ",split=trainval", "/navsim_logs/trainval"},
      {"navsim:" + navsim_fixture_dir() + ",split=mini,filter=/nonexistent/navtest.yaml", "/nonexistent/navtest.yaml"},
      {source("unroutable"), expected()["unroutable"].get<std::string>()},
      {"navsim:" + navsim_fixture_dir() + ",split=mini,maps=/nonexistent/maps", "/nonexistent/maps"},
  };
  for (auto& c : cases) {
    auto r = run_command(prix() + " eval --data '" + c.data + "' --split x --agent expert --out " + out + "/o --no-progress");
    EXPECT_NE(r.code, 0) << c.data;
    EXPECT_NE(r.out.find(c.says), std::string::npos) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;  // one line
  }
}

}  // namespace
