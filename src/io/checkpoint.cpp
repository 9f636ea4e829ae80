#include "prix/io/checkpoint.h"

#include <cmath>
#include <cstring>
#include <memory>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/io/sha256.h"
#include "prix/io/torch_archive.h"

namespace prix::io {

using K = Value::Kind;

std::string official_name(const std::string& key) {
  std::string k;
  k.reserve(key.size());
  for (size_t i = 0; i < key.size();) {
    if (key.compare(i, 6, "agent.") == 0) i += 6;
    else k += key[i++];
  }
  static const std::string root = "_transfuser_model.";
  if (k.rfind(root, 0) == 0) k = k.substr(root.size());
  return k;
}

namespace {
float half_to_float(uint16_t h) {
  const uint32_t sign = (uint32_t)(h & 0x8000) << 16;
  const int e = (h >> 10) & 0x1F;
  const uint32_t m = h & 0x3FF;
  uint32_t u;
  if (e == 0) {
    float v = std::ldexp((float)m, -24);  // zero and subnormals
    std::memcpy(&u, &v, 4);
    u |= sign;
  } else if (e == 31) {
    u = sign | 0x7F800000u | (m << 13);  // inf / nan
  } else {
    u = sign | (uint32_t)(e - 15 + 127) << 23 | m << 13;
  }
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

size_t count_tensors(const Value* v) { return collect_tensors(v, "", 8).size(); }
}  // namespace

bool to_f32(StTensor& t) {
  if (t.dtype != DType::F16 && t.dtype != DType::BF16 && t.dtype != DType::F64) return false;
  const int64_t n = t.numel();
  std::string out((size_t)n * 4, '\0');
  float* dst = reinterpret_cast<float*>(&out[0]);
  for (int64_t i = 0; i < n; ++i) {
    if (t.dtype == DType::F64) {
      double d;
      std::memcpy(&d, &t.bytes[(size_t)i * 8], 8);
      dst[i] = (float)d;
    } else {
      uint16_t h;
      std::memcpy(&h, &t.bytes[(size_t)i * 2], 2);
      if (t.dtype == DType::F16) dst[i] = half_to_float(h);
      else {
        uint32_t u = (uint32_t)h << 16;
        std::memcpy(&dst[i], &u, 4);
      }
    }
  }
  t.dtype = DType::F32;
  t.bytes = std::move(out);
  return true;
}

Checkpoint read_checkpoint(const std::string& path, bool convert) {
  try {
    return parse_checkpoint(std::make_shared<const std::string>(read_file(path)), path, convert);
  } catch (const std::bad_alloc&) {
    throw FileError(path, "out of memory while reading it (the file demands more memory than is free)");
  }
}

namespace {
Checkpoint parse_checkpoint_unguarded(std::shared_ptr<const std::string> bytes, const std::string& path, bool convert);
}

// std::bad_alloc (a file that demands more than is free, or a memory limit) becomes one line
// naming the file instead of "prix: error: std::bad_alloc".
Checkpoint parse_checkpoint(std::shared_ptr<const std::string> bytes, const std::string& path, bool convert) {
  try {
    return parse_checkpoint_unguarded(std::move(bytes), path, convert);
  } catch (const std::bad_alloc&) {
    throw FileError(path, "out of memory while reading it (the file demands more memory than is free)");
  }
}

namespace {
Checkpoint parse_checkpoint_unguarded(std::shared_ptr<const std::string> bytes, const std::string& path, bool convert) {
  Checkpoint ck;
  ck.path = path;
  ck.sha256 = sha256_hex(*bytes);
  std::vector<std::pair<std::string, StTensor>> raw;
  const bool zip = bytes->size() >= 4 && bytes->compare(0, 4, "PK\x03\x04", 4) == 0;
  const bool pickle = !bytes->empty() && (uint8_t)(*bytes)[0] == 0x80;
  if (!zip && !pickle) {
    // safetensors: an 8-byte header length, then '{'
    SafeTensors st = parse_safetensors(*bytes, path);
    ck.format = "safetensors";
    ck.metadata = st.metadata;
    raw = std::move(st.tensors);
  } else {
    TorchFile tf = parse_torch_file(bytes, path);
    const Value* root = tf.root();
    if (root->kind != K::Dict) throw FileError(path, std::string("top level is a ") + kind_name(root->kind) + ", not a dict of tensors");
    const Value* sd = root->get("state_dict");
    std::string kind = "state dict";
    if (sd && sd->kind == K::Dict) {
      kind = "lightning checkpoint";
      for (auto& [k, v] : root->entries) {
        if (k->is_str() && k->s == "state_dict") continue;
        std::string what = k->is_str() ? k->s : describe(k, 1, 40);
        size_t n = count_tensors(v);
        ck.dropped.push_back(what + (n ? " (" + std::to_string(n) + " tensors)" : " = " + describe(v, 1, 60)));
      }
    } else {
      sd = root;
    }
    std::vector<std::pair<std::string, std::string>> others;
    auto named = collect_tensors(sd, "", 1, &others);
    for (auto& [name, what] : others) ck.dropped.push_back(name + " = " + what);
    for (auto& nt : named) raw.emplace_back(nt.name, materialize(*nt.tensor, path, nt.name));
    ck.format = kind + " (" + tf.format + ")";
  }
  std::map<std::string, std::string> seen;
  for (auto& [name, t] : raw) {
    std::string k = official_name(name);
    if (k.empty()) throw FileError(path, "tensor '" + name + "' has an empty name after removing the prefixes");
    auto [it, fresh] = seen.emplace(k, name);
    if (!fresh) throw FileError(path, "tensors '" + it->second + "' and '" + name + "' both map to '" + k + "'");
    const std::string dn = dtype_name(t.dtype);
    if (convert && to_f32(t)) ck.converted[dn]++;
    ck.tensors.emplace_back(k, std::move(t));
  }
  return ck;
}

}  // namespace

}  // namespace prix::io
