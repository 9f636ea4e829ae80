// The pickle writer, read back by our own reader (io/pickle.h) and by CPython's `pickle` (Debian's
// /usr/bin/python3 with NumPy): values, sharing, instances of stand-in classes, NumPy arrays,
// frames, and byte-for-byte equality with what `pickle.dumps(protocol=4)` writes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>

#include "../common/run_command.h"
#include "../common/fixture_python.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/io/pickle.h"
#include "prix/io/pickle_writer.h"
#include "io_test_support.h"

using namespace prix;
using namespace prix::io;
namespace fs = std::filesystem;
using K = Value::Kind;

namespace {
const std::string& kPython = test_support::fixture_python();
using test_support::python_has_numpy;

fs::path tmp_dir() {
  fs::path d = fs::temp_directory_path() / ("prix_pickle_writer_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// Runs `code` in Python with `data` = the pickle's bytes and `np` imported; passes when it prints "ok".
void python_check(const std::string& pickle_bytes, const std::string& code, const std::string& name) {
  const fs::path d = tmp_dir();
  write_file_atomic((d / (name + ".pkl")).string(), pickle_bytes);
  write_file_atomic((d / (name + ".py")).string(),
                    "import pickle, sys, types\nimport numpy as np\ndata = open(sys.argv[1], 'rb').read()\n" + code +
                        "\nprint('ok')\n");
  auto r = test_support::run_command(kPython + " " + (d / (name + ".py")).string() + " " + (d / (name + ".pkl")).string());
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("ok"), std::string::npos) << r.out;
}

PyRef scalars() {
  using namespace py;
  std::vector<PyRef> ints;
  for (int64_t v : {int64_t(0), int64_t(255), int64_t(256), int64_t(65535), int64_t(65536), int64_t(-1), int64_t(-256),
                    int64_t(INT32_MIN), int64_t(INT32_MAX), int64_t(INT32_MAX) + 1, int64_t(INT32_MIN) - 1, int64_t(1) << 40,
                    -(int64_t(1) << 40), std::numeric_limits<int64_t>::max(), std::numeric_limits<int64_t>::min()})
    ints.push_back(integer(v));
  std::vector<PyRef> many;
  for (int k = 0; k < 2500; ++k) many.push_back(integer(k));  // three APPENDS batches
  std::vector<std::pair<std::string, PyRef>> big_dict;
  for (int k = 0; k < 1200; ++k) big_dict.emplace_back("k" + std::to_string(k), integer(k));
  auto shared = list({integer(9)});
  return str_dict({
      {"none", none()},
      {"t", boolean(true)},
      {"f", boolean(false)},
      {"ints", list(ints)},
      {"floats", list({real(0.5), real(-1e300), real(std::numeric_limits<double>::infinity()), real(0.0)})},
      {"str", str("h\xc3\xa9llo \xe2\x98\x83")},
      {"empty_str", str("")},
      {"long_str", str(std::string(300, 'x'))},
      {"bytes", bytes(std::string("\x00\xff" "ab", 4))},
      {"long_bytes", bytes(std::string(70000, '\x07'))},  // its own frame
      {"empty_list", list({})},
      {"many", list(many)},
      {"tuples", list({tuple({}), tuple({integer(1)}), tuple({integer(1), integer(2)}),
                       tuple({integer(1), integer(2), integer(3)}), tuple({integer(1), integer(2), integer(3), integer(4)})})},
      {"nested", str_dict({{"a", list({list({str("deep")})})}})},
      {"big_dict", str_dict(big_dict)},
      {"shared", list({shared, shared})},
      {"int_keys", dict({{integer(1), str("one")}, {tuple({integer(2), str("x")}), none()}})},
  });
}

const char* kScalarsPython = R"(
v = pickle.loads(data)
assert v['none'] is None and v['t'] is True and v['f'] is False
assert v['ints'] == [0, 255, 256, 65535, 65536, -1, -256, -2**31, 2**31 - 1, 2**31, -2**31 - 1, 2**40, -2**40, 2**63 - 1, -2**63], v['ints']
assert v['floats'] == [0.5, -1e300, float('inf'), 0.0]
assert v['str'] == 'h\u00e9llo \u2603' and v['empty_str'] == '' and v['long_str'] == 'x' * 300
assert v['bytes'] == b'\x00\xffab' and v['long_bytes'] == b'\x07' * 70000
assert v['empty_list'] == [] and v['many'] == list(range(2500))
assert v['tuples'] == [(), (1,), (1, 2), (1, 2, 3), (1, 2, 3, 4)]
assert v['nested'] == {'a': [['deep']]}
assert v['big_dict'] == {'k%d' % k: k for k in range(1200)} and list(v['big_dict'])[:2] == ['k0', 'k1']
assert v['shared'][0] is v['shared'][1] and v['shared'][0] == [9]
assert v['int_keys'] == {1: 'one', (2, 'x'): None}
)";
}  // namespace

TEST(PickleWriter, ValuesRoundTripThroughOurReader) {
  const std::string b = pickle_dumps(scalars());
  ASSERT_EQ(b.substr(0, 2), std::string("\x80\x04", 2));
  auto pk = unpickle(b, "mem");
  const Value* r = pk->root();
  ASSERT_EQ(r->kind, K::Dict);
  EXPECT_EQ(r->get("none")->kind, K::None);
  EXPECT_TRUE(r->get("t")->b);
  EXPECT_FALSE(r->get("f")->b);
  const Value* ints = r->get("ints");
  ASSERT_EQ(ints->items.size(), 15u);
  EXPECT_EQ(ints->items[2]->i, 256);
  EXPECT_EQ(ints->items[7]->i, INT32_MIN);
  EXPECT_EQ(ints->items[9]->i, int64_t(INT32_MAX) + 1);
  EXPECT_EQ(ints->items[13]->i, std::numeric_limits<int64_t>::max());
  EXPECT_EQ(ints->items[14]->i, std::numeric_limits<int64_t>::min());
  EXPECT_EQ(r->get("floats")->items[1]->f, -1e300);
  EXPECT_TRUE(std::isinf(r->get("floats")->items[2]->f));
  EXPECT_EQ(r->get("str")->s, "h\xc3\xa9llo \xe2\x98\x83");
  EXPECT_EQ(r->get("long_str")->s, std::string(300, 'x'));
  EXPECT_EQ(r->get("bytes")->kind, K::Bytes);
  EXPECT_EQ(r->get("bytes")->s, std::string("\x00\xff" "ab", 4));
  EXPECT_EQ(r->get("long_bytes")->s.size(), 70000u);
  const Value* many = r->get("many");
  ASSERT_EQ(many->items.size(), 2500u);
  EXPECT_EQ(many->items[2499]->i, 2499);
  const Value* tuples = r->get("tuples");
  for (size_t k = 0; k < 5; ++k) {
    ASSERT_EQ(tuples->items[k]->kind, K::Tuple);
    EXPECT_EQ(tuples->items[k]->items.size(), k);
  }
  EXPECT_EQ(r->get("nested")->get("a")->items[0]->items[0]->s, "deep");
  EXPECT_EQ(r->get("big_dict")->entries.size(), 1200u);
  EXPECT_EQ(r->get("big_dict")->get("k1199")->i, 1199);
  const Value* sh = r->get("shared");
  EXPECT_EQ(sh->items[0], sh->items[1]);  // written once, then from the memo
}

TEST(PickleWriter, ValuesLoadInPython) {
  if (!python_has_numpy()) GTEST_SKIP() << kPython << " has no NumPy";
  python_check(pickle_dumps(scalars()), kScalarsPython, "scalars");
}

namespace {
std::string raw_of(const std::vector<double>& v) {
  std::string s(v.size() * 8, '\0');
  std::memcpy(&s[0], v.data(), s.size());
  return s;
}
PyRef arrays() {
  using namespace py;
  std::string i8(16, '\0');
  const int64_t iv[2] = {-1, 2};
  std::memcpy(&i8[0], iv, 16);
  const char be[8] = {0, 0, 0, 1, 0, 0, 1, 0};  // >i4 [1, 256]
  auto f4 = float32_array({2, 3}, {0, 1, 2, 3, 4, 5});
  return str_dict({
      {"f4", f4},
      {"f4_again", f4},
      {"f8", array("<f8", {4}, raw_of({0.25, -1, 1e10, 3}))},
      {"i8", array("<i8", {2}, i8)},
      {"u1", array("|u1", {3}, std::string("\x01\x02\xff", 3))},
      {"b1", array("|b1", {3}, std::string("\x01\x00\x01", 3))},
      {"scalar", array("<f8", {}, raw_of({2.25}))},
      {"fortran", array("<f8", {2, 3}, raw_of({0, 3, 1, 4, 2, 5}), true)},
      {"empty", array("<f4", {0, 3}, "")},
      {"rank4", array("|u1", {1, 1, 2, 1}, std::string("\x05\x06", 2))},
      {"big_endian", array(">i4", {2}, std::string(be, 8))},
  });
}
const char* kArraysPython = R"(
v = pickle.loads(data)
assert v['f4'].dtype == np.float32 and v['f4'].shape == (2, 3) and (v['f4'] == np.arange(6, dtype=np.float32).reshape(2, 3)).all()
assert v['f4'] is v['f4_again']
assert v['f8'].dtype == np.float64 and v['f8'].tolist() == [0.25, -1, 1e10, 3]
assert v['i8'].dtype == np.int64 and v['i8'].tolist() == [-1, 2]
assert v['u1'].dtype == np.uint8 and v['u1'].tolist() == [1, 2, 255]
assert v['b1'].dtype == np.bool_ and v['b1'].tolist() == [True, False, True]
assert v['scalar'].shape == () and float(v['scalar']) == 2.25
assert v['fortran'].flags['F_CONTIGUOUS'] and v['fortran'].tolist() == [[0, 1, 2], [3, 4, 5]]
assert v['empty'].shape == (0, 3) and v['empty'].dtype == np.float32
assert v['rank4'].shape == (1, 1, 2, 1) and v['rank4'].ravel().tolist() == [5, 6]
# NumPy 1.24 loads a '>i4' pickle (its own too) as native '<i4' holding the same values
assert v['big_endian'].dtype.kind == 'i' and v['big_endian'].dtype.itemsize == 4 and v['big_endian'].tolist() == [1, 256]
)";
}  // namespace

TEST(PickleWriter, NumpyArraysRoundTripThroughOurReader) {
  auto pk = unpickle(pickle_dumps(arrays()), "mem");
  const Value* r = pk->root();
  const Value* f4 = r->get("f4");
  ASSERT_EQ(f4->kind, K::Array);
  EXPECT_EQ(f4->array->descr, "<f4");
  EXPECT_EQ(f4->array->shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(test_support::bytes_as<float>(f4->array->bytes), (std::vector<float>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(r->get("f4_again"), f4);
  EXPECT_EQ(test_support::bytes_as<double>(r->get("f8")->array->bytes), (std::vector<double>{0.25, -1, 1e10, 3}));
  EXPECT_EQ(test_support::bytes_as<int64_t>(r->get("i8")->array->bytes), (std::vector<int64_t>{-1, 2}));
  EXPECT_EQ(r->get("u1")->array->descr, "|u1");
  EXPECT_EQ(r->get("b1")->array->descr, "|b1");
  EXPECT_TRUE(r->get("scalar")->array->shape.empty());
  EXPECT_TRUE(r->get("fortran")->array->fortran);
  EXPECT_EQ(r->get("empty")->array->shape, (std::vector<int64_t>{0, 3}));
  EXPECT_EQ(r->get("rank4")->array->shape, (std::vector<int64_t>{1, 1, 2, 1}));
  EXPECT_EQ(r->get("big_endian")->array->descr, ">i4");
}

TEST(PickleWriter, NumpyArraysLoadInPython) {
  if (!python_has_numpy()) GTEST_SKIP() << kPython << " has no NumPy";
  python_check(pickle_dumps(arrays()), kArraysPython, "arrays");
}

// Instances as `pickle` writes a plain class (NEWOBJ + BUILD of __dict__), loaded into stand-in
// classes; a REDUCE call; and the same bytes CPython writes for the same objects.
TEST(PickleWriter, InstancesAndBytesEqualToCPython) {
  if (!python_has_numpy()) GTEST_SKIP() << kPython << " has no NumPy";
  using namespace py;
  auto point = global("fake_pkg.geometry", "Point");
  auto unit = instance(point, str_dict({{"x", real(0.0)}, {"y", real(1.0)}}));
  auto root = str_dict({
      {"a", instance(point, str_dict({{"x", real(1.5)}, {"y", integer(-2)}}))},
      {"unit", unit},
      {"unit2", unit},
      {"arr", float32_array({2, 3}, {0, 1, 2, 3, 4, 5})},
      {"c", reduce(global("builtins", "complex"), {real(1.0), real(2.0)})},
  });
  const std::string b = pickle_dumps(root);
  const std::string stand_in = R"(
from dataclasses import dataclass
for n in ['fake_pkg', 'fake_pkg.geometry']: sys.modules[n] = types.ModuleType(n)
@dataclass
class Point:
    x: float = 0.0
    y: float = 0.0
Point.__module__ = 'fake_pkg.geometry'
sys.modules['fake_pkg.geometry'].Point = Point
)";
  python_check(b, stand_in + R"(
v = pickle.loads(data)
assert isinstance(v['a'], Point) and v['a'].x == 1.5 and v['a'].y == -2
assert v['unit'] is v['unit2'] and v['unit'] == Point(0.0, 1.0)
assert v['c'] == 1 + 2j
# the same objects through CPython: byte for byte what we wrote
u = Point(0.0, 1.0)
same = {'a': Point(1.5, -2), 'unit': u, 'unit2': u, 'arr': np.arange(6, dtype=np.float32).reshape(2, 3), 'c': 1 + 2j}
theirs = pickle.dumps(same, protocol=4)
assert data == theirs, (data, theirs)
)", "instances");
}

TEST(PickleWriter, RefusesWhatPythonCouldNotLoad) {
  using namespace py;
  EXPECT_THROW(pickle_dumps(str("bad \xff utf8")), Error);
  EXPECT_THROW(pickle_dumps(str("\xed\xa0\x80")), Error);  // a UTF-16 surrogate
  EXPECT_THROW(pickle_dumps(str("\xc0\xaf")), Error);      // overlong
  EXPECT_THROW(pickle_dumps(array("<f4", {2, 3}, std::string(20, '\0'))), Error);
  EXPECT_THROW(pickle_dumps(array("<U5", {1}, std::string(20, '\0'))), Error);
  EXPECT_THROW(pickle_dumps(array("|f4", {1}, std::string(4, '\0'))), Error);
  EXPECT_THROW(pickle_dumps(array("<f4", {-1}, "")), Error);
  EXPECT_THROW(pickle_dumps(instance(str("not a class"), none())), Error);
  EXPECT_THROW(pickle_dumps(global("", "x")), Error);
  EXPECT_THROW(pickle_dumps(nullptr), Error);
  EXPECT_NO_THROW(pickle_dumps(str("\xf0\x9f\x9a\x97 ok")));
}
