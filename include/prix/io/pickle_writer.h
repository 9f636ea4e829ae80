// A torch-free writer of Python pickles, for files that Python programs load with `pickle.load`
// (NAVSIM's leaderboard submission, eval/navsim_submission.h). The counterpart of io/pickle.h.
//
// Values are an immutable tree of shared PyValue nodes built with the py:: helpers. A node that
// appears twice in the tree is written once and referenced from the memo afterwards, so Python
// gets one shared object, as it would for an object referenced twice (strings are also shared by
// value; classes by name; dtypes by descr).
//
// Protocol 4, the default of every Python >= 3.8 and so what NAVSIM's own
// run_create_submission_pickle.py writes: SHORT_BINUNICODE / BINUNICODE8, STACK_GLOBAL, MEMOIZE
// and 64 KiB frames, readable by Python >= 3.4. Instances are written the way `pickle` writes a
// plain class (dataclasses included): cls, args, NEWOBJ, then the `__dict__` state and BUILD.
// NumPy arrays are written as NumPy 1.x pickles them (numpy.core.multiarray._reconstruct +
// numpy.dtype + __setstate__ tuple), which NumPy 2 still loads.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace prix::io {

struct PyValue;
using PyRef = std::shared_ptr<const PyValue>;

struct PyValue {
  enum class Kind { None, Bool, Int, Float, Str, Bytes, List, Tuple, Dict, Global, Object, Array };
  Kind kind = Kind::None;
  bool b = false;  // Bool; Object: true = NEWOBJ (cls(*args) via cls.__new__), false = REDUCE (callable(*args))
  int64_t i = 0;
  double f = 0;
  std::string s;     // Str (UTF-8), Bytes; Global: module; Array: NumPy descr ("<f4", "|u1", "|b1")
  std::string name;  // Global: qualified name inside the module
  std::vector<PyRef> items;                     // List, Tuple; Object: constructor args
  std::vector<std::pair<PyRef, PyRef>> entries;  // Dict, in insertion order
  PyRef callable;                               // Object: the class (NEWOBJ) or function (REDUCE), a Global
  PyRef state;                                  // Object: BUILD state (a Dict of __dict__ for plain classes) or null
  std::vector<int64_t> shape;                   // Array
  bool fortran = false;                         // Array: bytes are in Fortran order
  std::string data;                             // Array: raw little-endian element bytes
};

namespace py {
PyRef none();
PyRef boolean(bool v);
PyRef integer(int64_t v);
PyRef real(double v);
PyRef str(std::string utf8);  // must be valid UTF-8 (pickle_dumps refuses otherwise)
PyRef bytes(std::string raw);
PyRef list(std::vector<PyRef> items);
PyRef tuple(std::vector<PyRef> items);
PyRef dict(std::vector<std::pair<PyRef, PyRef>> entries);
PyRef str_dict(std::vector<std::pair<std::string, PyRef>> entries);  // keys as str
PyRef global(std::string module, std::string name);
// An instance of `cls` as `pickle` writes a plain class: NEWOBJ(cls, args) then BUILD(state).
PyRef instance(PyRef cls, PyRef state, std::vector<PyRef> args = {});
// callable(*args), then BUILD(state) when state is set.
PyRef reduce(PyRef callable, std::vector<PyRef> args, PyRef state = nullptr);
// A NumPy array: descr of a numeric type ([<>|][biuf]N), C-order (or Fortran) element bytes.
PyRef array(std::string descr, std::vector<int64_t> shape, std::string data, bool fortran = false);
PyRef float32_array(std::vector<int64_t> shape, const std::vector<float>& values);
}  // namespace py

// The pickle of `root` (protocol 4). Throws prix::Error for a value Python could not load: invalid
// UTF-8 in a str, an array whose bytes do not match its shape and dtype, an unsupported dtype, a
// Global with an empty name, an Object whose callable is not a Global.
std::string pickle_dumps(const PyRef& root);

}  // namespace prix::io
