// `prix show --data SPEC --scene T --out PICTURE` on a world dataset (token, index, the `prix world
// show` alias drawing the same picture) and on the nuScenes fixture (six-view panorama); bad input
// is one error line and writes nothing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "../common/run_command.h"
#include "prix/core/atomic_file.h"

namespace fs = std::filesystem;
using prix::test_support::run_command;

TEST(ShowCli, DrawsAWorldSceneAndANuscenesScene) {
  if (!fs::exists(PRIX_BINARY)) GTEST_SKIP() << "prix binary not built";
  const fs::path dir = fs::temp_directory_path() / ("prix_show_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string bin = PRIX_BINARY, w = (dir / "w").string();
  auto g = run_command(bin + " world generate --no-progress --config " PRIX_SOURCE_DIR "/configs/world/default.yaml --scenes 3 --seed 5 --out " + w);
  ASSERT_EQ(g.code, 0) << g.out;
  std::vector<std::string> tokens;
  for (auto& e : fs::directory_iterator(w + "/scenes")) tokens.push_back(e.path().filename().string());
  std::sort(tokens.begin(), tokens.end());
  ASSERT_EQ(tokens.size(), 3u);

  const std::string a = (dir / "a.png").string(), b = (dir / "b.png").string(), c = (dir / "c.png").string();
  auto r = run_command(bin + " show --data world:" + w + " --scene " + tokens[1] + " --out " + a);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find(tokens[1]), std::string::npos) << r.out;
  r = run_command(bin + " show --data " + w + " --scene 1 --out " + b);  // index into the sorted tokens
  ASSERT_EQ(r.code, 0) << r.out;
  r = run_command(bin + " world show " + w + " --scene " + tokens[1] + " --out " + c);  // the old verb
  ASSERT_EQ(r.code, 0) << r.out;
  const cv::Mat pa = cv::imread(a), pb = cv::imread(b), pc = cv::imread(c);
  ASSERT_FALSE(pa.empty());
  EXPECT_EQ(pa.cols, 1024);
  EXPECT_EQ(pa.rows, 256 + 576);  // stitched cameras above the BEV
  EXPECT_EQ(cv::norm(pa, pb, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(pa, pc, cv::NORM_INF), 0);
  cv::Mat cams = pa(cv::Rect(0, 0, 1024, 256));
  cv::Scalar mean, sd;
  cv::meanStdDev(cams, mean, sd);
  EXPECT_GT(sd[0] + sd[1] + sd[2], 10.0);  // camera pixels, not a blank band

  // nuScenes: six views in one band (1536 x 144 scaled to 1024 x 96) above the BEV
  const std::string n = (dir / "n.jpg").string();
  r = run_command(bin + " show --data nuscenes:" PRIX_FIXTURES_DIR "/nuscenes-mini,version=v1.0-mini --scene 0 --out " + n);
  ASSERT_EQ(r.code, 0) << r.out;
  const cv::Mat pn = cv::imread(n);
  ASSERT_FALSE(pn.empty());
  EXPECT_EQ(pn.cols, 1024);
  EXPECT_EQ(pn.rows, 96 + 576);

  auto one_line = [](const prix::test_support::CommandResult& res, const std::string& what) {
    EXPECT_NE(res.code, 0) << res.out;
    EXPECT_EQ(std::count(res.out.begin(), res.out.end(), '\n'), 1) << res.out;
    EXPECT_EQ(res.out.rfind("prix: error: ", 0), 0u) << res.out;
    EXPECT_NE(res.out.find(what), std::string::npos) << res.out;
  };
  const std::string x = (dir / "x.png").string();
  one_line(run_command(bin + " show --data " + w + " --scene nope --out " + x), "has no scene 'nope'");
  one_line(run_command(bin + " show --data " + w + " --scene 7 --out " + x), "scene index 7 out of range");
  one_line(run_command(bin + " show --data " + w + " --scene 0 --out " + (dir / "x.gif").string()), "must end in .png, .jpg or .jpeg");
  one_line(run_command(bin + " show --data " + (dir / "nothing").string() + " --scene 0 --out " + x), "nothing");
  one_line(run_command(bin + " world show " + w + " --scene nope --out " + x), "world show: world:");
  EXPECT_FALSE(fs::exists(x));
}
