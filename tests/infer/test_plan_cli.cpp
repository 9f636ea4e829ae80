// `prix plan` end to end on images written by `prix world generate`, and its bad-input errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../common/run_command.h"
#include "../common/scratch.h"

namespace fs = std::filesystem;

namespace {
using CmdResult = prix::test_support::CommandResult;
CmdResult sh(const std::string& cmd) { return prix::test_support::run_command(cmd); }
class PlanCli : public ::testing::Test {
 protected:
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static void SetUpTestSuite() {
    // One folder per process: ctest runs each test of this suite as its own process, in parallel.
    dir_ = fs::path(prix::test_support::scratch_path("plan_cli"));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    const std::string bin = PRIX_BINARY;
    auto g = sh(bin + " world generate --no-progress --config " PRIX_SOURCE_DIR "/configs/world/default.yaml --scenes 3 --seed 5 --out " +
                (dir_ / "world").string());
    ASSERT_EQ(g.code, 0) << g.out;
    auto w = sh(bin + " weights init --model prix-tiny --seed 1 --out " + (dir_ / "w.safetensors").string());
    ASSERT_EQ(w.code, 0) << w.out;
    for (auto& e : fs::directory_iterator(dir_ / "world" / "scenes")) {
      scene_ = e.path();
      break;
    }
  }
  static std::string images() {
    return (scene_ / "cam_l0.jpg").string() + " " + (scene_ / "cam_f0.jpg").string() + " " + (scene_ / "cam_r0.jpg").string();
  }
  static CmdResult plan(const std::string& imgs, const std::string& status, const std::string& extra = "") {
    return sh(std::string(PRIX_BINARY) + " plan --threads 1 --checkpoint " + (dir_ / "w.safetensors").string() + " --images " + imgs +
              " --status \"" + status + "\" --out " + (dir_ / "traj.json").string() + " " + extra);
  }
  static fs::path dir_, scene_;
};
fs::path PlanCli::dir_, PlanCli::scene_;
}  // namespace

TEST_F(PlanCli, PlansOnWorldImagesAndWritesJsonAndPicture) {
  auto r = plan(images(), "1 8.0 0 0.2 0", "--picture " + (dir_ / "plan.png").string());
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir_ / "traj.json");
  auto j = nlohmann::json::parse(f);
  ASSERT_EQ(j["poses"].size(), 8u);
  EXPECT_DOUBLE_EQ(j["poses"][0]["t_s"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(j["poses"][7]["t_s"].get<double>(), 4.0);
  EXPECT_EQ(j["status"]["command"], 1);
  EXPECT_GT(fs::file_size(dir_ / "plan.png"), 1000u);
}

// --denoising-steps reaches the head: 2 is the default's plan to the digit, 4 plans differently,
// and the count is recorded; 0 is refused by the option check.
TEST_F(PlanCli, DenoisingStepsOptionChangesThePlan) {
  auto poses = [&](const std::string& extra) {
    auto r = plan(images(), "1 8.0 0 0.2 0", extra);
    EXPECT_EQ(r.code, 0) << r.out;
    std::ifstream f(dir_ / "traj.json");
    auto j = nlohmann::json::parse(f);
    return std::make_pair(j["poses"], j["denoising_steps"].get<int>());
  };
  const auto def = poses(""), two = poses("--denoising-steps 2"), four = poses("--denoising-steps 4");
  EXPECT_EQ(def.second, 2);
  EXPECT_EQ(def.first, two.first);
  EXPECT_EQ(four.second, 4);
  EXPECT_NE(def.first, four.first);
  EXPECT_NE(plan(images(), "1 8.0 0 0.2 0", "--denoising-steps 0").code, 0);
}

// Several --status values plan the same images as one batch: each entry of "plans" is the plan
// that status gets on its own (an untrained prix-tiny: the status still moves the plan), in the
// order given; --picture wants one status.
TEST_F(PlanCli, SeveralStatusesPlanAsOneBatchLikeOneByOne) {
  const std::vector<std::string> st = {"1 2.0 0 0 0", "0 9.5 0.1 -0.4 1.2", "2 6.0 0 0.3 -0.8"};
  std::vector<nlohmann::json> single;
  for (auto& s : st) {
    auto r = plan(images(), s);
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream f(dir_ / "traj.json");
    single.push_back(nlohmann::json::parse(f));
  }
  auto r = plan(images(), st[0] + "\" \"" + st[1] + "\" \"" + st[2]);
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir_ / "traj.json");
  auto j = nlohmann::json::parse(f);
  ASSERT_EQ(j["plans"].size(), 3u);
  EXPECT_FALSE(j.contains("poses"));
  for (size_t b = 0; b < st.size(); ++b) {
    const auto& got = j["plans"][b];
    EXPECT_EQ(got["status"], single[b]["status"]) << b;
    ASSERT_EQ(got["poses"].size(), 8u);
    for (size_t i = 0; i < 8; ++i)
      for (const char* k : {"x", "y", "heading"})
        EXPECT_NEAR(got["poses"][i][k].get<double>(), single[b]["poses"][i][k].get<double>(), 1e-4) << b << " " << i << " " << k;
  }
  EXPECT_NE(single[0]["poses"][7]["x"], single[1]["poses"][7]["x"]);
  auto pic = plan(images(), st[0] + "\" \"" + st[1], "--picture " + (dir_ / "two.png").string());
  EXPECT_NE(pic.code, 0);
  EXPECT_NE(pic.out.find("--picture draws one plan"), std::string::npos) << pic.out;
}

TEST_F(PlanCli, BadInputsGiveOneClearErrorLine) {
  auto one_line = [](const CmdResult& r) {
    EXPECT_NE(r.code, 0) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
    EXPECT_EQ(r.out.rfind("prix: error: ", 0), 0u) << r.out;
  };
  // missing image
  auto r = plan((dir_ / "nope.jpg").string() + " " + images().substr(images().find(' ') + 1), "1 8 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("nope.jpg: missing image"), std::string::npos) << r.out;
  // corrupt image
  { std::ofstream(dir_ / "corrupt.jpg") << "not a jpeg at all"; }
  r = plan((dir_ / "corrupt.jpg").string() + " " + images().substr(images().find(' ') + 1), "1 8 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("corrupt.jpg: unreadable image"), std::string::npos) << r.out;
  // a truncated JPEG (libjpeg only warns and pads it with grey): an error naming the file
  {
    const std::string first = images().substr(0, images().find(' '));
    std::ifstream in(first, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir_ / "cut.jpg", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  r = plan((dir_ / "cut.jpg").string() + " " + images().substr(images().find(' ') + 1), "1 8 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("cut.jpg: corrupt or truncated JPEG"), std::string::npos) << r.out;
  // wrong size for the rig (4:3)
  auto conv = sh("python3 -c \"import struct,zlib\nw,h=64,48\nraw=b''.join(b'\\x00'+b'\\x80'*w*3 for _ in range(h))\n"
                 "def c(t,d): return struct.pack('>I',len(d))+t+d+struct.pack('>I',zlib.crc32(t+d))\n"
                 "open('" + (dir_ / "small.png").string() + "','wb').write(b'\\x89PNG\\r\\n\\x1a\\n'+c(b'IHDR',struct.pack('>IIBBBBB',w,h,8,2,0,0,0))+c(b'IDAT',zlib.compress(raw))+c(b'IEND',b''))\"");
  ASSERT_EQ(conv.code, 0) << conv.out;
  r = plan((dir_ / "small.png").string() + " " + images().substr(images().find(' ') + 1), "1 8 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("16:9"), std::string::npos) << r.out;
  // NaN in the status, wrong count of numbers, bad command
  r = plan(images(), "1 nan 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("not finite"), std::string::npos) << r.out;
  r = plan(images(), "1 8 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("needs 5 numbers"), std::string::npos) << r.out;
  r = plan(images(), "7 8 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("cmd must be"), std::string::npos) << r.out;
  // beyond float32: the error names --status (was LibTorch's "cannot be converted to type float without overflow")
  r = plan(images(), "1 1e308 0 0 0");
  one_line(r);
  EXPECT_NE(r.out.find("prix: error: --status: value '1e308' is out of range"), std::string::npos) << r.out;
  // finite but absurd: never a plan of NaN with exit 0
  r = plan(images(), "1 1e30 0 0 0");
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("far outside any training data"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("not finite"), std::string::npos) << r.out;
}

// `prix plan --data SPEC --scene TOKEN`: the scene's three cameras and ego status, built as eval and
// training build them, give the same plan as passing those images and that status by hand; the
// status it reports is the scene's; bad combinations are one error line.
TEST_F(PlanCli, PlansASceneOfASource) {
  const std::string token = scene_.filename().string();
  const std::string out = (dir_ / "scene_traj.json").string();
  auto r = sh(std::string(PRIX_BINARY) + " plan --threads 1 --checkpoint " + (dir_ / "w.safetensors").string() + " --data world:" +
              (dir_ / "world").string() + " --scene " + token + " --out " + out + " --picture " + (dir_ / "scene_plan.png").string());
  ASSERT_EQ(r.code, 0) << r.out;
  nlohmann::json got, sc;
  {
    std::ifstream f(out);
    got = nlohmann::json::parse(f);
    std::ifstream g(scene_ / "scene.json");
    sc = nlohmann::json::parse(g);
  }
  EXPECT_EQ(got["scene"], token);
  EXPECT_EQ(got["data"], "world:" + (dir_ / "world").string());
  const auto& ego = sc["ego"][sc["current_index"].get<int>()];
  EXPECT_EQ(got["status"]["command"], sc["command"]);
  // status_feature is float32
  EXPECT_NEAR(got["status"]["vx"].get<double>(), ego["v"][0].get<double>(), 1e-5);
  EXPECT_NEAR(got["status"]["vy"].get<double>(), ego["v"][1].get<double>(), 1e-5);
  EXPECT_NEAR(got["status"]["ax"].get<double>(), ego["a"][0].get<double>(), 1e-5);
  EXPECT_NEAR(got["status"]["ay"].get<double>(), ego["a"][1].get<double>(), 1e-5);
  ASSERT_EQ(got["poses"].size(), 8u);
  EXPECT_GT(fs::file_size(dir_ / "scene_plan.png"), 1000u);
  // the same frame by hand: --images of the scene + --status with the values it reported
  char status[200];
  std::snprintf(status, sizeof status, "%d %.9g %.9g %.9g %.9g", got["status"]["command"].get<int>(), got["status"]["vx"].get<double>(),
                got["status"]["vy"].get<double>(), got["status"]["ax"].get<double>(), got["status"]["ay"].get<double>());
  r = plan(images(), status);
  ASSERT_EQ(r.code, 0) << r.out;
  nlohmann::json by_hand;
  {
    std::ifstream f(dir_ / "traj.json");
    by_hand = nlohmann::json::parse(f);
  }
  for (int i = 0; i < 8; ++i)
    for (const char* k : {"x", "y", "heading"})
      EXPECT_NEAR(got["poses"][i][k].get<double>(), by_hand["poses"][i][k].get<double>(), 1e-6) << i << " " << k;

  auto one_line = [](const CmdResult& c, const std::string& what) {
    EXPECT_NE(c.code, 0) << c.out;
    EXPECT_EQ(std::count(c.out.begin(), c.out.end(), '\n'), 1) << c.out;
    EXPECT_NE(c.out.find(what), std::string::npos) << c.out;
  };
  const std::string base = std::string(PRIX_BINARY) + " plan --threads 1 --checkpoint " + (dir_ / "w.safetensors").string() + " --out " +
                           (dir_ / "never.json").string();
  one_line(sh(base + " --data " + (dir_ / "world").string() + " --scene nope"), "has no scene 'nope'");
  one_line(sh(base + " --data " + (dir_ / "world").string()), "--data and --scene go together");
  one_line(sh(base + " --data " + (dir_ / "world").string() + " --scene " + token + " --status \"1 8 0 0 0\""),
           "either --images and --status, or --data and --scene");
  one_line(sh(base), "or --data SPEC and --scene TOKEN");
  one_line(sh(base + " --data " + (dir_ / "missing").string() + " --scene " + token), "missing");
  EXPECT_FALSE(fs::exists(dir_ / "never.json"));
}
