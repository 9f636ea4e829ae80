// The closed-loop report: a page holding every route and the replays' data, and an animated GIF
// per replay with one frame per `stride` steps.
#include <gtest/gtest.h>

#include <filesystem>

#include "../common/scratch.h"
#include "prix/core/atomic_file.h"
#include "prix/eval/agent.h"
#include "prix/report/drive_report.h"

namespace {
using namespace prix;

// Frames in a GIF: its image separators (0x2C) right after a graphics control extension block.
int gif_frames(const std::string& b) {
  int n = 0;
  for (size_t i = 0; i + 8 < b.size(); ++i)
    if ((unsigned char)b[i] == 0x21 && (unsigned char)b[i + 1] == 0xF9 && (unsigned char)b[i + 2] == 4 &&
        (unsigned char)b[i + 7] == 0 && (unsigned char)b[i + 8] == 0x2C)
      ++n;
  return n;
}

TEST(DriveReport, PageAndAnimatedReplays) {
  world::WorldConfig cfg;
  eval::DriveOptions o;
  o.duration_s = 3;
  auto cv = eval::make_constant_velocity_agent();
  std::vector<eval::RouteResult> routes = {eval::drive_route(cfg, "0000000000000009", *cv, o),
                                           eval::drive_route(cfg, "000000000000000a", *cv, o)};
  const std::string dir = test_support::scratch_path("drive_report");
  std::filesystem::remove_all(dir);
  const auto st = report::report_drive_run(dir, cfg, {{"cv <script>", cv.get(), &routes}}, o, 1, {{"data", "test"}});
  ASSERT_EQ(st.videos.size(), 1u);
  const std::string gif = read_file(dir + "/" + st.videos[0]);
  EXPECT_EQ(gif.substr(0, 6), "GIF89a");
  EXPECT_EQ(gif_frames(gif), 16);  // steps 0..30 every 2nd
  const std::string html = read_file(dir + "/report.html");
  EXPECT_NE(html.find("0000000000000009"), std::string::npos);
  EXPECT_NE(html.find("000000000000000a"), std::string::npos);
  EXPECT_EQ(html.find("cv <script>"), std::string::npos);  // names are escaped in the page data
  EXPECT_NE(html.find("cv \\u003cscript\\u003e"), std::string::npos);
  // The replay's camera strips sit beside the page, one per replan (2 Hz over 3 s: 6).
  int jpgs = 0;
  for (auto& e : std::filesystem::directory_iterator(dir + "/replay")) jpgs += e.path().extension() == ".jpg";
  EXPECT_EQ(jpgs, 6);
  // The worst route is replayed: the lowest CLS, then DS.
  const auto w = report::worst_routes(routes, 1);
  ASSERT_EQ(w.size(), 1u);
  for (auto& r : routes) EXPECT_LE(routes[w[0]].cls(), r.cls());
  std::filesystem::remove_all(dir);
}

}  // namespace
