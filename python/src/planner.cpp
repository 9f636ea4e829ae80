// `prix._planner`: the LibTorch half of the Python module (imported by prix.Planner and by the
// first `checkpoint:W` agent, never by `import prix`). It links prix_infer directly (as
// libprix_tensor.so does) rather than dlopen-ing libprix_tensor.so: the planner's tensors come
// back as NumPy arrays here, which that module's interface (agents and verbs only) cannot give.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <torch/types.h>
#include <torch/utils.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>

#include "prix/core/error.h"
#include "prix/infer/batch_predict.h"
#include "prix/infer/checkpoint_agent.h"
#include "prix/infer/planner.h"

namespace {
namespace pyb = pybind11;
using namespace prix;

struct PyPlanner {
  std::unique_ptr<infer::Planner> planner;
  data::FeatureSpec spec;
  std::string weights;
  std::mutex mutex;  // one forward at a time (the planner's modules are not re-entrant)
};

// float32 (or, for small inputs, float64 / a list, converted), C-contiguous, finite.
torch::Tensor float_tensor(const pyb::handle& obj, const std::string& what, bool allow_f64) {
  pyb::array a;
  if (pyb::isinstance<pyb::array>(obj)) {
    a = pyb::reinterpret_borrow<pyb::array>(obj);
  } else {
    try {
      a = pyb::module_::import("numpy").attr("asarray")(obj, "float32").cast<pyb::array>();
    } catch (pyb::error_already_set& e) {
      throw Error(what + ": not an array of numbers (" + std::string(e.what()) + ")");
    }
  }
  const bool f32 = a.dtype().is(pyb::dtype::of<float>()), f64 = a.dtype().is(pyb::dtype::of<double>());
  if (!f32 && !(allow_f64 && f64))
    throw Error(what + ": dtype must be float32" + std::string(allow_f64 ? " or float64" : "") + ", got " + pyb::str(pyb::object(a.dtype())).cast<std::string>());
  if (!(a.flags() & pyb::array::c_style)) throw Error(what + ": array is not C-contiguous (np.ascontiguousarray(...) gives a copy that is)");
  std::vector<int64_t> sizes(a.shape(), a.shape() + a.ndim());
  torch::Tensor t = torch::from_blob(const_cast<void*>(a.data()), sizes, f32 ? torch::kFloat32 : torch::kFloat64).to(torch::kFloat32).clone();
  if (!torch::isfinite(t).all().item<bool>()) throw Error(what + ": holds values that are not finite");
  return t;
}

template <class T>
pyb::array_t<T> to_numpy(const torch::Tensor& t0, bool drop_batch) {
  torch::Tensor t = t0.to(torch::kCPU).contiguous();
  if (drop_batch) t = t.squeeze(0).contiguous();
  std::vector<pyb::ssize_t> shape(t.sizes().begin(), t.sizes().end());
  pyb::array_t<T> a(shape);
  std::memcpy(a.mutable_data(), t.data_ptr(), t.numel() * sizeof(T));
  return a;
}
}  // namespace

PYBIND11_MODULE(_planner, m) {
  m.doc() = "prix's planner runtime (LibTorch); use prix.Planner";
  static pyb::object error = pyb::module_::import("prix._prix").attr("Error");
  pyb::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const pyb::builtin_exception&) {
      throw;
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const c10::Error& e) {
      PyErr_SetString(error.ptr(), e.what_without_backtrace());
    } catch (const std::exception& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  // prix._prix's `checkpoint:W` agents (eval/agent.h factory) come from here.
  m.attr("_checkpoint_agent_factory") =
      pyb::capsule(reinterpret_cast<void*>(&infer::make_checkpoint_agent), "prix.checkpoint_agent_factory");

  pyb::class_<PyPlanner>(m, "Planner")
      .def(pyb::init([](const std::string& weights, int threads, int denoising_steps, const std::string& noise, uint64_t seed,
                        const std::string& precision) {
             if (!std::filesystem::exists(weights)) throw FileError(weights, "no such file");
             if (noise != "zero" && noise != "gaussian") throw Error("noise '" + noise + "': use zero or gaussian");
             if (denoising_steps < 1 || denoising_steps > 20) throw Error("denoising_steps " + std::to_string(denoising_steps) + " out of range 1..20");
             if (threads < 0) throw Error("threads must be >= 0 (0 = all cores)");
             infer::PlannerOptions po;
             po.threads = threads;
             po.noise = noise == "gaussian" ? model::NoiseMode::Gaussian : model::NoiseMode::Zero;
             po.denoising_steps = denoising_steps;
             po.precision = precision;
             auto p = std::make_unique<PyPlanner>();
             p->weights = weights;
             {
               pyb::gil_scoped_release nogil;
               torch::manual_seed(seed);
               p->planner = std::make_unique<infer::Planner>(weights, "", po);
               p->spec = infer::feature_spec_for(p->planner->config());
             }
             return p;
           }),
           pyb::arg("checkpoint"), pyb::arg("threads") = 0, pyb::arg("denoising_steps") = 2, pyb::arg("noise") = "zero",
           pyb::arg("seed") = 0, pyb::arg("precision") = "fp32")
      .def_property_readonly("model", [](const PyPlanner& p) { return p.planner->config().name; })
      .def_property_readonly("image_width", [](const PyPlanner& p) { return p.spec.image_width; })
      .def_property_readonly("image_height", [](const PyPlanner& p) { return p.spec.image_height; })
      .def_property_readonly("three_camera_stitch_only", [](const PyPlanner& p) { return p.spec.three_camera_stitch_only; })
      .def_property_readonly("num_poses", [](const PyPlanner& p) { return p.planner->config().num_poses; })
      .def("plan", [](PyPlanner& p, const pyb::object& camera, const pyb::object& status) {
        torch::Tensor cam = float_tensor(camera, "camera", false);
        torch::Tensor st = float_tensor(status, "status", true);
        const int H = p.spec.image_height, W = p.spec.image_width;
        const bool batched = st.dim() == 2;
        if ((st.dim() != 1 && st.dim() != 2) || st.size(-1) != 8 || st.numel() == 0)
          throw Error("status: must have shape [8] or [B, 8] (command one-hot left/straight/right/unknown, vx, vy, ax, ay), got " +
                      std::string(c10::str(st.sizes())));
        if (st.dim() == 1) st = st.unsqueeze(0);
        const auto cam_sizes = c10::str(cam.sizes());
        if (cam.dim() == 3) cam = cam.unsqueeze(0);
        if (cam.dim() != 4 || cam.size(1) != 3 || cam.size(2) != H || cam.size(3) != W)
          throw Error("camera: must have shape [3, " + std::to_string(H) + ", " + std::to_string(W) + "] or [B, 3, " + std::to_string(H) +
                      ", " + std::to_string(W) + "] for this model, got " + cam_sizes);
        const int64_t B = st.size(0);
        if (cam.size(0) != B && cam.size(0) != 1)
          throw Error("camera: batch " + std::to_string(cam.size(0)) + " for " + std::to_string(B) + " status rows (give 1 or " + std::to_string(B) + ")");
        if (cam.size(0) != B) cam = cam.expand({B, -1, -1, -1}).contiguous();
        infer::PlanResult r;
        {
          pyb::gil_scoped_release nogil;
          std::lock_guard<std::mutex> lock(p.mutex);
          r = p.planner->plan(cam, st);
        }
        pyb::dict d;
        d["trajectory"] = to_numpy<float>(r.trajectory, !batched);
        if (r.modes.defined()) d["modes"] = to_numpy<float>(r.modes, !batched);
        if (r.scores.defined()) d["scores"] = to_numpy<float>(r.scores, !batched);
        return d;
      }, pyb::arg("camera"), pyb::arg("status"));
}
