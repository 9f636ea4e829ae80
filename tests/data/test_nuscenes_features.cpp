// The nuScenes camera layout of the feature builder (data/features.h, preset prix-nusc): six
// views, SparseDrive's resize + bottom crop each, clockwise panorama. Hand-made images: every
// camera has its own colour, top half and bottom half differ, so the order and the crop are
// visible in the output.
#include <gtest/gtest.h>

#include "prix/core/error.h"
#include "prix/data/features.h"

using namespace prix;

namespace {
const char* kNames[6] = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"};

scene::Scene six_cameras() {
  scene::Scene s;
  s.token = "nusc";
  for (int c = 0; c < 6; ++c) {
    scene::Camera cam;
    cam.name = kNames[c];
    cam.width = 1600, cam.height = 900;
    cam.image_rgb.resize(1600 * 900 * 3);
    for (int y = 0; y < 900; ++y)
      for (int x = 0; x < 1600; ++x) {
        uint8_t* p = &cam.image_rgb[((size_t)y * 1600 + x) * 3];
        p[0] = (uint8_t)(20 + 30 * c);  // the camera
        p[1] = y < 450 ? 10 : 200;      // top / bottom half
        p[2] = 7;
      }
    s.cameras.push_back(std::move(cam));
  }
  return s;
}
}  // namespace

TEST(NuscenesFeatures, SixViewPanorama) {
  const scene::Scene s = six_cameras();
  const int W = 4224, H = 256;  // prix-nusc: 6 x 704 x 256
  auto img = data::stitched_camera(s, W, H);
  ASSERT_EQ(img.size(), (size_t)W * H * 3);
  // Clockwise order FRONT_LEFT | FRONT | FRONT_RIGHT | BACK_RIGHT | BACK | BACK_LEFT = cameras
  // 2, 0, 1, 5, 3, 4 of the source's (SparseDrive) order.
  const int order[6] = {2, 0, 1, 5, 3, 4};
  auto px = [&](int x, int y, int ch) { return (int)img[((size_t)y * W + x) * 3 + ch]; };
  for (int v = 0; v < 6; ++v) {
    const int x = v * 704 + 352;
    EXPECT_EQ(px(x, 128, 0), 20 + 30 * order[v]) << v;
    EXPECT_EQ(px(v * 704 + 2, 200, 0), 20 + 30 * order[v]) << v;
    EXPECT_EQ(px(v * 704 + 701, 200, 0), 20 + 30 * order[v]) << v;
    // Resized by 0.44 to 704 x 396 and cropped to rows 140..396: the top/bottom boundary (row 450
    // of 900 -> 198 of 396) lands at output row 58.
    EXPECT_EQ(px(x, 40, 1), 10) << v;
    EXPECT_EQ(px(x, 75, 1), 200) << v;
    EXPECT_EQ(px(x, 255, 1), 200) << v;
  }
  auto f = data::camera_feature(s, data::FeatureSpec{W, H});
  EXPECT_EQ(f.size(), (size_t)3 * W * H);
}

TEST(NuscenesFeatures, CameraSamplingModelRefusesThePanorama) {
  // planner_grid_sampling: camera projects through the NAVSIM front rig; a six-view scene must not
  // be fed to it silently.
  data::FeatureSpec spec{4224, 256};
  spec.three_camera_stitch_only = true;
  try {
    data::camera_feature(six_cameras(), spec);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("planner_grid_sampling"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("nusc"), std::string::npos) << e.what();
  }
}

TEST(NuscenesFeatures, WidthMustSplitInSix) {
  try {
    data::stitched_camera(six_cameras(), 1024, 256);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("divisible by 6 (got 1024)"), std::string::npos) << e.what();
  }
}
