#include "prix/torchutil/tensor_io.h"

#include <cstring>

#include "prix/core/error.h"

namespace prix {

namespace {
DType to_dtype(c10::ScalarType s) {
  switch (s) {
    case torch::kFloat64: return DType::F64;
    case torch::kFloat32: return DType::F32;
    case torch::kFloat16: return DType::F16;
    case torch::kBFloat16: return DType::BF16;
    case torch::kInt64: return DType::I64;
    case torch::kInt32: return DType::I32;
    case torch::kInt16: return DType::I16;
    case torch::kInt8: return DType::I8;
    case torch::kUInt8: return DType::U8;
    case torch::kBool: return DType::BOOL;
    default: throw Error(std::string("cannot store torch dtype ") + c10::toString(s) + " in safetensors");
  }
}
c10::ScalarType to_scalar(DType d) {
  switch (d) {
    case DType::F64: return torch::kFloat64;
    case DType::F32: return torch::kFloat32;
    case DType::F16: return torch::kFloat16;
    case DType::BF16: return torch::kBFloat16;
    case DType::I64: return torch::kInt64;
    case DType::I32: return torch::kInt32;
    case DType::I16: return torch::kInt16;
    case DType::I8: return torch::kInt8;
    case DType::U8: return torch::kUInt8;
    case DType::BOOL: return torch::kBool;
  }
  return torch::kFloat32;
}
}  // namespace

StTensor to_st(const torch::Tensor& t) {
  StTensor s;
  s.dtype = to_dtype(t.scalar_type());
  auto c = t.detach().to(torch::kCPU).contiguous();
  for (auto d : c.sizes()) s.shape.push_back(d);
  s.bytes.assign((const char*)c.data_ptr(), c.numel() * c.element_size());
  return s;
}

torch::Tensor from_st(const StTensor& s, const std::string& name) {
  auto t = torch::empty(s.shape, torch::TensorOptions().dtype(to_scalar(s.dtype)));
  if ((size_t)(t.numel() * t.element_size()) != s.bytes.size())
    throw Error("tensor '" + name + "': byte size does not match its shape");
  if (!s.bytes.empty()) std::memcpy(t.data_ptr(), s.bytes.data(), s.bytes.size());
  return t;
}

void save_tensors(const std::string& path, const NamedTensors& tensors,
                  const std::map<std::string, std::string>& metadata) {
  SafeTensors st;
  st.metadata = metadata;
  for (auto& [n, t] : tensors) st.add(n, to_st(t));
  write_safetensors(path, st);
}

NamedTensors load_tensors(const std::string& path, std::map<std::string, std::string>* metadata) {
  SafeTensors st = read_safetensors(path);
  NamedTensors out;
  for (auto& [n, t] : st.tensors) out.emplace_back(n, from_st(t, n));
  if (metadata) *metadata = st.metadata;
  return out;
}

}  // namespace prix
