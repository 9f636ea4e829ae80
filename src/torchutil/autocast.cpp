#include "prix/torchutil/autocast.h"

#include <ATen/autocast_mode.h>
#include <ATen/core/dispatch/Dispatcher.h>
#include <c10/core/impl/LocalDispatchKeySet.h>
#include <torch/library.h>

#include <mutex>

#include "prix/core/error.h"

namespace prix {
namespace {

// Boxed AutocastCPU kernel: every bf16/fp16 tensor argument to float32, then the op itself with
// autocast excluded (as torch's own fp32-policy kernels do).
void run_in_float32(const c10::OperatorHandle& op, torch::jit::Stack* stack) {
  const auto n = op.schema().arguments().size();
  for (size_t i = stack->size() - n; i < stack->size(); ++i) {
    c10::IValue& v = (*stack)[i];
    if (v.isTensor()) {
      v = upcast_half(v.toTensor());
    } else if (v.isTensorList()) {
      auto list = v.toTensorList();
      for (size_t k = 0; k < list.size(); ++k) list[k] = upcast_half(list[k]);
    }
  }
  c10::impl::ExcludeDispatchKeyGuard no_autocast(c10::DispatchKey::AutocastCPU);
  op.callBoxed(stack);
}

// Ops PRIX uses that LibTorch 1.13's CPU autocast does not cast (found running prix, prix-tiny,
// prix-mlp and ego-status-mlp under bf16; tests/torchutil/test_autocast.cpp, tests/infer).
const char* const kFloat32Ops[] = {"aten::layer_norm"};

std::once_flag g_registered;
std::unique_ptr<torch::Library> g_lib;

void register_cpu_float32_ops() {
  std::call_once(g_registered, [] {
    g_lib = std::make_unique<torch::Library>(torch::Library::IMPL, "aten", c10::DispatchKey::AutocastCPU, __FILE__,
                                             __LINE__);
    for (const char* name : kFloat32Ops)
      g_lib->impl(name, torch::CppFunction::makeFromBoxedFunction<&run_in_float32>());
  });
}

}  // namespace

at::Tensor upcast_half(const at::Tensor& t) {
  const bool half = t.defined() && (t.scalar_type() == at::kBFloat16 || t.scalar_type() == at::kHalf);
  return half ? t.to(at::kFloat) : t;
}

AutocastScope::AutocastScope(const c10::Device& device, const std::string& precision) {
  if (precision == "fp32") return;
  if (precision != "bf16" && precision != "fp16")
    throw Error("unknown precision '" + precision + "' (valid: fp32, bf16, fp16)");
  cuda_ = device.is_cuda();
  if (precision == "fp16" && !cuda_) throw Error("precision fp16 needs a CUDA device (use bf16 on CPU)");
  const at::ScalarType dt = precision == "fp16" ? at::kHalf : at::kBFloat16;
  if (cuda_) {
    prev_enabled_ = at::autocast::is_enabled();
    prev_dtype_ = (int)at::autocast::get_autocast_gpu_dtype();
    at::autocast::set_enabled(true);
    at::autocast::set_autocast_gpu_dtype(dt);
  } else {
    register_cpu_float32_ops();
    prev_enabled_ = at::autocast::is_cpu_enabled();
    prev_dtype_ = (int)at::autocast::get_autocast_cpu_dtype();
    at::autocast::set_cpu_enabled(true);
    at::autocast::set_autocast_cpu_dtype(dt);
  }
  at::autocast::increment_nesting();
  active_ = true;
}

AutocastScope::~AutocastScope() {
  if (!active_) return;
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
  if (cuda_) {
    at::autocast::set_enabled(prev_enabled_);
    at::autocast::set_autocast_gpu_dtype((at::ScalarType)prev_dtype_);
  } else {
    at::autocast::set_cpu_enabled(prev_enabled_);
    at::autocast::set_autocast_cpu_dtype((at::ScalarType)prev_dtype_);
  }
}

}  // namespace prix
