// safetensors reader/writer (https://huggingface.co/docs/safetensors): 8-byte little-endian
// header length N, N bytes of JSON {name: {dtype, shape, data_offsets}, "__metadata__": {str:
// str}}, then the raw little-endian tensor bytes. Torch-free; `prix/torchutil/tensor_io.h`
// converts to and from torch::Tensor.
//
// Reading validates everything a hostile or truncated file could get wrong (header length vs
// file size, JSON syntax, dtype names, shape × element size == byte range, ranges inside the
// data section and non-overlapping) and throws prix::FileError naming the file and the tensor.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace prix {

enum class DType { F64, F32, F16, BF16, I64, I32, I16, I8, U8, BOOL };

const char* dtype_name(DType d);          // "F32", ...
DType dtype_from_name(const std::string& s);  // throws Error on unknown names
size_t dtype_size(DType d);

struct StTensor {
  DType dtype = DType::F32;
  std::vector<int64_t> shape;
  std::string bytes;  // little-endian raw data, size = numel * dtype_size
  int64_t numel() const;
};

struct SafeTensors {
  // Tensors in file order (names sorted by data offset on read; insertion order on write).
  std::vector<std::pair<std::string, StTensor>> tensors;
  std::map<std::string, std::string> metadata;

  const StTensor* find(const std::string& name) const;
  void add(const std::string& name, StTensor t);
};

// Parses safetensors bytes; `source` names the file in errors.
SafeTensors parse_safetensors(const std::string& bytes, const std::string& source);
SafeTensors read_safetensors(const std::string& path);
std::string serialize_safetensors(const SafeTensors& st);
// Atomic write (temp file + rename).
void write_safetensors(const std::string& path, const SafeTensors& st);

}  // namespace prix
