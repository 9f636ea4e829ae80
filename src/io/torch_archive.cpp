#include "prix/io/torch_archive.h"

#include <zip.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"

namespace prix::io {

using K = Value::Kind;

bool torch_storage_dtype(const std::string& cls, DType* out) {
  static const std::map<std::string, DType> m = {
      {"FloatStorage", DType::F32},  {"HalfStorage", DType::F16}, {"BFloat16Storage", DType::BF16},
      {"DoubleStorage", DType::F64}, {"LongStorage", DType::I64}, {"IntStorage", DType::I32},
      {"ShortStorage", DType::I16},  {"CharStorage", DType::I8},  {"ByteStorage", DType::U8},
      {"BoolStorage", DType::BOOL},  {"UntypedStorage", DType::U8},
  };
  auto dot = cls.rfind('.');
  auto it = m.find(dot == std::string::npos ? cls : cls.substr(dot + 1));
  if (it == m.end()) return false;
  *out = it->second;
  return true;
}

namespace {

// ('storage', storage_type, key, location, numel[, view_metadata]) -> a Storage without data yet.
struct StorageTable {
  std::string source;
  std::map<std::string, std::shared_ptr<Storage>> by_key;

  const Value* load(const Value& pid, Pickle& p) {
    if (pid.kind != K::Tuple || pid.items.empty() || !pid.items[0]->is_str())
      throw FileError(source, "persistent id is not a ('storage', ...) tuple: " + describe(&pid));
    const auto& a = pid.items;
    if (a[0]->s == "module") return a.size() > 1 ? a[1] : p.make(K::None);  // legacy: saved module classes
    if (a[0]->s != "storage" || a.size() < 5)
      throw FileError(source, "unsupported persistent id " + describe(&pid));
    if (a[1]->kind != K::Global) throw FileError(source, "storage type is not a class: " + describe(&pid));
    DType dt;
    if (!torch_storage_dtype(a[1]->s, &dt)) throw FileError(source, "unsupported storage type " + a[1]->s);
    if (!a[2]->is_str() || !a[3]->is_str() || a[4]->kind != K::Int || a[4]->i < 0)
      throw FileError(source, "malformed storage id " + describe(&pid));
    if (a.size() > 5 && a[5]->kind != K::None)
      throw FileError(source, "storage views (torch < 0.4 files) are not supported: " + describe(&pid));
    auto& s = by_key[a[2]->s];
    if (!s) {
      s = std::make_shared<Storage>();
      s->dtype = dt;
      s->key = a[2]->s;
      s->location = a[3]->s;
      s->numel = a[4]->i;
    } else if (s->dtype != dt || s->numel != a[4]->i) {
      throw FileError(source, "storage '" + s->key + "' is referenced with two different types or sizes");
    }
    Value* v = p.make(K::Storage);
    v->storage = s;
    return v;
  }
  std::vector<std::shared_ptr<Storage>> all() const {
    std::vector<std::shared_ptr<Storage>> out;
    for (auto& [k, s] : by_key) out.push_back(s);
    return out;
  }
};

uint64_t checked_nbytes(const Storage& s, const std::string& source) {
  const uint64_t es = dtype_size(s.dtype);
  if ((uint64_t)s.numel > (uint64_t(1) << 60)) throw FileError(source, "storage '" + s.key + "' is impossibly large");
  return (uint64_t)s.numel * es;
}

// --- zip (libzip, reading from memory) ---
constexpr uint64_t kMaxCompressedEntry = uint64_t(64) << 20;
class Zip {
 public:
  Zip(const std::string& bytes, const std::string& source) : bytes_(bytes), source_(source) {
    zip_error_t err;
    zip_error_init(&err);
    zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &err);
    if (!src) fail("cannot open zip: " + std::string(zip_error_strerror(&err)));
    za_ = zip_open_from_source(src, ZIP_RDONLY, &err);
    if (!za_) {
      zip_source_free(src);
      const int code = zip_error_code_zip(&err);
      std::string m = zip_error_strerror(&err);
      zip_error_fini(&err);
      // libzip reports a directory whose sizes or offsets point past the data as "No such file"
      // (ZIP_ER_NOENT) or "Zip archive inconsistent": say what that means for a file.
      if (code == ZIP_ER_NOENT || code == ZIP_ER_INCONS || code == ZIP_ER_NOZIP || code == ZIP_ER_SEEK || code == ZIP_ER_READ)
        fail("not a readable zip archive: its directory does not match its data (a truncated or altered file; libzip: " + m +
             ")");
      fail("not a readable zip archive: " + m);
    }
    zip_error_fini(&err);
  }
  ~Zip() {
    if (za_) zip_discard(za_);
  }
  Zip(const Zip&) = delete;
  Zip& operator=(const Zip&) = delete;

  std::vector<std::string> names() const {
    std::vector<std::string> out;
    zip_int64_t n = zip_get_num_entries(za_, 0);
    for (zip_int64_t i = 0; i < n; ++i) {
      const char* nm = zip_get_name(za_, (zip_uint64_t)i, 0);
      if (nm) out.emplace_back(nm);
    }
    return out;
  }
  bool has(const std::string& name) const { return zip_name_locate(za_, name.c_str(), 0) >= 0; }

  // Reads one entry; its declared size is trusted only as far as the archive could hold it, and
  // the bytes are appended as they arrive, so a lying header costs at most the real data.
  // `storage`: a tensor storage, which torch.save always writes uncompressed (stored); a compressed
  // one is refused, since a few KB of deflate can demand gigabytes (issue 35). Other entries
  // (data.pkl, byteorder) may be compressed, up to 1100x their size and at most 64 MiB.
  std::string read(const std::string& name, bool storage = false) const {
    zip_int64_t idx = zip_name_locate(za_, name.c_str(), 0);
    if (idx < 0) fail("entry '" + name + "' is missing");
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat_index(za_, (zip_uint64_t)idx, 0, &st) != 0) fail("cannot stat entry '" + name + "'");
    const uint64_t declared = (st.valid & ZIP_STAT_SIZE) ? st.size : 0;
    const uint64_t comp = (st.valid & ZIP_STAT_COMP_SIZE) ? st.comp_size : bytes_.size();
    const bool stored = (st.valid & ZIP_STAT_COMP_METHOD) && st.comp_method == ZIP_CM_STORE;
    if (storage && !stored)
      fail("storage '" + name + "' is compressed (torch.save stores tensors uncompressed; refused, as it could expand to " +
           std::to_string(declared) + " bytes)");
    // Deflate expands at most ~1032x; anything beyond is a lie.
    const uint64_t limit =
        stored ? bytes_.size() : std::min<uint64_t>(std::min<uint64_t>(comp, bytes_.size()) * 1100 + 4096, kMaxCompressedEntry);
    if (declared > limit)
      fail("entry '" + name + "' claims " + std::to_string(declared) + " bytes, more than the archive can hold");
    zip_file_t* f = zip_fopen_index(za_, (zip_uint64_t)idx, 0);
    if (!f)
      fail("cannot open entry '" + name + "': its local header is missing or does not match the directory (a truncated or "
           "altered file; libzip: " + std::string(zip_strerror(za_)) + ")");
    std::string out;
    char buf[1 << 16];
    while (true) {
      zip_int64_t n = zip_fread(f, buf, sizeof buf);
      if (n < 0) {
        std::string m = zip_error_strerror(zip_file_get_error(f));
        zip_fclose(f);
        fail("entry '" + name + "' is corrupt: " + m);
      }
      if (n == 0) break;
      if (out.size() + (uint64_t)n > declared) {
        zip_fclose(f);
        fail("entry '" + name + "' holds more bytes than it declares");
      }
      out.append(buf, (size_t)n);
    }
    int rc = zip_fclose(f);
    if (rc != 0) fail("entry '" + name + "' is corrupt (checksum)");
    if (out.size() != declared)
      fail("entry '" + name + "' declares " + std::to_string(declared) + " bytes but holds " + std::to_string(out.size()));
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& m) const { throw FileError(source_, m); }
  const std::string& bytes_;
  std::string source_;
  zip_t* za_ = nullptr;
};

TorchFile parse_zip(const std::shared_ptr<const std::string>& bytes, const std::string& source) {
  Zip z(*bytes, source);
  // torch names the top folder after the file it saved; find it from data.pkl.
  std::string prefix;
  bool found = false;
  for (auto& n : z.names()) {
    if (n == "data.pkl" || (n.size() > 9 && n.compare(n.size() - 9, 9, "/data.pkl") == 0)) {
      if (n.find('/') != n.rfind('/')) continue;  // only <dir>/data.pkl, not deeper
      prefix = n.substr(0, n.size() - 8);
      found = true;
      break;
    }
  }
  if (!found) throw FileError(source, "zip archive has no data.pkl (not a torch.save file)");
  if (z.has(prefix + "byteorder")) {
    std::string bo = z.read(prefix + "byteorder");
    if (bo != "little") throw FileError(source, "byteorder '" + bo.substr(0, 16) + "' is not supported (only little)");
  }
  StorageTable table{source, {}};
  UnpickleOptions opts;
  opts.persistent_load = [&](const Value& pid, Pickle& p) { return table.load(pid, p); };
  TorchFile tf;
  tf.format = "zip";
  tf.pickle = unpickle(z.read(prefix + "data.pkl"), source + ":" + prefix + "data.pkl", opts);
  for (auto& s : table.all()) {
    const std::string entry = prefix + "data/" + s->key;
    auto data = std::make_shared<std::string>(z.read(entry, true));
    const uint64_t need = checked_nbytes(*s, source);
    if (data->size() < need)
      throw FileError(source, "storage '" + entry + "' holds " + std::to_string(data->size()) + " bytes, " +
                                  std::to_string(s->numel) + " x " + dtype_name(s->dtype) + " need " + std::to_string(need));
    s->file = data;
    s->offset = 0;
    s->nbytes = data->size();
    tf.storages.push_back(s);
  }
  return tf;
}

// --- legacy (pre-1.6) ---
TorchFile parse_legacy(const std::shared_ptr<const std::string>& bytes, const std::string& source) {
  const std::string& b = *bytes;
  size_t pos = 0;
  auto magic = unpickle(b, &pos, source);
  // 0x1950a86a20f9469cfc6c, written as an 80-bit LONG1.
  static const char kMagic[] = "\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19";
  const Value* m = magic->root();
  if (m->kind != K::BigInt || m->s != std::string(kMagic, 10))
    throw FileError(source, "not a PyTorch file (neither a zip archive nor the legacy magic number)");
  auto proto = unpickle(b, &pos, source);
  if (proto->root()->kind != K::Int || proto->root()->i != 1001)
    throw FileError(source, "unsupported legacy protocol version " + describe(proto->root()));
  auto sys = unpickle(b, &pos, source);
  if (const Value* le = sys->root()->get("little_endian"))
    if (le->kind == K::Bool && !le->b) throw FileError(source, "big-endian legacy files are not supported");
  StorageTable table{source, {}};
  UnpickleOptions opts;
  opts.persistent_load = [&](const Value& pid, Pickle& p) { return table.load(pid, p); };
  TorchFile tf;
  tf.format = "legacy";
  tf.pickle = unpickle(b, &pos, source, opts);
  auto keys = unpickle(b, &pos, source);
  if (keys->root()->kind != K::List) throw FileError(source, "legacy storage key list is not a list");
  for (const Value* k : keys->root()->items) {
    if (!k->is_str()) throw FileError(source, "legacy storage key is not a string");
    auto it = table.by_key.find(k->s);
    if (it == table.by_key.end()) throw FileError(source, "storage '" + k->s + "' is not referenced by the pickle");
    Storage& s = *it->second;
    if (b.size() - pos < 8) throw FileError(source, "truncated before storage '" + k->s + "'");
    uint64_t n = 0;
    for (int i = 0; i < 8; ++i) n |= (uint64_t)(uint8_t)b[pos + i] << (8 * i);
    pos += 8;
    if (n != (uint64_t)s.numel)
      throw FileError(source, "storage '" + k->s + "' holds " + std::to_string(n) + " elements, the pickle says " +
                                  std::to_string(s.numel));
    const uint64_t need = checked_nbytes(s, source);
    if (need > b.size() - pos)
      throw FileError(source, "storage '" + k->s + "' needs " + std::to_string(need) + " bytes, " +
                                  std::to_string(b.size() - pos) + " left (truncated file)");
    s.file = bytes;
    s.offset = pos;
    s.nbytes = need;
    pos += need;
  }
  for (auto& s : table.all()) {
    if (!s->has_data()) throw FileError(source, "storage '" + s->key + "' has no data in the file");
    tf.storages.push_back(s);
  }
  return tf;
}

// --- writing ---
uint32_t crc32(const std::string& d) {
  static uint32_t table[256];
  static bool init = false;
  if (!init) {
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      table[i] = c;
    }
    init = true;
  }
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char ch : d) c = table[(c ^ ch) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

void put16(std::string& o, uint32_t v) {
  o += (char)(v & 0xFF);
  o += (char)((v >> 8) & 0xFF);
}
void put32(std::string& o, uint32_t v) {
  put16(o, v & 0xFFFF);
  put16(o, v >> 16);
}

// A minimal pickler for exactly what torch.save writes for a state dict (protocol 2).
class Pickler {
 public:
  std::string out = std::string("\x80\x02", 2);
  void global(const std::string& mod, const std::string& name) { out += "c" + mod + "\n" + name + "\n"; }
  void str(const std::string& s) {
    out += 'X';
    put32(out, (uint32_t)s.size());
    out += s;
  }
  void integer(int64_t v) {
    if (v >= 0 && v < 256) {
      out += 'K';
      out += (char)v;
    } else if (v >= 0 && v < 65536) {
      out += 'M';
      put16(out, (uint32_t)v);
    } else if (v >= INT32_MIN && v <= INT32_MAX) {
      out += 'J';
      put32(out, (uint32_t)(int32_t)v);
    } else {  // LONG1: minimal little-endian two's complement
      std::string bytes;
      uint64_t u = (uint64_t)v;
      for (int i = 0; i < 8; ++i) bytes += (char)((u >> (8 * i)) & 0xFF);
      while (bytes.size() > 1) {
        uint8_t last = bytes.back(), prev = bytes[bytes.size() - 2];
        if ((last == 0 && !(prev & 0x80)) || (last == 0xFF && (prev & 0x80))) bytes.pop_back();
        else break;
      }
      out += '\x8a';
      out += (char)bytes.size();
      out += bytes;
    }
  }
  void int_tuple(const std::vector<int64_t>& xs) {
    if (xs.empty()) {
      out += ')';
      return;
    }
    out += '(';
    for (auto x : xs) integer(x);
    out += 't';
  }
  void ordered_dict_begin() {
    global("collections", "OrderedDict");
    out += ")R";
  }
};

const char* storage_class(DType d) {
  switch (d) {
    case DType::F32: return "FloatStorage";
    case DType::F16: return "HalfStorage";
    case DType::BF16: return "BFloat16Storage";
    case DType::F64: return "DoubleStorage";
    case DType::I64: return "LongStorage";
    case DType::I32: return "IntStorage";
    case DType::I16: return "ShortStorage";
    case DType::I8: return "CharStorage";
    case DType::U8: return "ByteStorage";
    case DType::BOOL: return "BoolStorage";
  }
  return "FloatStorage";
}

}  // namespace

TorchFile parse_torch_file(std::shared_ptr<const std::string> bytes, const std::string& source) {
  if (bytes->size() >= 4 && bytes->compare(0, 4, "PK\x03\x04", 4) == 0) return parse_zip(bytes, source);
  if (bytes->size() >= 4 && bytes->compare(0, 4, "PK\x05\x06", 4) == 0)
    throw FileError(source, "empty zip archive (not a torch.save file)");
  if (bytes->empty() || (uint8_t)(*bytes)[0] != 0x80)
    throw FileError(source, "not a PyTorch file (neither a zip archive nor a pickle)");
  return parse_legacy(bytes, source);
}

TorchFile read_torch_file(const std::string& path) {
  try {
    return parse_torch_file(std::make_shared<const std::string>(read_file(path)), path);
  } catch (const std::bad_alloc&) {
    throw FileError(path, "out of memory while reading it (the file demands more memory than is free)");
  }
}

namespace {
// Each container is walked once: memo'd values make a DAG (or a cycle), and walking every path
// of a DAG is exponential in its depth.
void collect_into(const Value* v, const std::string& name, int depth, std::vector<NamedTensorRef>& out,
                  std::vector<std::pair<std::string, std::string>>* others, std::set<const Value*>& seen) {
  if (v->kind == K::Tensor) {
    out.push_back({name, v->tensor});
    return;
  }
  const bool container = v->kind == K::Dict || v->kind == K::List || v->kind == K::Tuple;
  if (container && depth > 0 && !seen.insert(v).second) {
    if (others) others->emplace_back(name, "<shared with an earlier entry>");
    return;
  }
  auto child = [&](const std::string& k) { return name.empty() ? k : name + "." + k; };
  if (depth > 0 && v->kind == K::Dict) {
    for (auto& [k, x] : v->entries) {
      std::string key = k->is_str() ? k->s : k->kind == K::Int ? std::to_string(k->i) : describe(k, 1, 40);
      collect_into(x, child(key), depth - 1, out, others, seen);
    }
    return;
  }
  if (depth > 0 && (v->kind == K::List || v->kind == K::Tuple)) {
    for (size_t i = 0; i < v->items.size(); ++i) collect_into(v->items[i], child(std::to_string(i)), depth - 1, out, others, seen);
    return;
  }
  if (others) others->emplace_back(name, describe(v, 2, 120));
}
}  // namespace

std::vector<NamedTensorRef> collect_tensors(const Value* v, const std::string& prefix, int max_depth,
                                            std::vector<std::pair<std::string, std::string>>* others) {
  std::vector<NamedTensorRef> out;
  std::set<const Value*> seen;
  collect_into(v, prefix, max_depth, out, others, seen);
  return out;
}

std::string serialize_torch_zip(const std::vector<std::pair<std::string, StTensor>>& tensors, const std::string& wrap_key,
                                const std::string& archive_name) {
  Pickler pk;
  if (!wrap_key.empty()) {
    pk.out += '}';
    pk.str(wrap_key);
  }
  pk.ordered_dict_begin();
  if (!tensors.empty()) pk.out += '(';
  for (size_t i = 0; i < tensors.size(); ++i) {
    const auto& [name, t] = tensors[i];
    pk.str(name);
    pk.global("torch._utils", "_rebuild_tensor_v2");
    pk.out += '(';
    // persistent id ('storage', torch.<X>Storage, key, 'cpu', numel)
    pk.out += '(';
    pk.str("storage");
    pk.global("torch", storage_class(t.dtype));
    pk.str(std::to_string(i));
    pk.str("cpu");
    pk.integer(t.numel());
    pk.out += "tQ";
    pk.integer(0);
    pk.int_tuple(t.shape);
    std::vector<int64_t> stride(t.shape.size(), 1);
    for (size_t d = t.shape.size(); d-- > 1;) stride[d - 1] = stride[d] * t.shape[d];
    pk.int_tuple(stride);
    pk.out += '\x89';  // requires_grad False
    pk.ordered_dict_begin();  // backward hooks
    pk.out += "tR";
  }
  if (!tensors.empty()) pk.out += 'u';
  if (!wrap_key.empty()) pk.out += 's';
  pk.out += '.';

  std::vector<std::pair<std::string, std::string>> records;
  const std::string dir = archive_name + "/";
  records.emplace_back(dir + "data.pkl", pk.out);
  records.emplace_back(dir + "byteorder", "little");
  for (size_t i = 0; i < tensors.size(); ++i) records.emplace_back(dir + "data/" + std::to_string(i), tensors[i].second.bytes);
  records.emplace_back(dir + "version", "3\n");
  return write_stored_zip(records);
}

std::string write_stored_zip(const std::vector<std::pair<std::string, std::string>>& records) {
  std::string zip, central;
  for (auto& [name, d] : records) {
    const std::string* data = &d;
    if (data->size() >= 0xFFFFFFFFull || zip.size() >= 0xFFFFFFFFull)
      throw Error("torch export: tensor '" + name + "' or the archive exceed 4 GB (zip64 not written)");
    const uint32_t crc = crc32(*data), off = (uint32_t)zip.size();
    // Every record starts on a 64-byte boundary, as torch writes them (so they can be mmap'd):
    // the local header's extra field pads the gap.
    const size_t base = zip.size() + 30 + name.size() + 4;
    const size_t pad = (64 - base % 64) % 64;
    zip += std::string("PK\x03\x04", 4);
    put16(zip, 20);  // version needed
    put16(zip, 0);   // flags
    put16(zip, 0);   // STORE
    put16(zip, 0);   // time
    put16(zip, 0x21);  // date 1980-01-01
    put32(zip, crc);
    put32(zip, (uint32_t)data->size());
    put32(zip, (uint32_t)data->size());
    put16(zip, (uint32_t)name.size());
    put16(zip, (uint32_t)(4 + pad));
    zip += name;
    put16(zip, 0x4246);  // "FB", torch's padding field id
    put16(zip, (uint32_t)pad);
    zip += std::string(pad, 'Z');
    zip += *data;
    central += std::string("PK\x01\x02", 4);
    put16(central, 20);
    put16(central, 20);
    put16(central, 0);
    put16(central, 0);
    put16(central, 0);
    put16(central, 0x21);
    put32(central, crc);
    put32(central, (uint32_t)data->size());
    put32(central, (uint32_t)data->size());
    put16(central, (uint32_t)name.size());
    put16(central, 0);  // extra
    put16(central, 0);  // comment
    put16(central, 0);  // disk
    put16(central, 0);  // internal attributes
    put32(central, 0);  // external attributes
    put32(central, off);
    central += name;
  }
  const uint32_t cd_off = (uint32_t)zip.size();
  zip += central;
  zip += std::string("PK\x05\x06", 4);
  put16(zip, 0);
  put16(zip, 0);
  put16(zip, (uint32_t)records.size());
  put16(zip, (uint32_t)records.size());
  put32(zip, (uint32_t)central.size());
  put32(zip, cd_off);
  put16(zip, 0);
  return zip;
}

}  // namespace prix::io
