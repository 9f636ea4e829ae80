// Ground points into the stitched l0 | f0 | r0 view, against pixels worked out by hand on a rig
// whose cameras look straight ahead, left and right (1920 x 1080, f = 1000 px, centre (960, 540),
// mounted at (1, 0, 1.5) m): the stitch crops 28 rows top and bottom and 416 columns off each side
// of l0 and r0, so the stitched image is 1088 + 1920 + 1088 = 4096 x 1024, here drawn 1024 x 256.
#include <gtest/gtest.h>

#include "prix/viz/camera_overlay.h"

namespace {
using namespace prix;

// Sensor -> ego rotation (row-major) whose columns are the camera's x (right), y (down), z
// (forward) axes in the ego frame, for a camera looking along ego direction (fx, fy).
scene::Camera camera(const char* name, double fx, double fy) {
  scene::Camera c;
  c.name = name;
  c.width = 1920, c.height = 1080, c.fx = c.fy = 1000, c.cx = 960, c.cy = 540;
  const double right[3] = {fy, -fx, 0}, down[3] = {0, 0, -1}, fwd[3] = {fx, fy, 0};
  for (int r = 0; r < 3; ++r) c.rotation[r * 3 + 0] = right[r], c.rotation[r * 3 + 1] = down[r], c.rotation[r * 3 + 2] = fwd[r];
  c.translation[0] = 1, c.translation[1] = 0, c.translation[2] = 1.5;
  return c;
}

std::vector<scene::Camera> rig() { return {camera("cam_l0", 0, 1), camera("cam_f0", 1, 0), camera("cam_r0", 0, -1)}; }

TEST(CameraOverlay, APointAheadLandsWhereWorkedOutByHand) {
  // (11, 0): 10 m ahead of the camera, 1.5 m below it -> u = 960, v = 540 + 1000 * 1.5 / 10 = 690
  // in f0; stitched column 1088 + 960 = 2048 of 4096, row 690 - 28 = 662 of 1024.
  const auto p = viz::project_to_stitched(rig(), {11, 0}, 1024, 256);
  ASSERT_TRUE(p.has_value());
  EXPECT_FLOAT_EQ(p->x, 2048.0f * 1024 / 4096);
  EXPECT_FLOAT_EQ(p->y, 662.0f * 256 / 1024);
}

TEST(CameraOverlay, APointToTheLeftLandsInL0) {
  // (1, 10): 10 m left of the camera: centre column of l0 (960), less its 416-column crop = 544.
  const auto p = viz::project_to_stitched(rig(), {1, 10}, 1024, 256);
  ASSERT_TRUE(p.has_value());
  EXPECT_FLOAT_EQ(p->x, 544.0f * 1024 / 4096);
  EXPECT_FLOAT_EQ(p->y, 662.0f * 256 / 1024);
  // ... and to the right in r0: column 1088 + 1920 + 544.
  const auto q = viz::project_to_stitched(rig(), {1, -10}, 1024, 256);
  ASSERT_TRUE(q.has_value());
  EXPECT_FLOAT_EQ(q->x, (1088.0f + 1920 + 544) * 1024 / 4096);
}

TEST(CameraOverlay, PointsBehindOrOutsideEveryViewAreNotDrawn) {
  EXPECT_FALSE(viz::project_to_stitched(rig(), {-5, 0}, 1024, 256).has_value());    // behind: no camera looks back
  EXPECT_FALSE(viz::project_to_stitched(rig(), {1.2, 0}, 1024, 256).has_value());   // under the camera (depth < 0.5 m)
  // Far ahead the ground point rises to the horizon row (540 - 28 = 512) but stays in view.
  const auto far = viz::project_to_stitched(rig(), {1001, 0}, 1024, 256);
  ASSERT_TRUE(far.has_value());
  EXPECT_NEAR(far->y, (540.0 + 1000 * 1.5 / 1000 - 28) * 256 / 1024, 1e-3);
  EXPECT_FALSE(viz::project_to_stitched({}, {11, 0}, 1024, 256).has_value());  // not a three-camera rig
}

}  // namespace
