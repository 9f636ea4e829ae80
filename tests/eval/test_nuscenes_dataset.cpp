// nuScenes metrics on the dataset: Scenes of the nuscenes: source (tests/fixtures/nuscenes-mini)
// turned into metric cases agree with the golden-format cases the fixture script wrote itself
// (tests/fixtures/nuscenes-mini/cases, boxes moved into the lidar frame by the script), and the
// `prix eval --metric nuscenes` / `prix convert nuscenes` commands on that fixture.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "../common/run_command.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/eval/nuscenes.h"
#include "prix/eval/nuscenes_scene.h"
#include "prix/eval/runner.h"
#include "prix/scene/dataset_folder.h"
#include "prix/scene/nuscenes.h"

namespace {
using namespace prix;
using namespace prix::eval;
using nlohmann::json;
namespace fs = std::filesystem;

const std::string kRoot = std::string(PRIX_FIXTURES_DIR) + "/nuscenes-mini";

std::shared_ptr<scene::NuscenesSource> fixture() {
  static auto s = scene::open_nuscenes(kRoot + ",version=v1.0-mini");
  return s;
}

void expect_same_case(const NuscCase& a, const NuscCase& b) {
  ASSERT_EQ(a.gt.size(), 6u);
  for (int t = 0; t < 6; ++t) {
    EXPECT_NEAR(a.gt[t].x, b.gt[t].x, 1e-9);
    EXPECT_NEAR(a.gt[t].y, b.gt[t].y, 1e-9);
    EXPECT_EQ(a.gt_mask[t], b.gt_mask[t]);
  }
  EXPECT_EQ(a.history_frames, b.history_frames);
  ASSERT_EQ(a.agents.size(), b.agents.size());
  for (size_t i = 0; i < a.agents.size(); ++i) {
    const auto& x = a.agents[i];
    const auto& y = b.agents[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.category, y.category);
    ASSERT_EQ(x.boxes.size(), y.boxes.size()) << x.category;
    for (size_t k = 0; k < x.boxes.size(); ++k) {
      EXPECT_EQ(x.boxes[k].t, y.boxes[k].t);
      EXPECT_NEAR(x.boxes[k].x, y.boxes[k].x, 1e-9);
      EXPECT_NEAR(x.boxes[k].y, y.boxes[k].y, 1e-9);
      EXPECT_NEAR(geom::wrap_angle(x.boxes[k].yaw - y.boxes[k].yaw), 0.0, 1e-12);
      EXPECT_DOUBLE_EQ(x.boxes[k].length, y.boxes[k].length);
      EXPECT_DOUBLE_EQ(x.boxes[k].width, y.boxes[k].width);
      EXPECT_EQ(x.boxes[k].num_lidar_pts, y.boxes[k].num_lidar_pts);
      EXPECT_EQ(x.boxes[k].num_radar_pts, y.boxes[k].num_radar_pts);
      EXPECT_EQ(x.boxes[k].visibility, y.boxes[k].visibility);
    }
  }
}

TEST(NuscenesDataset, CasesFromScenesAgreeWithTheScriptsCases) {
  auto src = fixture();
  int files = 0, sd_eval = 0, stp3_eval = 0, collisions = 0;
  for (auto& e : fs::directory_iterator(kRoot + "/cases")) {
    auto golden = read_nuscenes_cases(e.path().string());
    ASSERT_EQ(golden.size(), 1u);
    const NuscCase& g = golden[0];
    const std::string tok = g.name.substr(0, g.name.find('_'));
    SCOPED_TRACE(g.name);
    NuscCase c = nusc_case_from_scene(src->load(tok, false), g.pred);
    expect_same_case(c, g);
    // The three conventions give the same numbers on both.
    NuscSample a = sparsedrive_sample(c), b = sparsedrive_sample(g);
    EXPECT_EQ(a.evaluated, b.evaluated);
    EXPECT_EQ(a.col, b.col);
    EXPECT_EQ(a.gt_col, b.gt_col);
    for (int t = 0; t < 6; ++t) EXPECT_NEAR(a.l2[t], b.l2[t], 1e-6);
    for (auto f : {&vad_sample, &stp3_sample}) {
      NuscGridSample x = f(c), y = f(g);
      EXPECT_EQ(x.evaluated, y.evaluated);
      EXPECT_EQ(x.agents, y.agents);
      EXPECT_EQ(x.occupied, y.occupied);
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(x.l2[k], y.l2[k], 1e-6);
        EXPECT_EQ(x.col[k], y.col[k]);
        EXPECT_EQ(x.center_col[k], y.center_col[k]);
      }
    }
    sd_eval += a.evaluated;
    stp3_eval += stp3_sample(c).evaluated;
    for (int t = 0; t < 6; ++t) collisions += a.col[t];
    ++files;
  }
  EXPECT_EQ(files, 26);      // 13 keyframes x (expert, shifted)
  EXPECT_EQ(sd_eval, 6);     // scene-0061 keyframes 0-2 have a complete 3 s future (scene-0103 none)
  EXPECT_EQ(stp3_eval, 2);   // of which only keyframe 2 has 2 past keyframes
  EXPECT_GT(collisions, 0);  // the shifted plans hit the parked car the GT clears
}

TEST(NuscenesDataset, ExpertScoresZero) {
  auto src = fixture();
  std::vector<NuscSample> s;
  std::vector<NuscGridSample> v, p;
  for (auto& tok : src->tokens("train")) {
    scene::Scene sc = src->load(tok, false);
    NuscCase c = nusc_case_from_scene(sc, sc.lidar_future);
    s.push_back(sparsedrive_sample(c));
    v.push_back(vad_sample(c));
    p.push_back(stp3_sample(c));
  }
  NuscSummary a = summarize(s);
  EXPECT_EQ(a.evaluated_samples, 3);
  // Zero up to float32: the released evaluators store the GT as float32 per-step offsets and
  // cumulatively sum them, the prediction as float32 positions (eval/nuscenes.cpp).
  EXPECT_LT(a.l2_avg, 1e-6);
  EXPECT_EQ(a.col_avg, 0.0);
  for (auto& g : {summarize_grid(v), summarize_grid(p)}) {
    EXPECT_GT(g.evaluated_samples, 0);
    EXPECT_LT(g.l2_avg, 1e-6);
    EXPECT_EQ(g.col_avg, 0.0);
  }
}

TEST(NuscenesDataset, PlanInLidarFrame) {
  // A rear-axle plan maps to the lidar origin it carries: hand-computed for a plan standing still
  // (every pose = the origin): the lidar origin itself, (0, 0) in the current lidar frame.
  auto src = fixture();
  scene::Scene sc = src->load(src->tokens("train")[0], false);
  auto still = plan_in_lidar_frame(sc, std::vector<geom::Pose2>(8));
  for (auto& p : still) {
    EXPECT_NEAR(p.x, 0.0, 1e-12);
    EXPECT_NEAR(p.y, 0.0, 1e-12);
  }
  // 10 m straight ahead with heading 0: the lidar's x axis points to the right (yaw ~ -90 deg), so
  // this lands at lidar (x ~ 0, y ~ 10), off by the calibration's small tilt only.
  auto ahead = plan_in_lidar_frame(sc, std::vector<geom::Pose2>(6, geom::Pose2{10, 0, 0}));
  EXPECT_NEAR(ahead[0].y, 10.0, 0.01);
  EXPECT_NEAR(ahead[0].x, 0.0, 0.05);
  // The rear-axle expert plan approximates the exact 3-D GT within a few centimetres.
  auto ex = plan_in_lidar_frame(sc, sc.future_trajectory(8));
  for (int t = 0; t < 6; ++t) EXPECT_NEAR(std::hypot(ex[t].x - sc.lidar_future[t].x, ex[t].y - sc.lidar_future[t].y), 0.0, 0.05);
  EXPECT_THROW(plan_in_lidar_frame(sc, std::vector<geom::Pose2>(5)), Error);
  scene::Scene world;
  world.token = "w";
  EXPECT_THROW(nusc_case_from_scene(world, std::vector<geom::Vec2>(6)), Error);
}

std::string tmp(const std::string& name) {
  auto p = fs::temp_directory_path() / ("prix_nusc_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p.string();
}

TEST(NuscenesCli, EvalExpertAndConstantVelocity) {
  const std::string out = tmp("eval");
  const std::string data = "nuscenes:" + kRoot + ",version=v1.0-mini";
  auto r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data " + data +
                                     " --split mini_train --metric nuscenes --agent expert --out " + out + "/expert");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("SparseDrive (box-based"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("VAD (grid-based"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ST-P3 (grid-based"), std::string::npos) << r.out;
  json j = json::parse(read_file(out + "/expert/summary.json"));
  EXPECT_EQ(j["keyframes"], 9);
  EXPECT_EQ(j["split"], "mini_train");
  EXPECT_EQ(j["agent"], "expert");
  EXPECT_EQ(j["nuscenes"]["sparsedrive"]["evaluated_samples"], 3);
  EXPECT_LT(j["nuscenes"]["sparsedrive"]["L2_m"]["avg"].get<double>(), 1e-6);  // float32 offsets, see above
  EXPECT_EQ(j["nuscenes"]["sparsedrive"]["col_pct"]["avg"].get<double>(), 0.0);
  EXPECT_LT(j["nuscenes"]["vad"]["L2_m"]["avg"].get<double>(), 1e-6);
  EXPECT_EQ(j["nuscenes"]["stp3"]["col_pct"]["avg"].get<double>(), 0.0);

  r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data " + data +
                                " --split mini_train --metric nuscenes --agent constant-velocity --out " + out + "/cv");
  ASSERT_EQ(r.code, 0) << r.out;
  json c = json::parse(read_file(out + "/cv/summary.json"));
  // The same numbers as the library path on the same plans.
  auto src = fixture();
  std::vector<NuscSample> s;
  for (auto& tok : src->tokens("mini_train")) {
    scene::Scene sc = src->load(tok, false);
    s.push_back(sparsedrive_sample(nusc_case_from_scene(sc, plan_in_lidar_frame(sc, constant_velocity_trajectory(sc)))));
  }
  NuscSummary a = summarize(s);
  EXPECT_GT(a.l2_avg, 0.1);
  EXPECT_NEAR(c["nuscenes"]["sparsedrive"]["L2_m"]["avg"].get<double>(), a.l2_avg, 1e-12);
  EXPECT_NEAR(c["nuscenes"]["sparsedrive"]["col_pct"]["avg"].get<double>(), a.col_avg, 1e-12);

  // Bad input: one clear line, non-zero exit.
  r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data " + data +
                                " --split mini_train --metric nuscenes --agent pdm-closed --out " + out + "/x");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("needs --agent expert, constant-velocity"), std::string::npos) << r.out;
  r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data nuscenes:" + kRoot +
                                " --split val --metric nuscenes --agent expert --out " + out + "/y");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("add ,version=v1.0-mini"), std::string::npos) << r.out;
  fs::remove_all(out);
}

TEST(NuscenesCli, TrainAndScoreACheckpoint) {
  // prix-tiny with the nuScenes layout (576 = 6 x 96 wide): trains on mini_train, then plans and
  // scores it (the checkpoint agent of the nuScenes eval path).
  const std::string out = tmp("ckpt");
  fs::create_directories(out);
  std::string cfg = read_file(std::string(PRIX_SOURCE_DIR) + "/configs/model/prix-tiny.yaml");
  cfg.replace(cfg.find("name: prix-tiny"), 15, "name: prix-tiny-nusc");
  cfg.replace(cfg.find("image_w: 512"), 12, "image_w: 576");
  cfg.replace(cfg.find("cart_pool_w: 16"), 15, "cart_pool_w: 18");
  const std::string data = "nuscenes:" + kRoot + ",version=v1.0-mini";
  // prix-tiny samples its planner grid through the NAVSIM front rig (planner_grid_sampling:
  // camera), which the six-view panorama does not have: refused in one line, not trained wrongly.
  write_file_atomic(out + "/camera.yaml", cfg);
  auto r = test_support::run_command(std::string(PRIX_BINARY) + " train --model " + out + "/camera.yaml --train " +
                                     PRIX_SOURCE_DIR + "/configs/train/tiny.yaml --data " + data +
                                     " --train-split mini_train --val-split mini_val --epochs 2 --threads 2 --out " + out + "/refused");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("no cam_f0"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out + "/refused/checkpoints/final.safetensors"));
  cfg.replace(cfg.find("planner_grid_sampling: camera"), 29, "planner_grid_sampling: metric");
  write_file_atomic(out + "/model.yaml", cfg);
  r = test_support::run_command(std::string(PRIX_BINARY) + " train --model " + out + "/model.yaml --train " +
                                     PRIX_SOURCE_DIR + "/configs/train/tiny.yaml --data " + data +
                                     " --train-split mini_train --val-split mini_val --epochs 2 --threads 2 --out " + out + "/run");
  ASSERT_EQ(r.code, 0) << r.out;
  r = test_support::run_command(std::string(PRIX_BINARY) + " eval --data " + data +
                                " --split mini_train --metric nuscenes --no-progress --threads 2 --agent checkpoint:" + out +
                                "/run/checkpoints/final.safetensors --out " + out + "/eval");
  ASSERT_EQ(r.code, 0) << r.out;
  json j = json::parse(read_file(out + "/eval/summary.json"));
  EXPECT_EQ(j["nuscenes"]["sparsedrive"]["evaluated_samples"], 3);
  const double l2 = j["nuscenes"]["sparsedrive"]["L2_m"]["avg"].get<double>();
  EXPECT_TRUE(std::isfinite(l2) && l2 > 0) << l2;
  fs::remove_all(out);
}

TEST(NuscenesCli, ConvertRoundTrips) {
  const std::string out = tmp("convert");
  auto r = test_support::run_command(std::string(PRIX_BINARY) + " convert nuscenes --root " + kRoot +
                                     " --version v1.0-mini --no-progress --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  auto src = fixture();
  scene::FolderSource folder(out);
  EXPECT_EQ(folder.splits(), (std::vector<std::string>{"mini_train", "mini_val", "train", "val"}));
  for (auto& sp : src->splits()) {
    ASSERT_EQ(folder.tokens(sp), src->tokens(sp)) << sp;
    for (auto& tok : src->tokens(sp)) {
      scene::Scene a = src->load(tok, false), b = folder.load(tok, false);
      EXPECT_EQ(b.future_mask, a.future_mask);
      EXPECT_EQ(b.can_status, a.can_status);
      EXPECT_EQ(b.has_can, a.has_can);
      EXPECT_EQ(b.command, a.command);
      ASSERT_EQ(b.cameras.size(), 6u);
      EXPECT_EQ(b.cameras[0].image_path, out + "/scenes/" + tok + "/CAM_FRONT.jpg");
      // Same metric cases from both.
      expect_same_case(nusc_case_from_scene(b, b.lidar_future), nusc_case_from_scene(a, a.lidar_future));
    }
  }
  scene::Scene img = folder.load(src->tokens("val")[0], true);
  EXPECT_EQ(img.cameras[3].image_rgb.size(), 1600u * 900u * 3u);
  json m = json::parse(read_file(out + "/manifest.json"));
  EXPECT_EQ(m["scenes"], 13);
  EXPECT_EQ(m["splits"]["mini_val"], 4);
  EXPECT_EQ(m["source"]["kind"], "nuscenes");
  // A missing image is named.
  fs::path bad = tmp("badroot");
  fs::copy(kRoot, bad, fs::copy_options::recursive);
  scene::Scene s0 = src->load(src->tokens("val")[2], false);
  const std::string rel = s0.cameras[1].image_path.substr(kRoot.size());
  fs::remove(bad.string() + rel);
  r = test_support::run_command(std::string(PRIX_BINARY) + " convert nuscenes --root " + bad.string() +
                                " --version v1.0-mini --no-progress --out " + out + "2");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find(bad.string() + rel + ": missing image of CAM_FRONT_RIGHT"), std::string::npos) << r.out;
  fs::remove_all(out);
  fs::remove_all(out + "2");
  fs::remove_all(bad);
}

}  // namespace
