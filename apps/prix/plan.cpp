// `prix plan`: one frame in (three camera images + ego status, or a scene of any source), one
// trajectory out; or the same three images with several statuses, planned as one batch (a probe
// of what the planner reads from the status: bench/status_probe.sh).
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "common.h"
#include "prix/data/status_layout.h"
#include "prix/scene/front_rig.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/image_io.h"
#include "prix/core/log.h"
#include "prix/data/builders.h"
#include "prix/data/source_spec.h"
#include "prix/infer/batch_predict.h"
#include "prix/infer/planner.h"
#include "prix/viz/bev.h"
#include "prix/viz/camera_overlay.h"
#include "prix/viz/png.h"
#include "prix/world/render.h"
#include "verb.h"

namespace {
struct Opts {
  std::string checkpoint, model, out, picture, noise = "zero", data, scene;
  std::vector<std::string> images, statuses;
  int threads = 0;
  int denoising_steps = 2;
  uint64_t seed = 0;
};

prix::scene::Camera load_view(const std::string& path, const std::string& name) {
  prix::RgbImage img = prix::read_image_rgb(path);  // strict: a corrupt JPEG is an error naming the file
  // The rig is 16:9 (nuPlan 1920x1080 or a scaled copy): anything else would crop the wrong way.
  if (img.width < 160 || std::abs(img.width * 9 - img.height * 16) > img.width / 50)
    throw prix::FileError(path, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                    ", the camera rig needs 16:9 views (1920x1080 or a scaled copy, at least 160x90)");
  auto cams = prix::world::make_camera_rig(img.width, img.height);
  prix::scene::Camera c;
  for (auto& k : cams)
    if (k.name == name) c = k;
  c.image_path = path;
  c.image_rgb = std::move(img.rgb);
  return c;
}

std::vector<double> parse_status(const std::string& s) {
  std::istringstream in(s);
  std::vector<double> v;
  std::string tok;
  while (in >> tok) {
    char* end = nullptr;
    double x = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end) throw prix::Error("--status: '" + tok + "' is not a number");
    if (!std::isfinite(x)) throw prix::Error("--status: value '" + tok + "' is not finite");
    // The model reads float32: 1e308 overflowed in LibTorch with a message that named no option.
    if (std::fabs(x) > 3.4e38) throw prix::Error("--status: value '" + tok + "' is out of range (beyond float32, the model's input)");
    v.push_back(x);
  }
  if (v.size() != 5)
    throw prix::Error("--status needs 5 numbers \"cmd vx vy ax ay\" (cmd 0 left, 1 straight, 2 right, 3 unknown), got " +
                      std::to_string(v.size()));
  if (v[0] != std::floor(v[0]) || v[0] < 0 || v[0] > 3) throw prix::Error("--status: cmd must be 0, 1, 2 or 3");
  return v;
}

// --images/--status or --data/--scene, never both halves; one --status with --picture.
void check_inputs(const Opts& o, bool from_scene) {
  using prix::Error;
  if (from_scene && (!o.images.empty() || !o.statuses.empty())) throw Error("give either --images and --status, or --data and --scene");
  if (from_scene && (o.data.empty() || o.scene.empty())) throw Error("--data and --scene go together");
  if (!from_scene && (o.images.empty() || o.statuses.empty()))
    throw Error("give --images CAM_L0 CAM_F0 CAM_R0 and --status \"cmd vx vy ax ay\", or --data SPEC and --scene TOKEN");
  if (o.statuses.size() > 1 && !o.picture.empty()) throw Error("--picture draws one plan: give one --status");
}

// The scene to plan: the source's (with its cameras and ego states), or the three images alone.
prix::scene::Scene load_plan_scene(const Opts& o, bool from_scene, std::string* source_name) {
  using namespace prix;
  scene::Scene s;
  if (from_scene) {
    const auto source = data::open_scene_source(o.data);
    *source_name = source->name();
    if (!source->has(o.scene)) throw Error("plan: " + *source_name + " has no scene '" + o.scene + "'");
    return source->load(o.scene, true);
  }
  s.token = "plan";
  for (int i = 0; i < 3; ++i) s.cameras.push_back(load_view(o.images[i], scene::front_rig::kMounts[i].name));
  for (int i = 1; i < 3; ++i)
    if (s.cameras[i].width != s.cameras[0].width || s.cameras[i].height != s.cameras[0].height)
      throw FileError(o.images[i], "all three views must have the same size");
  return s;
}

// The model's inputs, by the same builders as eval and training (SceneDataset): camera
// crop/stitch/resize and the 8-value status, so a scene planned here gets exactly the input the
// model was scored on. A scene's status is read back into `sts` ("cmd vx vy ax ay") for the JSON.
void model_inputs(const prix::scene::Scene& s, const prix::data::FeatureSpec& spec, const prix::model::ModelConfig& cfg,
                  bool from_scene, std::vector<std::vector<double>>& sts, torch::Tensor& cam, torch::Tensor& status) {
  using namespace prix;
  namespace sl = data::status_layout;
  if (from_scene) {
    const data::SceneFeatures f = data::build_features(s, spec);
    cam = f.camera.unsqueeze(0);
    status = f.status.unsqueeze(0);
    int cmd = 0;
    for (int i = 1; i < sl::kCommands; ++i)
      if (status[0][sl::kCommand + i].item<float>() > status[0][sl::kCommand + cmd].item<float>()) cmd = i;
    sts = {{double(cmd), status[0][sl::kVx].item<double>(), status[0][sl::kVy].item<double>(), status[0][sl::kAx].item<double>(),
            status[0][sl::kAy].item<double>()}};
    return;
  }
  // No ego states here: only the camera builder applies.
  const int64_t B = (int64_t)sts.size();
  cam = torch::from_blob(data::camera_feature(s, spec).data(), {1, 3, cfg.image_h, cfg.image_w}).clone().expand({B, -1, -1, -1}).contiguous();
  status = torch::zeros({B, sl::kSize});
  for (int64_t b = 0; b < B; ++b) {
    auto f = sl::make((int)sts[b][0], sts[b][1], sts[b][2], sts[b][3], sts[b][4]);
    status[b] = torch::from_blob(f.data(), {sl::kSize}, torch::kFloat32).clone();
  }
}

// Plan b of the batch into `out`: its status and poses (the first plan's poses also into *first).
void plan_json(const std::vector<double>& st, const torch::Tensor& trajectory, int64_t b, int num_poses,
               nlohmann::ordered_json& out, std::vector<prix::geom::Pose2>* first) {
  out["status"] = {{"command", (int)st[0]}, {"vx", st[1]}, {"vy", st[2]}, {"ax", st[3]}, {"ay", st[4]}};
  for (int i = 0; i < num_poses; ++i) {
    prix::geom::Pose2 p{trajectory[b][i][0].item<double>(), trajectory[b][i][1].item<double>(), trajectory[b][i][2].item<double>()};
    if (b == 0) first->push_back(p);
    out["poses"].push_back({{"t_s", 0.5 * (i + 1)}, {"x", p.x}, {"y", p.y}, {"heading", p.heading}});
  }
}

// --picture: the plan on the stitched camera view with a BEV inset of the plan alone.
void write_plan_picture(const std::string& path, const prix::scene::Scene& s, const std::vector<prix::geom::Pose2>& poses) {
  using namespace prix;
  cv::Mat bgr = viz::stitched_bgr(s, 1024, 256);
  viz::draw_trajectory_on_camera(bgr, s.cameras, poses, cv::Scalar(0, 220, 255), 2);
  viz::BevStyle style;
  style.width = 200, style.height = 240, style.px_per_m = 4.0, style.behind_m = 8.0, style.legend = false;
  scene::Scene bev_scene;
  scene::EgoState e;
  bev_scene.ego = {e, e, e, e};
  bev_scene.current_index = 3;
  cv::Mat inset = viz::draw_bev(bev_scene, style, {{poses, cv::Scalar(0, 220, 255), "plan", true}});
  cv::Mat canvas(256, 1024 + 200, CV_8UC3, cv::Scalar(30, 30, 30));
  bgr.copyTo(canvas(cv::Rect(0, 0, 1024, 256)));
  inset(cv::Rect(0, 0, 200, 240)).copyTo(canvas(cv::Rect(1024, 8, 200, 240)));
  viz::write_png(path, canvas);
}

int run_plan(const Opts& o) {
  using namespace prix;
  const bool from_scene = !o.data.empty() || !o.scene.empty();
  check_inputs(o, from_scene);
  std::vector<std::vector<double>> sts;  // one "cmd vx vy ax ay" per plan
  if (!from_scene)
    for (auto& t : o.statuses) sts.push_back(parse_status(t));
  std::string source_name;
  const scene::Scene s = load_plan_scene(o, from_scene, &source_name);
  infer::PlannerOptions po;
  po.threads = o.threads;
  po.noise = o.noise == "gaussian" ? model::NoiseMode::Gaussian : model::NoiseMode::Zero;
  po.denoising_steps = o.denoising_steps;
  torch::manual_seed(o.seed);
  infer::Planner planner(o.checkpoint, o.model.empty() ? "" : app::resolve_model_config(o.model), po);
  const auto& cfg = planner.config();
  torch::Tensor cam, status;
  model_inputs(s, infer::feature_spec_for(cfg), cfg, from_scene, sts, cam, status);
  for (auto& w : infer::status_warnings(status)) log_warn("plan: " + w);
  auto r = planner.plan(cam, status);
  nlohmann::ordered_json j;
  j["frame"] = "ego rear axle at t = 0: x forward, y left (m), heading counter-clockwise (rad)";
  j["model"] = cfg.name;
  j["checkpoint"] = o.checkpoint;
  if (from_scene) {
    j["data"] = source_name;
    j["scene"] = s.token;
  }
  j["noise"] = o.noise;
  j["denoising_steps"] = o.denoising_steps;
  std::vector<geom::Pose2> poses;  // the first plan's (the picture's)
  if (sts.size() == 1) {
    plan_json(sts[0], r.trajectory, 0, cfg.num_poses, j, &poses);
  } else {
    for (size_t b = 0; b < sts.size(); ++b) {
      nlohmann::ordered_json e;
      plan_json(sts[b], r.trajectory, (int64_t)b, cfg.num_poses, e, &poses);
      j["plans"].push_back(e);
    }
  }
  write_file_atomic(o.out, j.dump(2) + "\n");
  std::printf("wrote %s\n", o.out.c_str());
  if (!o.picture.empty()) {
    write_plan_picture(o.picture, s, poses);
    std::printf("wrote %s\n", o.picture.c_str());
  }
  return 0;
}

prix::app::Verb v("plan", prix::app::tensor_verb_help("plan"), [](CLI::App& sub) {
  auto o = std::make_shared<Opts>();
  sub.add_option("--checkpoint", o->checkpoint, "weights or checkpoint .safetensors (with model_config metadata)")->required();
  sub.add_option("--model", o->model, "model config, if the checkpoint carries none");
  sub.add_option("--images", o->images, "cam_l0 cam_f0 cam_r0 images (with --status)")->expected(3);
  sub.add_option("--status", o->statuses,
                 "\"cmd vx vy ax ay\": command 0-3, velocity and acceleration in the ego frame; give several "
                 "(--status \"...\" \"...\") to plan the same images with each, as one batch: --out then lists \"plans\"");
  sub.add_option("--data", o->data,
                 "instead of --images/--status: a scene source (world:DIR, a dataset folder, navsim:..., nuscenes:...) ...");
  sub.add_option("--scene", o->scene, "... and the token of the scene to plan (its cameras and ego status, as eval and training build them)");
  sub.add_option("--out", o->out, "trajectory JSON")->required();
  sub.add_option("--picture", o->picture, "PNG: trajectory on the stitched camera view with a BEV inset");
  prix::app::add_threads_option(sub, o->threads, "intra-op threads (default: all cores)");
  sub.add_option("--noise", o->noise, "zero (deterministic) | gaussian (official)")->check(CLI::IsMember({"zero", "gaussian"}));
  sub.add_option("--seed", o->seed, "seed for --noise gaussian");
  sub.add_option("--denoising-steps", o->denoising_steps,
                 "diffusion head: denoising steps (official 2: timesteps 10, 0; the paper ablates 1 / 2 / 4)")
      ->capture_default_str()->check(CLI::Range(1, 20));
  return std::function<int()>([o]() -> int { return run_plan(*o); });
});
}  // namespace
