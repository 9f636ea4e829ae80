#include <gtest/gtest.h>

#include <cmath>

#include "prix/core/error.h"
#include "prix/geom/se2.h"
#include "prix/scene/scene_json.h"

using namespace prix;
using namespace prix::scene;

namespace {
Scene small_scene() {
  Scene s;
  s.token = "abc";
  s.scenario = "hand";
  for (int i = 0; i < 14; ++i) {
    EgoState e;
    // Driving north (+y) at 10 m/s from (100, 50).
    e.rear_axle = {100.0, 50.0 + 5.0 * (i - 3), M_PI / 2};
    e.vx = 10, e.ax = 0.25, e.time_us = 1000000 + i * 500000;
    s.ego.push_back(e);
  }
  AgentFrame f;
  f.t_s = 0;
  Agent a;
  a.token = "car";
  a.box = {{100, 60, M_PI / 2}, 4.5, 1.9};
  a.vx = 0, a.vy = 5;
  f.agents.push_back(a);
  s.agent_frames.push_back(f);
  Lane l;
  l.id = "lane1";
  l.roadblock_id = "rb1";
  l.centerline = {{100, 0}, {100, 200}};
  l.polygon = {{98, 0}, {102, 0}, {102, 200}, {98, 200}};
  l.speed_limit_mps = 13.5;
  s.map.lanes.push_back(l);
  s.map.roadblocks.push_back({"rb1", {"lane1"}, l.polygon});
  s.map.intersections.push_back({"int1", {{0, 0}, {1, 0}, {1, 1}}});
  s.traffic_lights.assign(14, {{"c1", true}});
  s.route_roadblock_ids = {"rb1"};
  s.route_centerline = l.centerline;
  s.command = DrivingCommand::Straight;
  Camera c;
  c.name = "cam_f0";
  c.width = 480, c.height = 270, c.fx = 386.25;
  c.image_path = "cam_f0.jpg";
  s.cameras.push_back(c);
  return s;
}
}  // namespace

TEST(Scene, FutureTrajectoryInEgoFrame) {
  Scene s = small_scene();
  auto t = s.future_trajectory(8);
  ASSERT_EQ(t.size(), 8u);
  // Heading north: forward displacement is x in the ego frame.
  EXPECT_NEAR(t[0].x, 5.0, 1e-12);
  EXPECT_NEAR(t[0].y, 0.0, 1e-12);
  EXPECT_NEAR(t[7].x, 40.0, 1e-12);
  EXPECT_NEAR(t[7].heading, 0.0, 1e-12);
  // The agent 10 m north of the ego is 10 m ahead.
  geom::Pose2 l = geom::to_local(s.current().rear_axle, s.agent_frames[0].agents[0].box.center);
  EXPECT_NEAR(l.x, 10.0, 1e-12);
  EXPECT_NEAR(l.y, 0.0, 1e-12);
}

TEST(Scene, JsonRoundTripExact) {
  Scene s = small_scene();
  const std::string j = scene_to_json(s);
  Scene b = scene_from_json(j, "mem");
  EXPECT_EQ(scene_to_json(b), j);
  EXPECT_EQ(b.map.lanes[0].speed_limit_mps.value(), 13.5);
  EXPECT_EQ(b.cameras[0].image_path, "cam_f0.jpg");
  EXPECT_EQ(b.traffic_lights[3][0].red, true);
}

TEST(Scene, JsonErrorsNameTheField) {
  Scene s = small_scene();
  std::string j = scene_to_json(s);
  try {
    scene_from_json("{not json", "x.json");
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("x.json"), std::string::npos);
  }
  std::string bad = j;
  bad.replace(bad.find("\"vehicle\""), 9, "\"unicorn\"");
  try {
    scene_from_json(bad, "y.json");
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("agent_frames"), std::string::npos) << e.what();
  }
}

TEST(Scene, TransformKeepsEgoFrameQuantities) {
  Scene s = small_scene();
  auto before = s.future_trajectory(8);
  geom::Pose2 lb = geom::to_local(s.current().rear_axle, s.agent_frames[0].agents[0].box.center);
  transform_scene(s, {-1234.5, 987.25, 2.5});
  auto after = s.future_trajectory(8);
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(after[i].x, before[i].x, 1e-9);
    EXPECT_NEAR(after[i].y, before[i].y, 1e-9);
  }
  geom::Pose2 la = geom::to_local(s.current().rear_axle, s.agent_frames[0].agents[0].box.center);
  EXPECT_NEAR(la.x, lb.x, 1e-9);
  EXPECT_NEAR(la.heading, lb.heading, 1e-9);
  // Agent velocity rotates with the frame: still along the agent heading.
  const auto& a = s.agent_frames[0].agents[0];
  EXPECT_NEAR(std::atan2(a.vy, a.vx), a.box.center.heading, 1e-9);
}
