// The nuScenes reader against tests/fixtures/nuscenes-mini, whose script
// (tests/fixtures/make_nuscenes_mini.py) computed every expected value itself (expected.json).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <unistd.h>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/scene/nuscenes.h"
#include "prix/scene/scene_json.h"

namespace {
using namespace prix;
using namespace prix::scene;
using nlohmann::json;
namespace fs = std::filesystem;

const std::string kRoot = std::string(PRIX_FIXTURES_DIR) + "/nuscenes-mini";

const json& expected() {
  static const json j = json::parse(read_file(kRoot + "/expected.json"));
  return j;
}
std::shared_ptr<NuscenesSource> fixture() {
  static auto s = open_nuscenes(kRoot + ",version=v1.0-mini");
  return s;
}

TEST(NuscenesSplits, OfficialCounts) {
  EXPECT_EQ(nuscenes_split_scenes("train").size(), 700u);
  EXPECT_EQ(nuscenes_split_scenes("val").size(), 150u);
  EXPECT_EQ(nuscenes_split_scenes("test").size(), 150u);
  EXPECT_EQ(nuscenes_split_scenes("mini_train").size(), 8u);
  EXPECT_EQ(nuscenes_split_scenes("mini_val").size(), 2u);
  // Spot checks against the devkit's lists; train and val are disjoint; mini is inside trainval.
  const auto& tr = nuscenes_split_scenes("train");
  const auto& va = nuscenes_split_scenes("val");
  EXPECT_EQ(tr.front(), "scene-0001");
  EXPECT_EQ(va.front(), "scene-0003");
  EXPECT_EQ(nuscenes_split_scenes("mini_val"), (std::vector<std::string>{"scene-0103", "scene-0916"}));
  EXPECT_EQ(nuscenes_split_scenes("mini_train").front(), "scene-0061");
  std::set<std::string> t(tr.begin(), tr.end());
  for (auto& v : va) EXPECT_FALSE(t.count(v)) << v;
  std::set<std::string> v(va.begin(), va.end());
  for (auto& m : nuscenes_split_scenes("mini_train")) EXPECT_TRUE(t.count(m) || v.count(m)) << m;
  EXPECT_TRUE(v.count("scene-0103"));  // mini_val scenes are val scenes
  EXPECT_THROW(nuscenes_split_scenes("trainval"), Error);
}

TEST(NuscenesCommand, SpecRule) {
  using V = std::vector<geom::Vec2>;
  auto fut = [](double x_end) {
    V v;
    for (int t = 1; t <= 6; ++t) v.push_back({x_end * t / 6.0, 2.0 * t});
    return v;
  };
  EXPECT_EQ(nuscenes_command(fut(2.0)), DrivingCommand::Right);   // x >= 2 m: right (lidar x is right)
  EXPECT_EQ(nuscenes_command(fut(5.5)), DrivingCommand::Right);
  EXPECT_EQ(nuscenes_command(fut(-2.0)), DrivingCommand::Left);   // x <= -2 m: left
  EXPECT_EQ(nuscenes_command(fut(-7.0)), DrivingCommand::Left);
  EXPECT_EQ(nuscenes_command(fut(1.999)), DrivingCommand::Straight);
  EXPECT_EQ(nuscenes_command(fut(-1.999)), DrivingCommand::Straight);
  EXPECT_EQ(nuscenes_command(fut(0.0)), DrivingCommand::Straight);
  // Only the last (padded) row counts, not the largest excursion.
  V swerve = fut(0.0);
  swerve[3].x = 4.0;
  EXPECT_EQ(nuscenes_command(swerve), DrivingCommand::Straight);
}

TEST(NuscenesTypes, Mapping) {
  EXPECT_EQ(nuscenes_agent_type("vehicle.car"), AgentType::Vehicle);
  EXPECT_EQ(nuscenes_agent_type("vehicle.emergency.police"), AgentType::Vehicle);
  EXPECT_EQ(nuscenes_agent_type("vehicle.bus.bendy"), AgentType::Vehicle);
  EXPECT_EQ(nuscenes_agent_type("vehicle.motorcycle"), AgentType::Bicycle);
  EXPECT_EQ(nuscenes_agent_type("vehicle.bicycle"), AgentType::Bicycle);
  EXPECT_EQ(nuscenes_agent_type("human.pedestrian.police_officer"), AgentType::Pedestrian);
  EXPECT_EQ(nuscenes_agent_type("movable_object.trafficcone"), AgentType::TrafficCone);
  EXPECT_EQ(nuscenes_agent_type("movable_object.barrier"), AgentType::Barrier);
  EXPECT_EQ(nuscenes_agent_type("animal"), AgentType::GenericObject);
  EXPECT_EQ(nuscenes_agent_type("static_object.bicycle_rack"), AgentType::GenericObject);
}

TEST(NuscenesSource, SplitsHoldThePresentScenes) {
  auto s = fixture();
  EXPECT_EQ(s->name(), "nuscenes:" + kRoot + ",version=v1.0-mini");
  EXPECT_EQ(s->splits(), (std::vector<std::string>{"train", "val", "mini_train", "mini_val"}));
  for (const char* sp : {"train", "val", "mini_train", "mini_val"})
    EXPECT_EQ(s->tokens(sp), expected()["splits"][sp].get<std::vector<std::string>>()) << sp;
  EXPECT_EQ(s->tokens("train").size(), 9u);
  EXPECT_EQ(s->tokens("val").size(), 4u);
  EXPECT_THROW(s->tokens("navtest"), Error);
  EXPECT_TRUE(s->has(s->tokens("val")[0]));
  EXPECT_FALSE(s->has("0123"));
  EXPECT_EQ(s->scene_names(), (std::vector<std::string>{"scene-0061", "scene-0103"}));
}

void expect_near_vec(const std::vector<double>& a, const json& b, double tol, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i].get<double>(), tol) << what << "[" << i << "]";
}

void check_scene(const Scene& sc, const json& e, bool images) {
  const std::string tok = sc.token;
  SCOPED_TRACE(tok + " (" + e["scene"].get<std::string>() + " #" + std::to_string(e["index"].get<int>()) + ")");
  EXPECT_EQ(sc.scenario, e["scene"].get<std::string>());
  EXPECT_EQ(sc.log_name, e["log"].get<std::string>());
  EXPECT_EQ(sc.map.name, e["location"].get<std::string>());
  EXPECT_EQ(sc.current_index, e["current_index"].get<int>());
  // Ego states: real frames then the padding of a scene that ends early.
  const auto& ego = e["ego"];
  const auto& mask = e["future_mask"];
  ASSERT_EQ(sc.future_mask.size(), 8u);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(sc.future_mask[k], mask[k].get<int>()) << k;
  ASSERT_EQ(sc.ego.size(), (size_t)sc.current_index + 9);
  for (size_t k = 0; k < sc.ego.size(); ++k) {
    const json& x = ego[std::min(k, ego.size() - 1)];
    EXPECT_NEAR(sc.ego[k].rear_axle.x, x["x"].get<double>(), 1e-9) << k;
    EXPECT_NEAR(sc.ego[k].rear_axle.y, x["y"].get<double>(), 1e-9) << k;
    EXPECT_NEAR(sc.ego[k].rear_axle.heading, x["h"].get<double>(), 1e-12) << k;
    EXPECT_EQ(sc.ego[k].time_us, x["time_us"].get<int64_t>()) << k;
    EXPECT_NEAR(sc.ego[k].vx, x["vx"].get<double>(), 1e-9) << k;
    EXPECT_NEAR(sc.ego[k].vy, x["vy"].get<double>(), 1e-9) << k;
    EXPECT_NEAR(sc.ego[k].ax, x["ax"].get<double>(), 1e-9) << k;
    EXPECT_NEAR(sc.ego[k].ay, x["ay"].get<double>(), 1e-9) << k;
  }
  // Metric frame.
  EXPECT_TRUE(sc.has_lidar);
  ASSERT_EQ(sc.lidar_future.size(), 6u);
  for (int t = 0; t < 6; ++t) {
    EXPECT_NEAR(sc.lidar_future[t].x, e["lidar_future"][t][0].get<double>(), 1e-9) << t;
    EXPECT_NEAR(sc.lidar_future[t].y, e["lidar_future"][t][1].get<double>(), 1e-9) << t;
  }
  expect_near_vec({sc.lidar_to_global.rotation, sc.lidar_to_global.rotation + 9}, e["lidar_to_global"]["rotation"], 1e-12, "R");
  expect_near_vec({sc.lidar_to_global.translation, sc.lidar_to_global.translation + 3}, e["lidar_to_global"]["translation"],
                  1e-9, "t");
  EXPECT_NEAR(sc.lidar_to_ego.translation[0], 0.943713, 1e-12);
  const std::string cmd = e["command"];
  EXPECT_EQ(sc.command, cmd == "left" ? DrivingCommand::Left : cmd == "right" ? DrivingCommand::Right : DrivingCommand::Straight);
  // CAN.
  EXPECT_EQ(sc.has_can, e["has_can"].get<bool>());
  expect_near_vec({sc.can_status.begin(), sc.can_status.end()}, e["can_status"], 1e-12, "can");
  // Cameras, in SparseDrive's order.
  const char* order[6] = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT"};
  ASSERT_EQ(sc.cameras.size(), 6u);
  for (int c = 0; c < 6; ++c) {
    const auto& cam = sc.cameras[c];
    const json& x = e["cameras"][order[c]];
    EXPECT_EQ(cam.name, order[c]);
    EXPECT_EQ(cam.width, 1600);
    EXPECT_EQ(cam.height, 900);
    EXPECT_DOUBLE_EQ(cam.fx, x["fx"].get<double>());
    EXPECT_DOUBLE_EQ(cam.fy, x["fy"].get<double>());
    EXPECT_DOUBLE_EQ(cam.cx, x["cx"].get<double>());
    EXPECT_DOUBLE_EQ(cam.cy, x["cy"].get<double>());
    expect_near_vec({cam.rotation, cam.rotation + 9}, x["rotation"], 1e-12, cam.name + " R");
    expect_near_vec({cam.translation, cam.translation + 3}, x["translation"], 1e-9, cam.name + " t");
    EXPECT_EQ(cam.image_path, kRoot + "/" + x["filename"].get<std::string>());
    if (images) {
      ASSERT_EQ(cam.image_rgb.size(), 1600u * 900u * 3u);
      for (size_t p : {size_t(0), size_t(1600 * 450 + 800), size_t(1600 * 900 - 1)})
        for (int ch = 0; ch < 3; ++ch)  // flat colour through YCbCr: within 2 levels
          EXPECT_NEAR(cam.image_rgb[p * 3 + ch], x["colour"][ch].get<int>(), 2) << cam.name << " pixel " << p;
    } else {
      EXPECT_TRUE(cam.image_rgb.empty());
    }
  }
  // Annotations: frames t = -2 ... +6 inside the scene.
  const auto& fr = e["agent_frames"];
  ASSERT_EQ(sc.agent_frames.size(), fr.size());
  for (auto& f : sc.agent_frames) {
    char key[16];
    std::snprintf(key, sizeof key, "%g", f.t_s);
    ASSERT_TRUE(fr.contains(key)) << key;
    const json& list = fr[key];
    ASSERT_EQ(f.agents.size(), list.size()) << key;
    for (size_t a = 0; a < f.agents.size(); ++a) {
      const Agent& g = f.agents[a];
      const json& x = list[a];
      SCOPED_TRACE(std::string(key) + " " + x["category"].get<std::string>());
      EXPECT_EQ(g.token, x["token"].get<std::string>());
      EXPECT_EQ(g.category, x["category"].get<std::string>());
      EXPECT_STREQ(agent_type_name(g.type), x["type"].get<std::string>().c_str());
      EXPECT_NEAR(g.box.center.x, x["x"].get<double>(), 1e-9);
      EXPECT_NEAR(g.box.center.y, x["y"].get<double>(), 1e-9);
      EXPECT_NEAR(g.z, x["z"].get<double>(), 1e-9);
      EXPECT_NEAR(g.box.center.heading, x["yaw"].get<double>(), 1e-12);
      EXPECT_DOUBLE_EQ(g.box.length, x["length"].get<double>());
      EXPECT_DOUBLE_EQ(g.box.width, x["width"].get<double>());
      EXPECT_DOUBLE_EQ(g.height, x["height"].get<double>());
      EXPECT_NEAR(g.vx, x["vx"].get<double>(), 1e-9);
      EXPECT_NEAR(g.vy, x["vy"].get<double>(), 1e-9);
      EXPECT_EQ(g.num_lidar_pts, x["num_lidar_pts"].get<int>());
      EXPECT_EQ(g.num_radar_pts, x["num_radar_pts"].get<int>());
      EXPECT_EQ(g.visibility, x["visibility"].get<int>());
    }
  }
}

TEST(NuscenesSource, EveryKeyframeMatchesTheScript) {
  auto s = fixture();
  int n = 0;
  for (auto& [tok, e] : expected()["samples"].items()) {
    check_scene(s->load(tok, false), e, false);
    ++n;
  }
  EXPECT_EQ(n, 13);
}

TEST(NuscenesSource, ImagesDecodeStrictly) {
  auto s = fixture();
  const std::string tok = s->tokens("val")[1];
  check_scene(s->load(tok, true), expected()["samples"][tok], true);
}

TEST(NuscenesSource, FixtureCoversTheCases) {
  // What the fixture is built to exercise: left (scene-0061 start), right (scene-0103 start) and
  // straight commands, a scene end (mask), CAN on one scene only, a single-annotation instance
  // (velocity 0) and an object appearing in the future.
  auto s = fixture();
  auto a = s->load(s->tokens("train")[0], false), b = s->load(s->tokens("val")[0], false);
  auto c = s->load(s->tokens("train")[8], false);
  EXPECT_EQ(a.command, DrivingCommand::Left);
  EXPECT_EQ(b.command, DrivingCommand::Right);
  EXPECT_EQ(c.command, DrivingCommand::Straight);
  EXPECT_TRUE(a.has_can);
  EXPECT_FALSE(b.has_can);
  for (double v : b.can_status) EXPECT_EQ(v, 0.0);
  EXPECT_EQ(c.future_mask, std::vector<uint8_t>(8, 0));
  EXPECT_EQ(c.lidar_future[5].x, 0.0);
  EXPECT_EQ(c.current_index, 3);
  EXPECT_EQ(a.current_index, 0);
  // LIDAR_TOP sits ~0.94 m ahead of the rear axle: the first future step of a 5 m/s ego is
  // ~2.5 m forward (+y in the lidar frame).
  EXPECT_NEAR(a.lidar_future[0].y, 2.5, 0.1);
}

TEST(NuscenesSource, SceneJsonRoundTrip) {
  auto s = fixture();
  for (auto& tok : s->tokens("train")) {
    Scene a = s->load(tok, false);
    Scene b = scene_from_json(scene_to_json(a), "roundtrip");
    EXPECT_EQ(scene_to_json(a), scene_to_json(b));
    EXPECT_EQ(b.future_mask, a.future_mask);
    EXPECT_EQ(b.can_status, a.can_status);
    EXPECT_EQ(b.agent_frames[0].agents[0].category, a.agent_frames[0].agents[0].category);
    EXPECT_EQ(b.lidar_to_global.translation[0], a.lidar_to_global.translation[0]);
  }
}

// ---- bad input: a copy of the fixture with one thing broken ----
class NuscenesBad : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("prix_nusc_bad_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::copy(kRoot, dir_, fs::copy_options::recursive);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string table(const std::string& t) { return (dir_ / "v1.0-mini" / (t + ".json")).string(); }
  json read(const std::string& t) { return json::parse(read_file(table(t))); }
  void write(const std::string& t, const json& j) { std::ofstream(table(t)) << j.dump(); }
  std::string error_of(const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "(no error)";
  }
  std::string open_error() {
    return error_of([&] { open_nuscenes(dir_.string() + ",version=v1.0-mini"); });
  }
  fs::path dir_;
};

TEST_F(NuscenesBad, MissingTable) {
  fs::remove(table("ego_pose"));
  const std::string e = open_error();
  EXPECT_NE(e.find("ego_pose.json"), std::string::npos) << e;
  EXPECT_NE(e.find("missing nuScenes table 'ego_pose'"), std::string::npos) << e;
}

TEST_F(NuscenesBad, DanglingTokens) {
  {
    json j = read("sample_annotation");
    j[3]["instance_token"] = "deadbeefdeadbeefdeadbeefdeadbeef";
    write("sample_annotation", j);
    const std::string e = open_error();
    EXPECT_NE(e.find("sample_annotation.json"), std::string::npos) << e;
    EXPECT_NE(e.find(j[3]["token"].get<std::string>()), std::string::npos) << e;
    EXPECT_NE(e.find("instance_token 'deadbeefdeadbeefdeadbeefdeadbeef' is not a token of instance.json"), std::string::npos) << e;
  }
  fs::copy(kRoot + "/v1.0-mini/sample_annotation.json", table("sample_annotation"), fs::copy_options::overwrite_existing);
  {
    json j = read("sample_data");
    j[0]["ego_pose_token"] = "0000";
    write("sample_data", j);
    const std::string e = open_error();
    EXPECT_NE(e.find("sample_data.json: record " + j[0]["token"].get<std::string>()), std::string::npos) << e;
    EXPECT_NE(e.find("ego_pose_token '0000'"), std::string::npos) << e;
  }
  fs::copy(kRoot + "/v1.0-mini/sample_data.json", table("sample_data"), fs::copy_options::overwrite_existing);
  {
    json j = read("sample");
    j[2]["next"] = "feedfeed";
    write("sample", j);
    const std::string e = open_error();
    EXPECT_NE(e.find("sample.json: record " + j[2]["token"].get<std::string>() + ": next 'feedfeed'"), std::string::npos) << e;
  }
}

TEST_F(NuscenesBad, MalformedTable) {
  std::ofstream(table("category")) << "[{\"token\": \"x\", \"name\": ";
  EXPECT_NE(open_error().find("category.json: not valid JSON"), std::string::npos) << open_error();
  std::ofstream(table("category")) << "{\"token\": \"x\"}";
  EXPECT_NE(open_error().find("category.json"), std::string::npos);
  std::ofstream(table("category")) << "[{\"token\": \"x\"}]";
  EXPECT_NE(open_error().find("category.json: record x:"), std::string::npos) << open_error();
}

TEST_F(NuscenesBad, MissingImage) {
  auto s = open_nuscenes(dir_.string() + ",version=v1.0-mini");
  const std::string tok = s->tokens("train")[2];
  Scene sc = s->load(tok, false);
  fs::remove(sc.cameras[4].image_path);
  EXPECT_NO_THROW(s->load(tok, false));  // metrics never need the pixels
  const std::string e = error_of([&] { s->load(tok, true); });
  EXPECT_NE(e.find(sc.cameras[4].image_path), std::string::npos) << e;
  EXPECT_NE(e.find("missing image of CAM_BACK_LEFT for sample " + tok), std::string::npos) << e;
  // A corrupt one is refused too (strict decoding).
  std::ofstream(sc.cameras[4].image_path) << "not a jpeg";
  EXPECT_NE(error_of([&] { s->load(tok, true); }).find(sc.cameras[4].image_path), std::string::npos);
}

TEST_F(NuscenesBad, CanFileOfAnotherScene) {
  // scene-0103 gets scene-0061's CAN files: their utimes are days away from its keyframes.
  for (const char* m : {"pose", "steeranglefeedback"})
    fs::copy(dir_ / "can_bus" / ("scene-0061_" + std::string(m) + ".json"), dir_ / "can_bus" / ("scene-0103_" + std::string(m) + ".json"));
  auto s = open_nuscenes(dir_.string() + ",version=v1.0-mini");
  const std::string e = error_of([&] { s->load(s->tokens("val")[0], false); });
  EXPECT_NE(e.find("can_bus/scene-0103_pose.json: no message within 0.5 s of scene-0103's keyframe"), std::string::npos) << e;
  EXPECT_NE(e.find("CAN data of another scene?"), std::string::npos) << e;
  // The scene with its own CAN data still loads.
  EXPECT_NO_THROW(s->load(s->tokens("train")[0], false));
}

TEST_F(NuscenesBad, VersionAndRoot) {
  std::string e = error_of([&] { open_nuscenes(dir_.string()); });  // default v1.0-trainval
  EXPECT_NE(e.find("no table folder for version v1.0-trainval (found v1.0-mini: add ,version=v1.0-mini)"), std::string::npos) << e;
  e = error_of([&] { open_nuscenes(dir_.string() + ",version=v2"); });
  EXPECT_NE(e.find("unknown version 'v2'"), std::string::npos) << e;
  e = error_of([&] { open_nuscenes(dir_.string() + ",versoin=v1.0-mini"); });
  EXPECT_NE(e.find("unknown option 'versoin=v1.0-mini'"), std::string::npos) << e;
  e = error_of([&] { open_nuscenes("/no/such/root"); });
  EXPECT_NE(e.find("/no/such/root: no such nuScenes root folder"), std::string::npos) << e;
}

}  // namespace
