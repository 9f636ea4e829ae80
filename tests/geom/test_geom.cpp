#include <gtest/gtest.h>

#include <cmath>

#include "prix/geom/polygon.h"
#include "prix/geom/polyline.h"
#include "prix/geom/se2.h"

using namespace prix::geom;

TEST(Se2, ToLocalHandValues) {
  // Origin at (10, 5) facing +y (90 deg): a point 2 m further in +y is 2 m ahead; a point at
  // x = 7 (3 m in -x) is 3 m to the left.
  Pose2 o{10, 5, M_PI / 2};
  Vec2 a = to_local(o, Vec2{10, 7});
  EXPECT_NEAR(a.x, 2, 1e-12);
  EXPECT_NEAR(a.y, 0, 1e-12);
  Vec2 b = to_local(o, Vec2{7, 5});
  EXPECT_NEAR(b.x, 0, 1e-12);
  EXPECT_NEAR(b.y, 3, 1e-12);
  Pose2 p = to_local(o, Pose2{11, 6, -M_PI + 0.1});
  EXPECT_NEAR(p.x, 1, 1e-12);
  EXPECT_NEAR(p.y, -1, 1e-12);
  // -pi + 0.1 - pi/2 = -3pi/2 + 0.1 -> wrapped to pi/2 + 0.1
  EXPECT_NEAR(p.heading, M_PI / 2 + 0.1, 1e-12);
}

TEST(Se2, RoundTrip) {
  Pose2 o{-3.5, 120.25, 2.7};
  for (double x : {-10.0, 0.0, 3.3})
    for (double y : {-4.0, 7.5}) {
      Pose2 l{x, y, -2.9};
      Pose2 g = to_global(o, l);
      Pose2 back = to_local(o, g);
      EXPECT_NEAR(back.x, x, 1e-9);
      EXPECT_NEAR(back.y, y, 1e-9);
      EXPECT_NEAR(back.heading, -2.9, 1e-12);
      EXPECT_GT(g.heading, -M_PI);
      EXPECT_LE(g.heading, M_PI);
    }
}

TEST(Se2, EgoBoxCornersPacifica) {
  // Rear axle at origin facing +x: centre at 1.461, corners FL(4.049, 1.1485) RL(-1.127, 1.1485)
  // RR(-1.127, -1.1485) FR(4.049, -1.1485).
  auto c = box_corners(ego_box({0, 0, 0}));
  EXPECT_NEAR(c[0].x, 4.049, 1e-12);
  EXPECT_NEAR(c[0].y, 1.1485, 1e-12);
  EXPECT_NEAR(c[1].x, -1.127, 1e-12);
  EXPECT_NEAR(c[1].y, 1.1485, 1e-12);
  EXPECT_NEAR(c[2].x, -1.127, 1e-12);
  EXPECT_NEAR(c[2].y, -1.1485, 1e-12);
  EXPECT_NEAR(c[3].x, 4.049, 1e-12);
  EXPECT_NEAR(c[3].y, -1.1485, 1e-12);
  // Facing +y from (1, 2): FL is ahead-left = (1 - 1.1485, 2 + 4.049).
  auto d = box_corners(ego_box({1, 2, M_PI / 2}));
  EXPECT_NEAR(d[0].x, 1 - 1.1485, 1e-12);
  EXPECT_NEAR(d[0].y, 2 + 4.049, 1e-12);
}

TEST(Polyline, ArcLengthProjectInterpolate) {
  Polyline l{{0, 0}, {3, 4}, {3, 10}};  // 5 + 6
  EXPECT_DOUBLE_EQ(length(l), 11.0);
  auto s = arc_lengths(l);
  EXPECT_DOUBLE_EQ(s[2], 11.0);
  Projection p = project(l, {5, 7});  // nearest on 2nd segment at (3, 7): s = 5 + 3, right side
  EXPECT_NEAR(p.s, 8.0, 1e-12);
  EXPECT_NEAR(p.distance, 2.0, 1e-12);
  EXPECT_NEAR(p.lateral, -2.0, 1e-12);
  Projection q = project(l, {0, 1});   // left of the first segment
  EXPECT_GT(q.lateral, 0);
  Vec2 m = interpolate(l, 2.5);
  EXPECT_NEAR(m.x, 1.5, 1e-12);
  EXPECT_NEAR(m.y, 2.0, 1e-12);
  Pose2 e = interpolate_pose(l, 100);  // clamped to the end
  EXPECT_NEAR(e.y, 10, 1e-12);
  EXPECT_NEAR(e.heading, M_PI / 2, 1e-12);
  Polyline r = resample(l, 1.0);
  EXPECT_EQ(r.size(), 12u);
  EXPECT_NEAR(length(r), 11.0, 1e-3);  // corner cut by at most a little
  auto hd = vertex_headings(l);
  EXPECT_NEAR(hd[2], M_PI / 2, 1e-12);
}

TEST(Polyline, OffsetStraight) {
  Polyline l{{0, 0}, {10, 0}};
  Polyline o = offset(l, 2.0);
  EXPECT_NEAR(o[0].y, 2.0, 1e-12);
  EXPECT_NEAR(o[1].x, 10.0, 1e-12);
}

TEST(Polygon, GeosPredicatesAndOps) {
  Ring sq{{0, 0}, {2, 0}, {2, 2}, {0, 2}};
  Ring touch{{2, 0}, {3, 0}, {3, 1}, {2, 1}};
  Ring far{{5, 5}, {6, 5}, {6, 6}};
  EXPECT_TRUE(rings_intersect(sq, touch));  // touching counts
  EXPECT_FALSE(rings_intersect(sq, far));
  EXPECT_NEAR(ring_area(sq), 4.0, 1e-12);
  EXPECT_TRUE(ring_contains_point(sq, {1, 1}));
  EXPECT_FALSE(ring_contains_point(sq, {2, 1}));  // boundary excluded
  Geometry u = union_all({sq, touch});
  EXPECT_NEAR(area(u), 5.0, 1e-12);
  EXPECT_EQ(exterior_rings(u).size(), 1u);
  EXPECT_NEAR(distance(make_polygon(sq), make_polygon(far)), std::hypot(3, 3), 1e-12);
  Geometry i = intersection(make_polygon(sq), make_box(1, 1, 5, 5));
  EXPECT_NEAR(area(i), 1.0, 1e-12);
  Prepared pr(make_polygon(sq));
  EXPECT_TRUE(pr.contains_point({0.5, 0.5}));
  EXPECT_TRUE(pr.covers_point({0, 0.5}));
  EXPECT_FALSE(pr.contains_point({0, 0.5}));
  Geometry b = buffer(make_point({0, 0}), 1.0);
  EXPECT_NEAR(area(b), M_PI, 0.01);
}
