// Mixed precision through torch's autocast, as a scope: conv / matmul / linear run in bf16 (CPU
// or CUDA) or fp16 (CUDA), everything else in float32. The scope restores the previous state on
// exit, also when the forward throws.
//
// LibTorch 1.13's CPU autocast leaves some ops out of its lists (layer_norm among them), so a
// bf16 activation meets a float32 weight and the op fails ("expected scalar type BFloat16 but
// found Float"). Creating a scope registers, once, AutocastCPU kernels that run those ops in
// float32 — what CUDA autocast does for them.
#pragma once
#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <string>

namespace prix {

// t in float32 if it is bf16 or fp16; anything else (float32, float64, integers, undefined) as
// it is — the rule torch's own float32-policy autocast kernels apply.
at::Tensor upcast_half(const at::Tensor& t);

class AutocastScope {
 public:
  // precision: "fp32" (no-op), "bf16" (CPU or CUDA), "fp16" (CUDA only; throws on CPU).
  AutocastScope(const c10::Device& device, const std::string& precision);
  ~AutocastScope();
  AutocastScope(const AutocastScope&) = delete;
  AutocastScope& operator=(const AutocastScope&) = delete;

 private:
  bool active_ = false, cuda_ = false, prev_enabled_ = false;
  int prev_dtype_ = 0;
};

}  // namespace prix
