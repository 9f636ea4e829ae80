#include "prix/core/safetensors.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix {

namespace {
struct DTypeInfo {
  DType d;
  const char* name;
  size_t size;
};
constexpr DTypeInfo kDTypes[] = {
    {DType::F64, "F64", 8}, {DType::F32, "F32", 4}, {DType::F16, "F16", 2},
    {DType::BF16, "BF16", 2}, {DType::I64, "I64", 8}, {DType::I32, "I32", 4},
    {DType::I16, "I16", 2}, {DType::I8, "I8", 1}, {DType::U8, "U8", 1}, {DType::BOOL, "BOOL", 1},
};
// A header larger than this is refused: real files have a few hundred KB of header at most.
constexpr uint64_t kMaxHeaderBytes = 100ull << 20;
}  // namespace

const char* dtype_name(DType d) {
  for (auto& i : kDTypes)
    if (i.d == d) return i.name;
  return "?";
}
DType dtype_from_name(const std::string& s) {
  for (auto& i : kDTypes)
    if (s == i.name) return i.d;
  throw Error("unsupported safetensors dtype '" + s + "'");
}
size_t dtype_size(DType d) {
  for (auto& i : kDTypes)
    if (i.d == d) return i.size;
  return 0;
}

int64_t StTensor::numel() const {
  int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

const StTensor* SafeTensors::find(const std::string& name) const {
  for (auto& kv : tensors)
    if (kv.first == name) return &kv.second;
  return nullptr;
}
void SafeTensors::add(const std::string& name, StTensor t) {
  if (find(name)) throw Error("duplicate tensor name '" + name + "'");
  tensors.emplace_back(name, std::move(t));
}

namespace {
// One header entry, checked: its dtype, shape and byte range inside the data section.
struct Entry {
  std::string name;
  uint64_t begin, end;
  StTensor t;
};

Entry header_entry(const std::string& name, const nlohmann::json& v, uint64_t data_size, const std::string& source) {
  auto bad = [&](const std::string& why) { return FileError(source, "tensor '" + name + "': " + why); };
  if (!v.is_object() || !v.contains("dtype") || !v.contains("shape") || !v.contains("data_offsets"))
    throw bad("entry needs dtype, shape and data_offsets");
  if (!v["dtype"].is_string()) throw bad("dtype is not a string");
  Entry e;
  e.name = name;
  try {
    e.t.dtype = dtype_from_name(v["dtype"].get<std::string>());
  } catch (const Error& err) {
    throw bad(err.what());
  }
  if (!v["shape"].is_array()) throw bad("shape is not an array");
  uint64_t numel = 1;
  for (auto& d : v["shape"]) {
    if (!d.is_number_unsigned()) throw bad("shape entries must be non-negative integers");
    uint64_t s = d.get<uint64_t>();
    if (s != 0 && numel > std::numeric_limits<uint64_t>::max() / s / 8) throw bad("shape overflows");
    numel *= s;
    e.t.shape.push_back((int64_t)s);
  }
  const auto& off = v["data_offsets"];
  if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() || !off[1].is_number_unsigned())
    throw bad("data_offsets must be [begin, end]");
  e.begin = off[0].get<uint64_t>();
  e.end = off[1].get<uint64_t>();
  if (e.begin > e.end) throw bad("data_offsets begin > end");
  if (e.end > data_size)
    throw bad("data ends at byte " + std::to_string(e.end) + " but the data section has " + std::to_string(data_size) +
              " bytes (truncated file?)");
  if (e.end - e.begin != numel * dtype_size(e.t.dtype))
    throw bad("byte range " + std::to_string(e.end - e.begin) + " does not match shape x dtype (" +
              std::to_string(numel * dtype_size(e.t.dtype)) + ")");
  return e;
}

// The header JSON (8-byte little-endian length, then the object), checked for length and form.
nlohmann::json parse_header(const std::string& bytes, const std::string& source, uint64_t* header_bytes) {
  if (bytes.size() < 8) throw FileError(source, "not a safetensors file: shorter than 8 bytes");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | (uint8_t)bytes[i];
  if (n == 0 || n > kMaxHeaderBytes) throw FileError(source, "not a safetensors file: header length " + std::to_string(n) + " is implausible");
  if (n > bytes.size() - 8)
    throw FileError(source, "truncated: header says " + std::to_string(n) + " bytes, file has " + std::to_string(bytes.size() - 8));
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes.begin() + 8, bytes.begin() + 8 + (std::ptrdiff_t)n);
  } catch (const std::exception& e) {
    throw FileError(source, std::string("corrupt safetensors header JSON: ") + e.what());
  }
  if (!header.is_object()) throw FileError(source, "corrupt safetensors header: not a JSON object");
  *header_bytes = n;
  return header;
}
}  // namespace

SafeTensors parse_safetensors(const std::string& bytes, const std::string& source) {
  uint64_t n = 0;
  const nlohmann::json header = parse_header(bytes, source, &n);
  const uint64_t data_start = 8 + n;
  const uint64_t data_size = bytes.size() - data_start;
  SafeTensors st;
  std::vector<Entry> entries;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const auto& v = it.value();
    if (name != "__metadata__") {
      entries.push_back(header_entry(name, v, data_size, source));
      continue;
    }
    if (!v.is_object()) throw FileError(source, "__metadata__ must be an object of strings");
    for (auto m = v.begin(); m != v.end(); ++m) {
      if (!m.value().is_string()) throw FileError(source, "__metadata__." + m.key() + " is not a string");
      st.metadata[m.key()] = m.value().get<std::string>();
    }
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  uint64_t prev_end = 0;
  for (auto& e : entries) {
    if (e.begin < prev_end && e.end > e.begin) throw FileError(source, "tensor '" + e.name + "': data overlaps the previous tensor");
    prev_end = std::max(prev_end, e.end);
    e.t.bytes.assign(bytes.data() + data_start + e.begin, e.end - e.begin);
    st.tensors.emplace_back(e.name, std::move(e.t));
  }
  return st;
}

SafeTensors read_safetensors(const std::string& path) {
  try {
    return parse_safetensors(read_file(path), path);
  } catch (const std::bad_alloc&) {  // a weights file larger than free memory, or a memory limit
    throw FileError(path, "out of memory while reading it (the file demands more memory than is free)");
  }
}

std::string serialize_safetensors(const SafeTensors& st) {
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!st.metadata.empty()) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (auto& kv : st.metadata) m[kv.first] = kv.second;
    header["__metadata__"] = m;
  }
  uint64_t off = 0;
  for (auto& [name, t] : st.tensors) {
    const uint64_t n = (uint64_t)t.numel() * dtype_size(t.dtype);
    if (n != t.bytes.size())
      throw Error("tensor '" + name + "': " + std::to_string(t.bytes.size()) + " bytes for shape needing " +
                  std::to_string(n));
    header[name] = {{"dtype", dtype_name(t.dtype)}, {"shape", t.shape}, {"data_offsets", {off, off + n}}};
    off += n;
  }
  std::string h = header.dump();
  while ((8 + h.size()) % 8 != 0) h.push_back(' ');  // align the data section like the reference writer
  std::string out(8, '\0');
  uint64_t n = h.size();
  for (int i = 0; i < 8; ++i) out[i] = (char)((n >> (8 * i)) & 0xff);
  out += h;
  out.reserve(out.size() + off);
  for (auto& kv : st.tensors) out += kv.second.bytes;
  return out;
}

void write_safetensors(const std::string& path, const SafeTensors& st) {
  write_file_atomic(path, serialize_safetensors(st));
}

}  // namespace prix
