// The navsim: source against the NAVSIM-format fixture (tests/fixtures/navsim/*.py): every Scene
// field equals what the script wrote (its expected.json, computed in Python from the generating
// values), scene filters select NAVSIM's windows, bad input is one clear error.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../common/navsim_fixture.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/scene/navsim.h"
#include "prix/scene/navsim_log.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;
using prix::test_support::navsim_fixture_dir;
using nlohmann::json;

const json& expected() {
  static const json j = json::parse(read_file(navsim_fixture_dir() + "/expected.json"));
  return j;
}
std::string log_a() { return "2021.05.12.22.00.38_veh-35_01008_01518"; }
std::string log_b() { return "2021.06.09.17.23.18_veh-38_00773_01140"; }
std::string spec(const std::string& extra = "") {
  return "navsim:" + navsim_fixture_dir() + ",split=mini" + extra;
}
std::string filter(const std::string& name) { return ",filter=" + navsim_fixture_dir() + "/filters/" + name + ".yaml"; }

// What `--data navsim:...` opens (data::open_scene_source hands the rest to these two).
std::shared_ptr<scene::NavsimSource> open_source(const std::string& spec) {
  return std::make_shared<scene::NavsimSource>(scene::parse_navsim_spec(spec.substr(std::string("navsim:").size())));
}

std::vector<std::string> as_strings(const json& j) {
  std::vector<std::string> v;
  for (auto& e : j) v.push_back(e.get<std::string>());
  return v;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(NavsimLog, EveryFrameFieldAsWritten) {
  for (const std::string& log : {log_a(), log_b()}) {
    auto frames = scene::read_navsim_log(navsim_fixture_dir() + "/navsim_logs/mini/" + log + ".pkl");
    const json& exp = expected()["logs"][log];
    ASSERT_EQ(frames.size(), exp.size());
    bool yaw_formula_matters = false;
    for (size_t k = 0; k < frames.size(); ++k) {
      const auto& f = frames[k];
      const json& e = exp[k];
      EXPECT_EQ(f.token, e["token"].get<std::string>());
      EXPECT_EQ(f.log_name, log);
      EXPECT_EQ(f.timestamp_us, e["timestamp"].get<int64_t>());
      EXPECT_EQ(f.roadblock_ids, as_strings(e["route"]));
      EXPECT_DOUBLE_EQ(f.ego_translation[0], e["x"].get<double>());
      EXPECT_DOUBLE_EQ(f.ego_translation[1], e["y"].get<double>());
      // pyquaternion's yaw, to the last bits; with pitch and roll it is not atan2(R10, R00).
      const double yaw = scene::navsim_quaternion_yaw(f.ego_rotation);
      EXPECT_NEAR(yaw, e["yaw"].get<double>(), 1e-15);
      if (std::fabs(e["yaw"].get<double>() - e["atan2_yaw"].get<double>()) > 1e-5) yaw_formula_matters = true;
      const auto R = scene::navsim_quaternion_matrix(f.ego_rotation);
      EXPECT_NEAR(std::atan2(R[3], R[0]), e["atan2_yaw"].get<double>(), 1e-12);
      EXPECT_EQ(f.driving_command[e["command"].get<int>()], 1);
      ASSERT_EQ(f.traffic_lights.size(), e["lights"].size());
      for (size_t i = 0; i < f.traffic_lights.size(); ++i) {
        EXPECT_EQ(f.traffic_lights[i].first, e["lights"][i][0].get<std::string>());
        EXPECT_EQ(f.traffic_lights[i].second, e["lights"][i][1].get<bool>());
      }
      EXPECT_EQ(f.cams.size(), 8u);
      ASSERT_TRUE(f.has_anns);
      ASSERT_EQ(f.anns.size(), e["agents"].size());
      for (size_t i = 0; i < f.anns.size(); ++i) {
        EXPECT_EQ(f.anns[i].name, e["agents"][i]["name"].get<std::string>());
        EXPECT_EQ(f.anns[i].track_token, e["agents"][i]["track"].get<std::string>());
      }
      EXPECT_EQ(f.sample_prev.has_value(), k > 0);
      if (k > 0) {
        EXPECT_EQ(*f.sample_prev, exp[k - 1]["token"].get<std::string>());
      }
    }
    EXPECT_TRUE(yaw_formula_matters) << "the fixture should make the two yaw formulas differ";
  }
}

TEST(NavsimFilter, SelectsNavsimWindows) {
  for (const char* name : {"navmini_fixture", "all_interval1", "logB_max3"}) {
    scene::NavsimSource src(scene::parse_navsim_spec(navsim_fixture_dir() + ",split=mini" + filter(name)));
    EXPECT_EQ(src.splits(), std::vector<std::string>{name});
    EXPECT_EQ(src.tokens(name), as_strings(expected()["filters"][name])) << name;
  }
  scene::NavsimSource all(scene::parse_navsim_spec(navsim_fixture_dir()));  // the only split, default filter
  EXPECT_EQ(all.tokens("all"), as_strings(expected()["filters"]["all"]));
  EXPECT_EQ(all.spec().split, "mini");
  EXPECT_THROW(all.tokens("navtest"), Error);
}

TEST(NavsimFilter, StrictYaml) {
  EXPECT_THROW(scene::parse_navsim_scene_filter("num_history_frame: 4\n", "f.yaml"), Error);        // typo
  EXPECT_THROW(scene::parse_navsim_scene_filter("frame_interval: 0\n", "f.yaml"), Error);            // NAVSIM asserts >= 1
  EXPECT_THROW(scene::parse_navsim_scene_filter("tokens: abc\n", "f.yaml"), Error);                  // not a list
  EXPECT_THROW(scene::parse_navsim_scene_filter("include_synthetic_scenes: true\n", "f.yaml"), Error);
  EXPECT_THROW(scene::parse_navsim_scene_filter("has_route: true\nhas_route: false\n", "f.yaml"), Error);
  auto f = scene::parse_navsim_scene_filter("frame_interval: null\nmax_scenes: null\ntokens: null\n", "f.yaml");
  EXPECT_EQ(f.interval(), 14);
  EXPECT_FALSE(f.tokens.has_value());
}

TEST(NavsimSource, SceneFieldsAsWritten) {
  auto src = open_source(spec(filter("all_interval1")));
  const json& exp_a = expected()["logs"][log_a()];
  const json& exp_b = expected()["logs"][log_b()];
  for (auto [exp, cur] : {std::pair<const json*, int>{&exp_a, 10}, {&exp_b, 16}, {&exp_b, 29}}) {
    const std::string token = (*exp)[cur]["token"].get<std::string>();
    scene::Scene s = src->load(token, false);
    EXPECT_EQ(s.token, token);
    ASSERT_EQ(s.ego.size(), 14u);
    EXPECT_EQ(s.current_index, 3);
    for (int i = 0; i < 14; ++i) {
      const json& e = (*exp)[cur - 3 + i];
      const auto& eg = s.ego[i];
      EXPECT_DOUBLE_EQ(eg.rear_axle.x, e["x"].get<double>());
      EXPECT_DOUBLE_EQ(eg.rear_axle.y, e["y"].get<double>());
      EXPECT_NEAR(eg.rear_axle.heading, e["yaw"].get<double>(), 1e-15);
      // float32 values widened exactly (NAVSIM's EgoStatus dtype)
      EXPECT_EQ(eg.vx, e["vx"].get<double>());
      EXPECT_EQ(eg.vy, e["vy"].get<double>());
      EXPECT_EQ(eg.ax, e["ax"].get<double>());
      EXPECT_EQ(eg.ay, e["ay"].get<double>());
      EXPECT_EQ(eg.time_us, e["timestamp"].get<int64_t>());
      const auto& af = s.agent_frames.at(i);
      EXPECT_DOUBLE_EQ(af.t_s, (i - 3) * 0.5);
      ASSERT_EQ(af.agents.size(), e["agents"].size());
      for (size_t j = 0; j < af.agents.size(); ++j) {
        const auto& a = af.agents[j];
        const json& ea = e["agents"][j];
        EXPECT_EQ(a.token, ea["track"].get<std::string>());
        EXPECT_STREQ(scene::agent_type_name(a.type), ea["name"].get<std::string>().c_str());
        EXPECT_NEAR(a.box.center.x, ea["x"].get<double>(), 1e-8);
        EXPECT_NEAR(a.box.center.y, ea["y"].get<double>(), 1e-8);
        EXPECT_NEAR(std::remainder(a.box.center.heading - ea["heading"].get<double>(), 2 * M_PI), 0.0, 1e-12);
        EXPECT_LE(std::fabs(a.box.center.heading), M_PI);
        EXPECT_DOUBLE_EQ(a.box.length, ea["length"].get<double>());
        EXPECT_DOUBLE_EQ(a.box.width, ea["width"].get<double>());
        EXPECT_DOUBLE_EQ(a.height, ea["height"].get<double>());
        EXPECT_NEAR(a.vx, ea["vx"].get<double>(), 1e-12);
        EXPECT_NEAR(a.vy, ea["vy"].get<double>(), 1e-12);
      }
      ASSERT_EQ(s.traffic_lights.at(i).size(), e["lights"].size());
      for (size_t j = 0; j < e["lights"].size(); ++j) {
        EXPECT_EQ(s.traffic_lights[i][j].lane_connector_id, e["lights"][j][0].get<std::string>());
        EXPECT_EQ(s.traffic_lights[i][j].red, e["lights"][j][1].get<bool>());
      }
    }
    const json& ec = (*exp)[cur];
    EXPECT_EQ(s.route_roadblock_ids, as_strings(ec["route"]));
    EXPECT_EQ(static_cast<int>(s.command), ec["command"].get<int>());
    EXPECT_EQ(s.log_name, exp == &exp_a ? log_a() : log_b());
    // The map: the route's roadblocks are there, with their lanes.
    for (auto& id : s.route_roadblock_ids)
      EXPECT_TRUE(s.map.find_roadblock(id) || s.map.find_roadblock_connector(id)) << id;
    EXPECT_NE(s.map.find_lane("11"), nullptr);
    EXPECT_EQ(s.map.name, "us-ma-boston");
    // Cameras L0, F0, R0: intrinsics, camera -> ego extrinsics, 1920x1080, blob paths.
    ASSERT_EQ(s.cameras.size(), 3u);
    const char* ch[] = {"CAM_L0", "CAM_F0", "CAM_R0"};
    const char* nm[] = {"cam_l0", "cam_f0", "cam_r0"};
    for (int c = 0; c < 3; ++c) {
      const auto& cam = s.cameras[c];
      const json& e = ec["cams"][ch[c]];
      EXPECT_EQ(cam.name, nm[c]);
      EXPECT_EQ(cam.width, 1920);
      EXPECT_EQ(cam.height, 1080);
      EXPECT_DOUBLE_EQ(cam.fx, 1545.0);
      EXPECT_DOUBLE_EQ(cam.cx, 960.0);
      EXPECT_DOUBLE_EQ(cam.cy, 560.0);
      for (int k = 0; k < 9; ++k) EXPECT_NEAR(cam.rotation[k], e["rotation"][k].get<double>(), 1e-12);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(cam.translation[k], e["translation"][k].get<double>(), 1e-12);
      EXPECT_EQ(cam.image_path, navsim_fixture_dir() + "/sensor_blobs/mini/" + e["image"].get<std::string>());
      EXPECT_TRUE(cam.image_rgb.empty());
    }
    // NAVSIM's get_future_trajectory: the logged future relative to the current pose.
    auto fut = s.future_trajectory(8);
    ASSERT_EQ(fut.size(), 8u);
    const double c0 = std::cos(ec["yaw"].get<double>()), s0 = std::sin(ec["yaw"].get<double>());
    const json& e8 = (*exp)[cur + 8];
    const double dx = e8["x"].get<double>() - ec["x"].get<double>(), dy = e8["y"].get<double>() - ec["y"].get<double>();
    EXPECT_NEAR(fut[7].x, c0 * dx + s0 * dy, 1e-9);
    EXPECT_NEAR(fut[7].y, -s0 * dx + c0 * dy, 1e-9);
  }
}

TEST(NavsimSource, FramesWithoutBoxesAndImages) {
  auto src = open_source(spec(filter("all_interval1")));
  // Log B's boxes end at t = 15 s (frame 30): its last scene's future frames hold none (the
  // empty float64 gt_names of the released pickles).
  const std::string last = expected()["logs"][log_b()][29]["token"];
  scene::Scene s = src->load(last, true);
  EXPECT_FALSE(s.agent_frames[3].agents.empty());
  EXPECT_TRUE(s.agent_frames[4].agents.empty());
  for (auto& c : s.cameras) EXPECT_EQ(c.image_rgb.size(), 1920u * 1080u * 3u) << c.name;
}

TEST(NavsimSource, FilterTokensThatMakeNoSceneAreNamed) {
  const std::string m1 = message_of([] { open_source(spec(filter("unroutable"))); });
  EXPECT_NE(m1.find(expected()["unroutable"].get<std::string>()), std::string::npos) << m1;
  EXPECT_NE(m1.find("no route"), std::string::npos) << m1;
  const std::string m2 = message_of([] { open_source(spec(filter("too_short"))); });
  EXPECT_NE(m2.find(expected()["too_short"].get<std::string>()), std::string::npos) << m2;
  EXPECT_NE(m2.find("after it"), std::string::npos) << m2;
  // allow_missing=1: skipped as NAVSIM skips them, and listed.
  scene::NavsimSource ok(scene::parse_navsim_spec(navsim_fixture_dir() + ",split=mini,allow_missing=1" + filter("unroutable")));
  EXPECT_EQ(ok.tokens("unroutable").size(), 1u);
  EXPECT_EQ(ok.missing_tokens(), std::vector<std::string>{expected()["unroutable"].get<std::string>()});
}

// A copy of the fixture's logs where one frame dict is edited by Python (the test's own
// oracle of "what a broken log looks like").
std::string broken_copy(const std::string& name, const std::string& python_edit) {
  const std::string dir = std::string(PRIX_BUILD_DIR) + "/fixtures/navsim-broken-" + name;
  fs::remove_all(dir);
  fs::create_directories(dir + "/navsim_logs/mini");
  const std::string src = navsim_fixture_dir() + "/navsim_logs/mini/" + log_a() + ".pkl";
  const std::string dst = dir + "/navsim_logs/mini/" + log_a() + ".pkl";
  const std::string py = "import pickle,sys; f=pickle.load(open(sys.argv[1],'rb')); " + python_edit +
                         "; pickle.dump(f, open(sys.argv[2],'wb'), protocol=2)";
  auto r = test_support::run_command(std::string(PRIX_PYTHON) + " -c \"" + py + "\" " + src + " " + dst);
  EXPECT_EQ(r.code, 0) << r.out;
  fs::create_directory_symlink(navsim_fixture_dir() + "/sensor_blobs", dir + "/sensor_blobs");
  fs::create_directory_symlink(navsim_fixture_dir() + "/maps", dir + "/maps");
  return dir;
}

TEST(NavsimSource, BadLogsAreOneClearError) {
  {
    const std::string dir = broken_copy("nokey", "del f[7]['ego_dynamic_state']");
    const std::string m = message_of([&] { open_source("navsim:" + dir); });
    EXPECT_NE(m.find(log_a() + ".pkl"), std::string::npos) << m;
    EXPECT_NE(m.find("frame 7"), std::string::npos) << m;
    EXPECT_NE(m.find("ego_dynamic_state"), std::string::npos) << m;
  }
  {
    const std::string dir = broken_copy("badshape", "f[2]['anns']['track_tokens'].pop()");
    const std::string m = message_of([&] { open_source("navsim:" + dir); });
    EXPECT_NE(m.find("frame 2"), std::string::npos) << m;
    EXPECT_NE(m.find("differ in length"), std::string::npos) << m;
  }
  {
    const std::string dir = broken_copy("unknowncity", "[x.__setitem__('map_location', 'us-xx-atlantis') for x in f]");
    auto src = open_source("navsim:" + dir);
    const std::string m = message_of([&] { src->load(src->tokens("all").at(0), false); });
    EXPECT_NE(m.find("us-xx-atlantis"), std::string::npos) << m;
  }
  {
    const std::string dir = broken_copy("notalist", "f={'frames': f}");
    const std::string m = message_of([&] { open_source("navsim:" + dir); });
    EXPECT_NE(m.find("expected a list of frame dicts"), std::string::npos) << m;
  }
  {  // truncated pickle
    const std::string dir = broken_copy("truncated", "pass");
    const std::string p = dir + "/navsim_logs/mini/" + log_a() + ".pkl";
    std::string bytes = read_file(p);
    write_file_atomic(p, bytes.substr(0, bytes.size() / 2));
    const std::string m = message_of([&] { open_source("navsim:" + dir); });
    EXPECT_NE(m.find(log_a() + ".pkl"), std::string::npos) << m;
  }
  {  // a missing JPEG: the scene loads without images, fails naming the file with them
    const std::string dir = std::string(PRIX_BUILD_DIR) + "/fixtures/navsim-noimage";
    fs::remove_all(dir);
    fs::create_directories(dir + "/sensor_blobs");
    fs::create_directory_symlink(navsim_fixture_dir() + "/navsim_logs", dir + "/navsim_logs");
    fs::create_directory_symlink(navsim_fixture_dir() + "/maps", dir + "/maps");
    auto src = open_source("navsim:" + dir);
    const std::string tok = src->tokens("all").at(0);
    EXPECT_NO_THROW(src->load(tok, false));
    const std::string m = message_of([&] { src->load(tok, true); });
    EXPECT_NE(m.find("missing CAM_L0 image of scene " + tok), std::string::npos) << m;
  }
  EXPECT_NE(message_of([] { open_source("navsim:/nonexistent/navsim,split=mini"); }).find("/nonexistent/navsim"),
            std::string::npos);
  EXPECT_NE(message_of([] { open_source(spec(",colour=red")); }).find("unknown key 'colour'"), std::string::npos);
}

}  // namespace
