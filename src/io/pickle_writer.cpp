#include "prix/io/pickle_writer.h"

#include <algorithm>
#include <cstring>
#include <unordered_map>

#include "prix/core/error.h"

namespace prix::io {

using K = PyValue::Kind;

namespace py {
namespace {
std::shared_ptr<PyValue> node(K k) {
  auto v = std::make_shared<PyValue>();
  v->kind = k;
  return v;
}
}  // namespace

PyRef none() { return node(K::None); }
PyRef boolean(bool b) {
  auto v = node(K::Bool);
  v->b = b;
  return v;
}
PyRef integer(int64_t i) {
  auto v = node(K::Int);
  v->i = i;
  return v;
}
PyRef real(double f) {
  auto v = node(K::Float);
  v->f = f;
  return v;
}
PyRef str(std::string utf8) {
  auto v = node(K::Str);
  v->s = std::move(utf8);
  return v;
}
PyRef bytes(std::string raw) {
  auto v = node(K::Bytes);
  v->s = std::move(raw);
  return v;
}
PyRef list(std::vector<PyRef> items) {
  auto v = node(K::List);
  v->items = std::move(items);
  return v;
}
PyRef tuple(std::vector<PyRef> items) {
  auto v = node(K::Tuple);
  v->items = std::move(items);
  return v;
}
PyRef dict(std::vector<std::pair<PyRef, PyRef>> entries) {
  auto v = node(K::Dict);
  v->entries = std::move(entries);
  return v;
}
PyRef str_dict(std::vector<std::pair<std::string, PyRef>> entries) {
  std::vector<std::pair<PyRef, PyRef>> e;
  e.reserve(entries.size());
  for (auto& [k, val] : entries) e.emplace_back(str(k), std::move(val));
  return dict(std::move(e));
}
PyRef global(std::string module, std::string name) {
  auto v = node(K::Global);
  v->s = std::move(module);
  v->name = std::move(name);
  return v;
}
PyRef instance(PyRef cls, PyRef state, std::vector<PyRef> args) {
  auto v = node(K::Object);
  v->b = true;
  v->callable = std::move(cls);
  v->state = std::move(state);
  v->items = std::move(args);
  return v;
}
PyRef reduce(PyRef callable, std::vector<PyRef> args, PyRef state) {
  auto v = node(K::Object);
  v->b = false;
  v->callable = std::move(callable);
  v->state = std::move(state);
  v->items = std::move(args);
  return v;
}
PyRef array(std::string descr, std::vector<int64_t> shape, std::string data, bool fortran) {
  auto v = node(K::Array);
  v->s = std::move(descr);
  v->shape = std::move(shape);
  v->data = std::move(data);
  v->fortran = fortran;
  return v;
}
PyRef float32_array(std::vector<int64_t> shape, const std::vector<float>& values) {
  std::string raw(values.size() * sizeof(float), '\0');
  if (!values.empty()) std::memcpy(&raw[0], values.data(), raw.size());  // the host is little-endian (x86-64, aarch64)
  return array("<f4", std::move(shape), std::move(raw));
}
}  // namespace py

namespace {

// Python decodes str payloads as strict UTF-8 (surrogatepass aside): anything else fails the load.
// Returns the offset of the first bad byte, or npos.
size_t utf8_error(const std::string& s) {
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned c = p[i];
    size_t len;
    uint32_t cp;
    if (c < 0x80) {
      ++i;
      continue;
    }
    if ((c & 0xE0) == 0xC0) {
      len = 2, cp = c & 0x1F;
    } else if ((c & 0xF0) == 0xE0) {
      len = 3, cp = c & 0x0F;
    } else if ((c & 0xF8) == 0xF0) {
      len = 4, cp = c & 0x07;
    } else {
      return i;
    }
    if (i + len > n) return i;
    for (size_t k = 1; k < len; ++k) {
      if ((p[i + k] & 0xC0) != 0x80) return i;
      cp = (cp << 6) | (p[i + k] & 0x3F);
    }
    static const uint32_t kMin[5] = {0, 0, 0x80, 0x800, 0x10000};
    if (cp < kMin[len] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return i;
    i += len;
  }
  return std::string::npos;
}

// Normalised descr ("<f4", "|u1") and its element size; throws for what NumPy would not rebuild
// from a plain (name, byteorder) dtype.
std::pair<std::string, size_t> check_descr(const std::string& d) {
  auto bad = [&]() { return Error("pickle writer: unsupported NumPy dtype '" + d + "' (want [<>|][biufc]N, e.g. <f4)"); };
  if (d.size() < 3 || std::string("<>|=").find(d[0]) == std::string::npos) throw bad();
  const char t = d[1];
  const std::string n = d.substr(2);
  size_t size = 0;
  if (t == 'b' && n == "1") size = 1;
  if ((t == 'i' || t == 'u') && (n == "1" || n == "2" || n == "4" || n == "8")) size = std::stoul(n);
  if (t == 'f' && (n == "2" || n == "4" || n == "8")) size = std::stoul(n);
  if (t == 'c' && (n == "8" || n == "16")) size = std::stoul(n);
  if (!size) throw bad();
  char order = d[0] == '=' ? '<' : d[0];
  if (size == 1) order = '|';
  else if (order == '|') throw Error("pickle writer: NumPy dtype '" + d + "' needs a byte order (< or >)");
  return {std::string(1, order) + t + n, size};
}

class Writer {
 public:
  std::string finish(const PyRef& root) {
    write(root);
    cur_ += '.';  // STOP
    commit(true);
    return std::string("\x80\x04", 2) + out_;
  }

 private:
  static constexpr size_t kFrameSize = 64 * 1024;  // Python's _Framer._FRAME_SIZE_TARGET

  // Frames end on opcode boundaries; like Python, a frame is closed once it reaches 64 KiB.
  void commit(bool force) {
    if (cur_.empty() || (!force && cur_.size() < kFrameSize)) return;
    out_ += '\x95';
    u64(out_, cur_.size());
    out_ += cur_;
    cur_.clear();
  }
  static void u32(std::string& o, uint32_t v) {
    for (int k = 0; k < 4; ++k) o += static_cast<char>((v >> (8 * k)) & 0xFF);
  }
  static void u64(std::string& o, uint64_t v) {
    for (int k = 0; k < 8; ++k) o += static_cast<char>((v >> (8 * k)) & 0xFF);
  }

  uint32_t memoize() {
    cur_ += '\x94';  // MEMOIZE: the next index
    return next_memo_++;
  }
  void get(uint32_t idx) {
    if (idx < 256) {
      cur_ += 'h';
      cur_ += static_cast<char>(idx);
    } else {
      cur_ += 'j';
      u32(cur_, idx);
    }
  }
  bool recall(const PyValue* v) {
    auto it = by_node_.find(v);
    if (it == by_node_.end()) return false;
    get(it->second);
    return true;
  }

  void integer(int64_t x) {
    if (x >= 0 && x <= 0xFF) {
      cur_ += 'K';
      cur_ += static_cast<char>(x);
    } else if (x >= 0 && x <= 0xFFFF) {
      cur_ += 'M';
      cur_ += static_cast<char>(x & 0xFF);
      cur_ += static_cast<char>((x >> 8) & 0xFF);
    } else if (x >= INT32_MIN && x <= INT32_MAX) {
      cur_ += 'J';
      u32(cur_, static_cast<uint32_t>(static_cast<int32_t>(x)));
    } else {
      // LONG1: the shortest little-endian two's complement that keeps the sign.
      std::string b;
      const uint64_t u = static_cast<uint64_t>(x);
      for (int k = 0; k < 8; ++k) b += static_cast<char>((u >> (8 * k)) & 0xFF);
      while (b.size() > 1) {
        const unsigned char last = b.back(), prev = b[b.size() - 2];
        if ((last == 0x00 && !(prev & 0x80)) || (last == 0xFF && (prev & 0x80))) b.pop_back();
        else break;
      }
      cur_ += '\x8a';
      cur_ += static_cast<char>(b.size());
      cur_ += b;
    }
  }
  void real(double f) {
    uint64_t u;
    std::memcpy(&u, &f, 8);
    cur_ += 'G';  // BINFLOAT: big-endian
    for (int k = 7; k >= 0; --k) cur_ += static_cast<char>((u >> (8 * k)) & 0xFF);
  }
  void sized(const std::string& s, char op1, char op4, char op8) {
    if (s.size() < 256) {
      cur_ += op1;
      cur_ += static_cast<char>(s.size());
    } else if (s.size() <= 0xFFFFFFFFu) {
      cur_ += op4;
      u32(cur_, static_cast<uint32_t>(s.size()));
    } else {
      cur_ += op8;
      u64(cur_, s.size());
    }
    cur_ += s;
  }
  void str(const std::string& s) {
    auto it = strings_.find(s);
    if (it != strings_.end()) return get(it->second);
    const size_t bad = utf8_error(s);
    if (bad != std::string::npos)  // the message shows only the valid part
      throw Error("pickle writer: str is not valid UTF-8 (byte " + std::to_string(bad) + " after '" +
                  s.substr(bad > 40 ? bad - 40 : 0, std::min<size_t>(bad, 40)) + "')");
    sized(s, '\x8c', 'X', '\x8d');
    strings_[s] = memoize();
  }
  void global(const PyValue& g) {
    if (g.s.empty() || g.name.empty()) throw Error("pickle writer: a global needs a module and a name ('" + g.s + "." + g.name + "')");
    const std::string key = g.s + "\n" + g.name;
    auto it = globals_.find(key);
    if (it != globals_.end()) return get(it->second);
    str(g.s);
    str(g.name);
    cur_ += '\x93';  // STACK_GLOBAL
    globals_[key] = memoize();
  }
  void global(const char* module, const char* name) {
    PyValue g;
    g.kind = K::Global;
    g.s = module, g.name = name;
    global(g);
  }
  // Elements of a container in Python's batches of 1000 (MARK ... APPENDS / SETITEMS).
  template <class F>
  void batched(size_t n, char one, char many, F&& item) {
    for (size_t start = 0; start < n; start += 1000) {
      const size_t end = std::min(n, start + 1000);
      if (end - start == 1) {
        item(start);
        cur_ += one;
        continue;
      }
      cur_ += '(';
      for (size_t k = start; k < end; ++k) item(k);
      cur_ += many;
    }
  }
  void tuple_of(const std::vector<PyRef>& items) {
    if (items.empty()) {
      cur_ += ')';
      return;
    }
    if (items.size() > 3) cur_ += '(';
    for (auto& x : items) write(x);
    static const char kOp[4] = {0, '\x85', '\x86', '\x87'};
    cur_ += items.size() > 3 ? 't' : kOp[items.size()];
  }
  void dtype(const std::string& descr) {
    auto it = dtypes_.find(descr);
    if (it != dtypes_.end()) return get(it->second);
    global("numpy", "dtype");
    str(descr.substr(1));
    cur_ += "\x89\x88\x87";  // (name, False, True)
    memoize();
    cur_ += 'R';
    dtypes_[descr] = memoize();
    // __setstate__((3, byteorder, None, None, None, -1, -1, 0)): version 3, no subarray / fields.
    cur_ += '(';
    integer(3);
    str(descr.substr(0, 1));
    cur_ += "NNN";
    integer(-1);
    integer(-1);
    integer(0);
    cur_ += 't';
    memoize();
    cur_ += 'b';
  }
  void array(const PyValue& a) {
    const auto [descr, item] = check_descr(a.s);
    uint64_t count = 1;
    for (int64_t d : a.shape) {
      if (d < 0) throw Error("pickle writer: negative array dimension " + std::to_string(d));
      count *= static_cast<uint64_t>(d);
    }
    if (count * item != a.data.size())
      throw Error("pickle writer: array " + descr + " of " + std::to_string(count) + " elements needs " + std::to_string(count * item) +
                  " bytes, got " + std::to_string(a.data.size()));
    // numpy.core.multiarray._reconstruct(ndarray, (0,), b'b'), then
    // __setstate__((1, shape, dtype, is_fortran, raw bytes)).
    global("numpy.core.multiarray", "_reconstruct");
    global("numpy", "ndarray");
    integer(0);
    cur_ += '\x85';
    memoize();
    if (b_memo_ < 0) {  // NumPy hands every array the same b'b' object, so Python memoizes it once
      sized("b", 'C', 'B', '\x8e');
      b_memo_ = memoize();
    } else {
      get(static_cast<uint32_t>(b_memo_));
    }
    cur_ += '\x87';
    memoize();
    cur_ += 'R';
    by_node_[&a] = memoize();
    cur_ += '(';
    integer(1);
    if (a.shape.empty()) {
      cur_ += ')';
    } else {
      if (a.shape.size() > 3) cur_ += '(';
      for (int64_t d : a.shape) integer(d);
      static const char kOp[4] = {0, '\x85', '\x86', '\x87'};
      cur_ += a.shape.size() > 3 ? 't' : kOp[a.shape.size()];
      memoize();
    }
    dtype(descr);
    cur_ += a.fortran ? '\x88' : '\x89';
    sized(a.data, 'C', 'B', '\x8e');
    memoize();
    cur_ += 't';
    memoize();
    cur_ += 'b';
  }

  void write(const PyRef& ref) {
    if (!ref) throw Error("pickle writer: null value");
    commit(false);
    const PyValue& v = *ref;
    switch (v.kind) {
      case K::None: cur_ += 'N'; return;
      case K::Bool: cur_ += v.b ? '\x88' : '\x89'; return;
      case K::Int: integer(v.i); return;
      case K::Float: real(v.f); return;
      case K::Str: str(v.s); return;
      case K::Global: global(v); return;
      default: break;
    }
    if (recall(&v)) return;
    switch (v.kind) {
      case K::Bytes:
        sized(v.s, 'C', 'B', '\x8e');
        by_node_[&v] = memoize();
        return;
      case K::List:
        cur_ += ']';
        by_node_[&v] = memoize();
        batched(v.items.size(), 'a', 'e', [&](size_t k) { write(v.items[k]); });
        return;
      case K::Dict:
        cur_ += '}';
        by_node_[&v] = memoize();
        batched(v.entries.size(), 's', 'u', [&](size_t k) {
          write(v.entries[k].first);
          write(v.entries[k].second);
        });
        return;
      case K::Tuple:
        tuple_of(v.items);
        if (!v.items.empty()) by_node_[&v] = memoize();
        return;
      case K::Object:
        if (!v.callable || v.callable->kind != K::Global) throw Error("pickle writer: an object's class or callable must be a global");
        global(*v.callable);
        tuple_of(v.items);
        if (!v.items.empty()) memoize();
        cur_ += v.b ? '\x81' : 'R';  // NEWOBJ / REDUCE
        by_node_[&v] = memoize();
        if (v.state) {
          write(v.state);
          cur_ += 'b';  // BUILD
        }
        return;
      case K::Array: array(v); return;
      default: throw Error("pickle writer: unknown value kind");
    }
  }

  std::string out_, cur_;
  uint32_t next_memo_ = 0;
  int64_t b_memo_ = -1;
  std::unordered_map<const PyValue*, uint32_t> by_node_;
  std::unordered_map<std::string, uint32_t> strings_, globals_, dtypes_;
};

}  // namespace

std::string pickle_dumps(const PyRef& root) { return Writer().finish(root); }

}  // namespace prix::io
