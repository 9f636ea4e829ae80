// prix.Source, prix.Scene, prix.Camera: scenes of any `--data SPEC` source with their fields as
// NumPy arrays. Arrays that mirror contiguous memory of the Scene (ego states, route, camera
// images, calibration, a carried trajectory) are read-only views with the Scene as their base;
// derived ones (ego-frame history / future, agents, status) are fresh arrays.
#include <cmath>
#include <cstddef>
#include <filesystem>

#include "common.h"
#include "prix/core/error.h"
#include "prix/data/features.h"
#include "prix/data/source_spec.h"
#include "prix/eval/cases.h"
#include "prix/geom/se2.h"
#include "prix/scene/scene_json.h"
#include "prix/world/render.h"

namespace prix::py {
namespace {
namespace fs = std::filesystem;

static_assert(std::is_standard_layout<scene::EgoState>::value, "EgoState views need a standard layout");
static_assert(offsetof(scene::EgoState, rear_axle) == 0 && offsetof(scene::EgoState, vx) == 3 * sizeof(double) &&
                  offsetof(scene::EgoState, ay) == 6 * sizeof(double) && offsetof(scene::EgoState, time_us) == 7 * sizeof(double),
              "EgoState is viewed as x, y, heading, vx, vy, ax, ay (doubles) then time_us");
static_assert(sizeof(geom::Pose2) == 3 * sizeof(double) && sizeof(geom::Vec2) == 2 * sizeof(double), "Pose2 / Vec2 are packed doubles");

// A camera of a scene (index into scene->cameras); the scene handle keeps it alive.
struct CameraView {
  SceneHandlePtr h;
  size_t index = 0;
  const scene::Camera& cam() const { return h->scene->cameras.at(index); }
};

template <class T>
pyb::array view(const SceneHandlePtr& h, const T* data, std::vector<pyb::ssize_t> shape, std::vector<pyb::ssize_t> strides) {
  static const T zero{};
  pyb::array a(pyb::dtype::of<T>(), std::move(shape), std::move(strides), data ? data : &zero, pyb::cast(h));
  make_readonly(a);
  return a;
}

pyb::array_t<double> poses_array(const std::vector<geom::Pose2>& p) {
  pyb::array_t<double> a({(pyb::ssize_t)p.size(), (pyb::ssize_t)3});
  auto r = a.mutable_unchecked<2>();
  for (size_t i = 0; i < p.size(); ++i) r(i, 0) = p[i].x, r(i, 1) = p[i].y, r(i, 2) = p[i].heading;
  return a;
}

pyb::array pose_view(const SceneHandlePtr& h, const std::vector<geom::Pose2>& p) {
  return view<double>(h, p.empty() ? nullptr : &p[0].x, {(pyb::ssize_t)p.size(), 3}, {(pyb::ssize_t)sizeof(geom::Pose2), sizeof(double)});
}
pyb::array vec2_view(const SceneHandlePtr& h, const std::vector<geom::Vec2>& p) {
  return view<double>(h, p.empty() ? nullptr : &p[0].x, {(pyb::ssize_t)p.size(), 2}, {(pyb::ssize_t)sizeof(geom::Vec2), sizeof(double)});
}

const char* command_name(scene::DrivingCommand c) {
  switch (c) {
    case scene::DrivingCommand::Left: return "left";
    case scene::DrivingCommand::Straight: return "straight";
    case scene::DrivingCommand::Right: return "right";
    default: return "unknown";
  }
}

pyb::dict agents_dict(const scene::AgentFrame& f) {
  const size_t n = f.agents.size();
  pyb::array_t<double> box({(pyb::ssize_t)n, (pyb::ssize_t)5}), vel({(pyb::ssize_t)n, (pyb::ssize_t)2}), height((pyb::ssize_t)n);
  auto b = box.mutable_unchecked<2>();
  auto v = vel.mutable_unchecked<2>();
  auto hh = height.mutable_unchecked<1>();
  pyb::list tokens, types, categories;
  for (size_t i = 0; i < n; ++i) {
    const auto& a = f.agents[i];
    b(i, 0) = a.box.center.x, b(i, 1) = a.box.center.y, b(i, 2) = a.box.center.heading, b(i, 3) = a.box.length, b(i, 4) = a.box.width;
    v(i, 0) = a.vx, v(i, 1) = a.vy;
    hh(i) = a.height;
    tokens.append(a.token);
    types.append(scene::agent_type_name(a.type));
    categories.append(a.category);
  }
  pyb::dict d;
  d["t_s"] = f.t_s;
  d["token"] = tokens;
  d["type"] = types;
  d["category"] = categories;
  d["box"] = box;        // x, y, heading, length, width (global, box centre)
  d["velocity"] = vel;   // vx, vy (global)
  d["height"] = height;
  return d;
}

// The three front views as a Scene the feature builders take (`prix plan --images`): the nominal
// rig at the images' size.
scene::Scene scene_of_images(const pyb::handle& images) {
  if (!pyb::isinstance<pyb::sequence>(images) || pyb::isinstance<pyb::str>(images) || pyb::len(images) != 3)
    throw Error("images: give the three front views [cam_l0, cam_f0, cam_r0], each an HxWx3 uint8 RGB array");
  auto seq = pyb::reinterpret_borrow<pyb::sequence>(images);
  scene::Scene s;
  s.token = "plan";
  const char* names[3] = {"cam_l0", "cam_f0", "cam_r0"};
  for (int i = 0; i < 3; ++i) {
    const std::string what = std::string("images[") + std::to_string(i) + "] (" + names[i] + ")";
    pyb::array a = checked_array(seq[i], what, pyb::dtype::of<uint8_t>(), 3, 3);
    const int h = (int)a.shape(0), w = (int)a.shape(1);
    if (a.shape(2) != 3) throw Error(what + ": must be HxWx3 RGB, got " + std::to_string(a.shape(2)) + " channels");
    if (w < 160 || std::abs(w * 9 - h * 16) > w / 50)
      throw Error(what + ": image is " + std::to_string(w) + "x" + std::to_string(h) +
                  ", the camera rig needs 16:9 views (1920x1080 or a scaled copy, at least 160x90)");
    if (i > 0 && (w != s.cameras[0].width || h != s.cameras[0].height)) throw Error(what + ": all three views must have the same size");
    scene::Camera c;
    for (auto& k : world::make_camera_rig(w, h))
      if (k.name == names[i]) c = k;
    const uint8_t* p = static_cast<const uint8_t*>(a.data());
    c.image_rgb.assign(p, p + (size_t)w * h * 3);
    s.cameras.push_back(std::move(c));
  }
  return s;
}

pyb::array_t<float> chw_array(const std::vector<float>& v, int h, int w) {
  pyb::array_t<float> a({(pyb::ssize_t)3, (pyb::ssize_t)h, (pyb::ssize_t)w});
  std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(float));
  return a;
}
pyb::array_t<uint8_t> hwc_array(const std::vector<uint8_t>& v, int h, int w) {
  pyb::array_t<uint8_t> a({(pyb::ssize_t)h, (pyb::ssize_t)w, (pyb::ssize_t)3});
  std::memcpy(a.mutable_data(), v.data(), v.size());
  return a;
}

void check_size(int width, int height) {
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    throw Error("feature size " + std::to_string(width) + "x" + std::to_string(height) + " out of range (16..8192 pixels)");
}

std::vector<eval::NavsimCase> read_cases(const std::string& path) {
  std::vector<std::string> files;
  if (fs::is_directory(path)) {  // the files `prix eval --cases DIR` reads
    for (auto& e : fs::directory_iterator(path)) {
      auto ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".json" || ext == ".jsonl") && eval::case_file_format(e.path().string()) == "navsim-case/1")
        files.push_back(e.path().string());
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) throw Error(path + ": no navsim-case/1 files");
  } else {
    if (!fs::exists(path)) throw FileError(path, "no such file or folder");
    files.push_back(path);
  }
  std::vector<eval::NavsimCase> out;
  for (auto& f : files)
    for (auto& c : eval::read_navsim_cases(f)) out.push_back(std::move(c));
  return out;
}
}  // namespace

pyb::object wrap_scene(std::shared_ptr<const scene::Scene> s) { return pyb::cast(std::make_shared<SceneHandle>(std::move(s))); }

SceneHandlePtr scene_of(const pyb::handle& obj, const std::string& what) {
  if (!pyb::isinstance<SceneHandle>(obj))
    throw Error(what + ": expected a prix.Scene, got " + pyb::str(pyb::type::of(obj).attr("__name__")).cast<std::string>());
  return obj.cast<SceneHandlePtr>();
}

void bind_scene(pyb::module_& m) {
  pyb::class_<CameraView>(m, "Camera", "One camera of a scene: calibration and (when loaded) its RGB image.")
      .def_property_readonly("name", [](const CameraView& c) { return c.cam().name; })
      .def_property_readonly("width", [](const CameraView& c) { return c.cam().width; })
      .def_property_readonly("height", [](const CameraView& c) { return c.cam().height; })
      .def_property_readonly("image_path", [](const CameraView& c) { return c.cam().image_path; })
      .def_property_readonly("intrinsics", [](const CameraView& c) {
        const auto& k = c.cam();
        pyb::array_t<double> a({(pyb::ssize_t)3, (pyb::ssize_t)3});
        double v[9] = {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1};
        std::memcpy(a.mutable_data(), v, sizeof v);
        return a;
      }, "[3, 3] K (pixels)")
      .def_property_readonly("rotation", [](const CameraView& c) {
        return view<double>(c.h, c.cam().rotation, {3, 3}, {3 * sizeof(double), sizeof(double)});
      }, "[3, 3] sensor -> ego (rear axle) rotation; camera axes x right, y down, z forward")
      .def_property_readonly("translation", [](const CameraView& c) {
        return view<double>(c.h, c.cam().translation, {3}, {sizeof(double)});
      }, "[3] sensor -> ego (rear axle) translation, m")
      .def_property_readonly("image", [](const CameraView& c) -> pyb::object {
        const auto& k = c.cam();
        if (k.image_rgb.empty() || k.image_rgb.size() != (size_t)k.width * k.height * 3) return pyb::none();
        return view<uint8_t>(c.h, k.image_rgb.data(), {k.height, k.width, 3}, {(pyb::ssize_t)k.width * 3, 3, 1});
      }, "HxWx3 uint8 RGB (read-only view), None when the scene was loaded without images")
      .def("__repr__", [](const CameraView& c) {
        return "<prix.Camera " + c.cam().name + " " + std::to_string(c.cam().width) + "x" + std::to_string(c.cam().height) +
               (c.cam().image_rgb.empty() ? " (no image)>" : ">");
      });

  pyb::class_<SceneHandle, SceneHandlePtr>(m, "Scene",
      "One planning moment (map, ego states, agents, route, command, cameras). Global frame: metres, radians, rear-axle ego poses.")
      .def_property_readonly("token", [](const SceneHandle& h) { return h.scene->token; })
      .def_property_readonly("log_name", [](const SceneHandle& h) { return h.scene->log_name; })
      .def_property_readonly("scenario", [](const SceneHandle& h) { return h.scene->scenario; })
      .def_property_readonly("weather", [](const SceneHandle& h) { return h.scene->weather; })
      .def_property_readonly("current_index", [](const SceneHandle& h) { return h.scene->current_index; })
      .def_property_readonly("frame_interval_s", [](const SceneHandle& h) { return h.scene->frame_interval_s; })
      .def_property_readonly("agent_rate_hz", [](const SceneHandle& h) { return h.scene->agent_rate_hz; })
      .def_property_readonly("command", [](const SceneHandle& h) { return static_cast<int>(h.scene->command); },
                             "driving command: 0 left, 1 straight, 2 right, 3 unknown (NAVSIM's one-hot order)")
      .def_property_readonly("command_name", [](const SceneHandle& h) { return command_name(h.scene->command); })
      .def_property_readonly("ego", [](const SceneHandlePtr& h) {
        const auto& e = h->scene->ego;
        return view<double>(h, e.empty() ? nullptr : &e[0].rear_axle.x, {(pyb::ssize_t)e.size(), 7},
                            {(pyb::ssize_t)sizeof(scene::EgoState), sizeof(double)});
      }, "[N, 7] float64 view: x, y, heading (global rear axle), vx, vy, ax, ay (ego frame) of every frame; current = ego[current_index]")
      .def_property_readonly("ego_time_us", [](const SceneHandlePtr& h) {
        const auto& e = h->scene->ego;
        return view<int64_t>(h, e.empty() ? nullptr : &e[0].time_us, {(pyb::ssize_t)e.size()}, {(pyb::ssize_t)sizeof(scene::EgoState)});
      }, "[N] int64 view: timestamps (us)")
      .def_property_readonly("history", [](const SceneHandle& h) {
        const auto& s = *h.scene;
        std::vector<geom::Pose2> p;
        for (int i = 0; i <= s.current_index && i < (int)s.ego.size(); ++i) p.push_back(geom::to_local(s.current().rear_axle, s.ego[i].rear_axle));
        return poses_array(p);
      }, "[current_index + 1, 3] past and current rear-axle poses in the current ego frame (NAVSIM's ego_statuses[].ego_pose)")
      .def_property_readonly("future", [](const SceneHandle& h) {
        const auto& s = *h.scene;
        std::vector<geom::Pose2> p;
        for (size_t i = s.current_index + 1; i < s.ego.size(); ++i) p.push_back(geom::to_local(s.current().rear_axle, s.ego[i].rear_axle));
        return poses_array(p);
      }, "[F, 3] logged future rear-axle poses in the current ego frame (every logged future frame)")
      .def("future_trajectory", [](const SceneHandle& h, int num_poses) { return poses_array(h.scene->future_trajectory(num_poses)); },
           pyb::arg("num_poses") = 8, "the expert's trajectory: [num_poses, 3] (NAVSIM get_future_trajectory); prix.Error if the log is shorter")
      .def_property_readonly("status", [](const SceneHandle& h) {
        const auto st = data::status_feature(*h.scene);
        pyb::array_t<float> a((pyb::ssize_t)8);
        std::memcpy(a.mutable_data(), st.data(), sizeof(float) * 8);
        return a;
      }, "[8] float32: driving command one-hot (left, straight, right, unknown), vx, vy, ax, ay (ego frame), as the model reads it")
      .def_property_readonly("agent_times", [](const SceneHandle& h) {
        pyb::array_t<double> a((pyb::ssize_t)h.scene->agent_frames.size());
        for (size_t i = 0; i < h.scene->agent_frames.size(); ++i) a.mutable_at(i) = h.scene->agent_frames[i].t_s;
        return a;
      }, "[F] times (s, relative to the current frame) of the agent frames")
      .def("agents", [](const SceneHandle& h, double t_s) -> pyb::object {
        const scene::AgentFrame* f = h.scene->agents_at(t_s);
        if (!f) return agents_dict(scene::AgentFrame{});
        return agents_dict(*f);
      }, pyb::arg("t_s") = 0.0, "the agent frame nearest t_s: dict of token, type, category (lists), box [M, 5] (x, y, heading, length, width), velocity [M, 2], height [M] (global)")
      .def_property_readonly("route", [](const SceneHandlePtr& h) { return vec2_view(h, h->scene->route_centerline); },
                             "[N, 2] float64 view: the route centreline (global)")
      .def_property_readonly("route_roadblock_ids", [](const SceneHandle& h) { return h.scene->route_roadblock_ids; })
      .def_property_readonly("traffic_lights", [](const SceneHandle& h) {
        const auto& s = *h.scene;
        pyb::dict d;
        const std::vector<scene::TrafficLight>* f = nullptr;
        if ((int)s.traffic_lights.size() > s.current_index) f = &s.traffic_lights[s.current_index];
        else if (s.traffic_lights.size() == 1) f = &s.traffic_lights[0];
        if (f)
          for (auto& l : *f) d[pyb::str(l.lane_connector_id)] = l.red;
        return d;
      }, "{lane connector id: red} of the current frame")
      .def("lanes", [](const SceneHandlePtr& h) {
        pyb::list out;
        auto add = [&](const std::string& id, const std::string& group, const geom::Polyline& c, const geom::Polyline& l,
                       const geom::Polyline& r, const std::optional<double>& lim, bool connector) {
          pyb::dict d;
          d["id"] = id, d["roadblock_id"] = group, d["connector"] = connector;
          d["centerline"] = vec2_view(h, c), d["left_boundary"] = vec2_view(h, l), d["right_boundary"] = vec2_view(h, r);
          d["speed_limit_mps"] = lim ? pyb::object(pyb::float_(*lim)) : pyb::object(pyb::none());
          out.append(d);
        };
        for (auto& l : h->scene->map.lanes) add(l.id, l.roadblock_id, l.centerline, l.left_boundary, l.right_boundary, l.speed_limit_mps, false);
        for (auto& l : h->scene->map.lane_connectors)
          add(l.id, l.roadblock_connector_id, l.centerline, l.left_boundary, l.right_boundary, l.speed_limit_mps, true);
        return out;
      }, "lanes and lane connectors: dicts with id, roadblock_id, connector, centerline / left_boundary / right_boundary ([N, 2] views), speed_limit_mps")
      .def_property_readonly("map_name", [](const SceneHandle& h) { return h.scene->map.name; })
      .def_property_readonly("cameras", [](const SceneHandlePtr& h) {
        std::vector<CameraView> v;
        for (size_t i = 0; i < h->scene->cameras.size(); ++i) v.push_back({h, i});
        return v;
      })
      .def_property_readonly("images", [](const SceneHandlePtr& h) {
        pyb::dict d;
        for (size_t i = 0; i < h->scene->cameras.size(); ++i) d[pyb::str(h->scene->cameras[i].name)] = pyb::cast(CameraView{h, i}).attr("image");
        return d;
      }, "{camera name: HxWx3 uint8 view or None}")
      .def_property_readonly("trajectory", [](const SceneHandlePtr& h) -> pyb::object {
        if (h->scene->trajectory.empty()) return pyb::none();
        return pose_view(h, h->scene->trajectory);
      }, "[N, 3] float64 view of the trajectory the source carries (golden cases), else None")
      .def_property_readonly("trajectory_interval_s", [](const SceneHandle& h) { return h.scene->trajectory_interval_s; })
      .def_property_readonly("previous_frame", [](const SceneHandle& h) -> pyb::object {
        if (!h.scene->previous_frame) return pyb::none();
        return wrap_scene(h.scene->previous_frame);
      }, "the frame 0.5 s earlier that a golden v2.2 case carries (EC), else None")
      .def("stitched", [](const SceneHandle& h, int width, int height) {
        check_size(width, height);
        std::vector<uint8_t> v;
        {
          pyb::gil_scoped_release nogil;
          v = data::stitched_camera(*h.scene, width, height);
        }
        return hwc_array(v, height, width);
      }, pyb::arg("width") = 1024, pyb::arg("height") = 256, "the stitched l0 | f0 | r0 camera input, HxWx3 uint8 (needs images)")
      .def("camera_feature", [](const SceneHandle& h, int width, int height, bool three_only) {
        check_size(width, height);
        data::FeatureSpec spec;
        spec.image_width = width, spec.image_height = height, spec.three_camera_stitch_only = three_only;
        std::vector<float> v;
        {
          pyb::gil_scoped_release nogil;
          v = data::camera_feature(*h.scene, spec);
        }
        return chw_array(v, height, width);
      }, pyb::arg("width") = 1024, pyb::arg("height") = 256, pyb::arg("three_camera_stitch_only") = false,
         "the model's camera input [3, H, W] float32 RGB in [0, 1] (needs images)")
      .def("to_json", [](const SceneHandle& h, int indent) { return scene::scene_to_json(*h.scene, indent); }, pyb::arg("indent") = -1,
           "the scene as the dataset folder's scene.json holds it (docs/dataset-format.md)")
      .def_static("from_json", [](const std::string& text, const std::string& source) {
        return wrap_scene(std::make_shared<const scene::Scene>(scene::scene_from_json(text, source)));
      }, pyb::arg("text"), pyb::arg("source") = "<json>")
      .def("__repr__", [](const SceneHandle& h) {
        return "<prix.Scene " + h.scene->token + (h.scene->scenario.empty() ? "" : " (" + h.scene->scenario + ")") + ">";
      });

  pyb::class_<SourceHandle>(m, "Source", "Scenes from a --data SPEC: world:DIR (or DIR), navsim:ROOT,..., nuscenes:ROOT[,version=...]")
      .def(pyb::init([](const std::string& spec) {
             pyb::gil_scoped_release nogil;
             return SourceHandle{data::open_scene_source(spec)};
           }), pyb::arg("spec"))
      .def_property_readonly("name", [](const SourceHandle& s) { return s.source->name(); })
      .def("splits", [](const SourceHandle& s) { return s.source->splits(); })
      .def("tokens", [](const SourceHandle& s, const std::string& split) {
        pyb::gil_scoped_release nogil;
        return s.source->tokens(split);
      }, pyb::arg("split"))
      .def("has", [](const SourceHandle& s, const std::string& token) { return s.source->has(token); }, pyb::arg("token"))
      .def("__contains__", [](const SourceHandle& s, const std::string& token) { return s.source->has(token); })
      .def("scene", [](const SourceHandle& s, const std::string& token, bool images) {
        std::shared_ptr<const scene::Scene> sc;
        {
          pyb::gil_scoped_release nogil;
          if (!s.source->has(token)) throw Error(s.source->name() + " has no scene '" + token + "'");
          sc = std::make_shared<const scene::Scene>(s.source->load(token, images));
        }
        return wrap_scene(std::move(sc));
      }, pyb::arg("token"), pyb::arg("images") = true, "one scene; images=False skips decoding the cameras (scoring needs none)")
      .def("two_stage_groups", [](const SourceHandle& s, const std::string& split) {
        pyb::list out;
        for (auto& g : s.source->two_stage_groups(split)) {
          pyb::dict d;
          d["orig"] = g.orig, d["prev"] = g.prev, d["followups"] = g.followups;
          out.append(d);
        }
        return out;
      }, pyb::arg("split"))
      .def("__repr__", [](const SourceHandle& s) { return "<prix.Source " + s.source->name() + ">"; });

  m.def("read_cases", [](const std::string& path) {
    std::vector<eval::NavsimCase> cases;
    {
      pyb::gil_scoped_release nogil;
      cases = read_cases(path);
    }
    pyb::list out;
    for (auto& c : cases) out.append(wrap_scene(std::make_shared<const scene::Scene>(std::move(c.scene))));
    return out;
  }, pyb::arg("path"), "golden NAVSIM scoring cases (navsim-case/1: a file, or a folder as `prix eval --cases` reads it) as Scenes carrying their trajectory");

  m.def("_images_feature", [](const pyb::object& images, int width, int height, bool three_only) {
    check_size(width, height);
    scene::Scene s = scene_of_images(images);
    data::FeatureSpec spec;
    spec.image_width = width, spec.image_height = height, spec.three_camera_stitch_only = three_only;
    std::vector<float> v;
    {
      pyb::gil_scoped_release nogil;
      v = data::camera_feature(s, spec);
    }
    return chw_array(v, height, width);
  }, pyb::arg("images"), pyb::arg("width"), pyb::arg("height"), pyb::arg("three_camera_stitch_only") = false);
  m.def("stitch", [](const pyb::object& images, int width, int height) {
    check_size(width, height);
    scene::Scene s = scene_of_images(images);
    std::vector<uint8_t> v;
    {
      pyb::gil_scoped_release nogil;
      v = data::stitched_camera(s, width, height);
    }
    return hwc_array(v, height, width);
  }, pyb::arg("images"), pyb::arg("width") = 1024, pyb::arg("height") = 256,
     "[cam_l0, cam_f0, cam_r0] HxWx3 uint8 views -> the stitched camera input (crop / stitch / resize as the model's builder)");
}

}  // namespace prix::py
