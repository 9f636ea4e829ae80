#include <gtest/gtest.h>
#include <signal.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <set>
#include <thread>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/scene/scene_json.h"
#include "prix/world/dataset.h"

using namespace prix;
namespace fs = std::filesystem;

namespace {
std::string tmpdir(const std::string& name) {
  std::string d = (fs::temp_directory_path() / ("prix_test_" + name + "_" + std::to_string(::getpid()))).string();
  fs::remove_all(d);
  return d;
}
std::map<std::string, std::string> all_files(const std::string& dir) {
  std::map<std::string, std::string> m;
  for (auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = read_file(e.path().string());
  return m;
}
pid_t spawn(const std::vector<std::string>& args) {
  pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> av;
    for (auto& a : args) av.push_back(const_cast<char*>(a.c_str()));
    av.push_back(nullptr);
    int fd = ::open("/dev/null", 1);
    dup2(fd, 1), dup2(fd, 2);
    execv(av[0], av.data());
    _exit(127);
  }
  return pid;
}
int run(const std::vector<std::string>& args) {
  pid_t p = spawn(args);
  int st = 0;
  waitpid(p, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}
size_t count_done(const std::string& dir) {
  size_t n = 0;
  std::error_code ec;
  if (!fs::exists(dir + "/scenes", ec)) return 0;
  for (auto& e : fs::directory_iterator(dir + "/scenes", ec))
    if (fs::exists(e.path() / "scene.json", ec)) ++n;
  return n;
}
}  // namespace

TEST(Dataset, WriteReadRoundTripAndSplits) {
  const std::string d = tmpdir("rt");
  world::WorldConfig cfg;
  world::DatasetOptions o;
  o.out = d, o.scenes = 12, o.seed = 3, o.progress = false;
  auto st = world::generate_dataset(cfg, o);
  EXPECT_EQ(st.written, 12);
  std::set<std::string> seen;
  size_t total = 0;
  for (const char* sp : {"train", "val", "test"}) {
    for (auto& t : world::list_split(d, sp)) {
      EXPECT_TRUE(seen.insert(t).second) << "token in two splits: " << t;
      ++total;
    }
  }
  EXPECT_EQ(total, 12u);
  auto plan = world::plan_dataset(cfg, 12, 3);
  const auto& p = plan[5];
  scene::Scene loaded = world::load_scene(d, p.token, true);
  scene::Scene again = world::generate_scene(cfg, p.seed);
  ASSERT_EQ(loaded.cameras.size(), 3u);
  EXPECT_EQ(loaded.cameras[1].image_rgb.size(), 480u * 270u * 3u);
  // Everything but image paths / pixels (JPEG) round-trips exactly.
  for (auto& c : loaded.cameras) c.image_path = fs::path(c.image_path).filename().string();
  for (auto& c : again.cameras) c.image_path = c.name + ".jpg";
  EXPECT_EQ(scene::scene_to_json(loaded), scene::scene_to_json(again));
  // JPEG stays close to the rendered pixels.
  double err = 0;
  for (size_t i = 0; i < again.cameras[1].image_rgb.size(); ++i)
    err += std::abs((int)again.cameras[1].image_rgb[i] - (int)loaded.cameras[1].image_rgb[i]);
  EXPECT_LT(err / again.cameras[1].image_rgb.size(), 6.0);
  // A second run is a no-op; other settings in the same directory are refused.
  auto st2 = world::generate_dataset(cfg, o);
  EXPECT_EQ(st2.written, 0);
  EXPECT_EQ(st2.skipped, 12);
  o.seed = 4;
  EXPECT_THROW(world::generate_dataset(cfg, o), FileError);
  EXPECT_THROW(world::load_scene(d, "ffffffffffffffff"), FileError);
  EXPECT_THROW(world::list_split(d, "nope"), FileError);
  // Corrupt scene file -> clear error naming it.
  write_file_atomic(world::scene_dir(d, p.token) + "/scene.json", "{\"format_version\": 1}");
  try {
    world::load_scene(d, p.token);
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("scene.json"), std::string::npos);
  }
  fs::remove_all(d);
}

// Sharded generation gives the same bytes as one process.
TEST(Dataset, ShardsEqualSingleRun) {
  const std::string a = tmpdir("sa"), b = tmpdir("sb");
  world::WorldConfig cfg;
  world::DatasetOptions o;
  o.scenes = 9, o.seed = 11, o.progress = false;
  o.out = a;
  world::generate_dataset(cfg, o);
  o.out = b, o.shards = 2;
  o.shard = 1;
  world::generate_dataset(cfg, o);
  o.shard = 0, o.threads = 2;
  world::generate_dataset(cfg, o);
  EXPECT_EQ(all_files(a), all_files(b));
  fs::remove_all(a), fs::remove_all(b);
}

// Kill the `prix` binary in the middle of a run, rerun it, compare with an uninterrupted run.
TEST(Dataset, ResumeAfterKill) {
  const std::string bin = PRIX_BINARY;
  const std::string cfg = std::string(PRIX_SOURCE_DIR) + "/configs/world/default.yaml";
  const std::string a = tmpdir("ka"), b = tmpdir("kb");
  const int n = 60;
  auto args = [&](const std::string& out) {
    return std::vector<std::string>{bin, "world", "generate", "--config", cfg, "--scenes", std::to_string(n), "--seed", "5",
                                    "--out", out, "--no-progress"};
  };
  ASSERT_EQ(run(args(a)), 0);
  pid_t p = spawn(args(b));
  const auto t0 = std::chrono::steady_clock::now();
  while (count_done(b) < 8 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  kill(p, SIGKILL);
  int st = 0;
  waitpid(p, &st, 0);
  const size_t partial = count_done(b);
  EXPECT_LT(partial, (size_t)n) << "run finished before it could be killed";
  ASSERT_EQ(run(args(b)), 0);
  auto fa = all_files(a), fb = all_files(b);
  for (auto& [k, v] : fb) EXPECT_EQ(k.find(".tmp."), std::string::npos) << "stale temp file " << k;
  EXPECT_EQ(fa.size(), fb.size());
  EXPECT_TRUE(fa == fb);
  // Bad input: unknown config key -> one error line, exit 1.
  const std::string badcfg = a + "/bad.yaml";
  write_file_atomic(badcfg, "weather:\n  hail: 1\n");
  auto bad = args(tmpdir("kc"));
  bad[4] = badcfg;
  EXPECT_EQ(run(bad), 1);
  fs::remove_all(a), fs::remove_all(b);
}
