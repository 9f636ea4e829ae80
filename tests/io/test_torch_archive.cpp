// torch.save files (zip and legacy) written by PyTorch (scripts/make_torch_fixtures.py), read
// without PyTorch; values compared with hand values or the script's value formula.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <cstdio>
#include <set>
#include <tuple>
#include <unistd.h>
#include <zip.h>

#include "fixture_values.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/io/checkpoint.h"
#include "prix/io/sha256.h"
#include "prix/io/torch_archive.h"
#include "io_test_support.h"

using namespace prix;
using namespace prix::io;
using K = Value::Kind;

namespace {
using test_support::B;
std::string fixture_path(const std::string& name) { return test_support::torch_fixture_path(name); }

template <class T>
std::vector<T> as(const StTensor& t) {
  return test_support::bytes_as<T>(t.bytes);
}
float half_to_float(uint16_t h) {  // IEEE binary16, the test's own decoder
  const int e = (h >> 10) & 0x1F, m = h & 0x3FF;
  float v = e == 0 ? std::ldexp((float)m, -24) : e == 31 ? INFINITY : std::ldexp((float)(m | 0x400), e - 25);
  return (h & 0x8000) ? -v : v;
}
float bf16_to_float(uint16_t b) {
  uint32_t u = (uint32_t)b << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
std::vector<float> floats_of(const StTensor& t) {
  if (t.dtype == DType::F32) return as<float>(t);
  std::vector<float> out;
  for (uint16_t h : as<uint16_t>(t)) out.push_back(t.dtype == DType::F16 ? half_to_float(h) : bf16_to_float(h));
  return out;
}

std::map<std::string, StTensor> tensors_of(const TorchFile& f, const Value* v, const std::string& src) {
  std::map<std::string, StTensor> out;
  for (auto& nt : collect_tensors(v)) out[nt.name] = materialize(*nt.tensor, src, nt.name);
  return out;
}

void check_views(const std::string& file, const std::string& format) {
  SCOPED_TRACE(file);
  auto f = read_torch_file(fixture_path(file));
  EXPECT_EQ(f.format, format);
  ASSERT_EQ(f.root()->kind, K::Dict);
  EXPECT_TRUE(f.root()->b);  // OrderedDict
  auto t = tensors_of(f, f.root(), file);
  std::vector<float> base(24);
  for (int i = 0; i < 24; ++i) base[i] = (float)i;
  EXPECT_EQ(as<float>(t["base"]), base);
  EXPECT_EQ(as<float>(t["rows"]), (std::vector<float>{6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17}));
  EXPECT_EQ(t["transposed"].shape, (std::vector<int64_t>{6, 4}));
  EXPECT_EQ(as<float>(t["transposed"]),
            (std::vector<float>{0, 6, 12, 18, 1, 7, 13, 19, 2, 8, 14, 20, 3, 9, 15, 21, 4, 10, 16, 22, 5, 11, 17, 23}));
  EXPECT_EQ(as<float>(t["column"]), (std::vector<float>{2, 8, 14, 20}));
  EXPECT_EQ(as<float>(t["strided"]), (std::vector<float>{1, 3, 5, 13, 15, 17}));
  EXPECT_TRUE(t["scalar"].shape.empty());
  EXPECT_EQ(as<float>(t["scalar"]), (std::vector<float>{3.5f}));
  EXPECT_EQ(t["empty"].shape, (std::vector<int64_t>{0, 3}));
  EXPECT_EQ(as<double>(t["f64"]), (std::vector<double>{0.1, -2.0}));
  EXPECT_EQ(t["f16"].dtype, DType::F16);
  EXPECT_EQ(floats_of(t["f16"]), (std::vector<float>{1.5f, -0.25f}));
  EXPECT_EQ(t["bf16"].dtype, DType::BF16);
  EXPECT_EQ(floats_of(t["bf16"]), (std::vector<float>{3.0f, -0.5f}));
  EXPECT_EQ(as<int64_t>(t["i64"]), (std::vector<int64_t>{-5, int64_t(1) << 40}));
  EXPECT_EQ(as<int32_t>(t["i32"]), (std::vector<int32_t>{7, -8}));
  EXPECT_EQ(t["u8"].bytes, B("\x00\xff"));
  EXPECT_EQ(t["bool"].dtype, DType::BOOL);
  EXPECT_EQ(t["bool"].bytes, B("\x01\x00\x01"));
  // Views share one storage with `base`.
  std::set<const Storage*> storages;
  for (auto& nt : collect_tensors(f.root()))
    if (nt.name == "base" || nt.name == "rows" || nt.name == "transposed") storages.insert(nt.tensor->storage.get());
  EXPECT_EQ(storages.size(), 1u);
}
}  // namespace

TEST(TorchArchive, ZipViewsStridesDtypes) { check_views("views.pth", "zip"); }
TEST(TorchArchive, LegacyViewsStridesDtypes) { check_views("views_legacy.pth", "legacy"); }

TEST(TorchArchive, LightningCheckpoint) {
  auto f = read_torch_file(fixture_path("micro.ckpt"));
  const Value* sd = f.root()->get("state_dict");
  ASSERT_NE(sd, nullptr);
  auto t = tensors_of(f, sd, "micro.ckpt");
  ASSERT_GT(t.size(), 100u);
  const std::string prefix = "agent._transfuser_model.";
  for (auto& [name, st] : t) {
    ASSERT_EQ(name.rfind(prefix, 0), 0u) << name;
    const std::string k = name.substr(prefix.size());
    if (st.dtype == DType::I64) EXPECT_EQ(as<int64_t>(st), test::fixture_ints(k, st.numel())) << k;
    else {
      ASSERT_EQ(st.dtype, DType::F32) << k;
      EXPECT_EQ(as<float>(st), test::fixture_floats(k, st.numel())) << k;  // bit-exact
    }
  }
  // The rest of a Lightning checkpoint is read too, unknown classes included.
  EXPECT_EQ(f.root()->get("epoch")->i, 3);
  const Value* opt = f.root()->get("optimizer_states");
  ASSERT_EQ(opt->kind, K::List);
  const Value* st0 = opt->items.at(0)->get("state");
  ASSERT_NE(st0, nullptr);
  ASSERT_FALSE(st0->entries.empty());
  EXPECT_EQ(st0->entries[0].second->get("exp_avg")->kind, K::Tensor);
  const Value* cfg = f.root()->get("hyper_parameters")->get("config");
  ASSERT_EQ(cfg->kind, K::Object);
  EXPECT_EQ(cfg->s, "__main__.FixtureAgentConfig");
  EXPECT_EQ(cfg->state->get("lr")->f, 1e-4);
  EXPECT_EQ(f.root()->get("hyper_parameters")->get("seed")->kind, K::BigInt);
}

TEST(TorchArchive, HalfAndLegacyBf16StateDicts) {
  for (auto [file, dt, prefix] : {std::make_tuple("micro_f16.pth", DType::F16, "_transfuser_model."),
                                  std::make_tuple("micro_bf16_legacy.pth", DType::BF16, "")}) {
    auto f = read_torch_file(fixture_path(file));
    auto t = tensors_of(f, f.root(), file);
    ASSERT_GT(t.size(), 100u);
    for (auto& [name, st] : t) {
      std::string k = name.substr(std::string(prefix).size());
      if (st.dtype == DType::I64) continue;
      ASSERT_EQ(st.dtype, dt) << name;
      EXPECT_EQ(floats_of(st), test::fixture_floats(k, st.numel())) << name;  // exact: k/512 fits both
    }
  }
}

TEST(TorchArchive, SerializeRoundTrip) {
  StTensor a;
  a.dtype = DType::F32;
  a.shape = {2, 3};
  for (int i = 0; i < 6; ++i) {
    float v = 0.5f * i - 1;
    a.bytes.append(reinterpret_cast<const char*>(&v), 4);
  }
  StTensor b;
  b.dtype = DType::I64;
  b.shape = {};
  int64_t big = int64_t(1) << 40;
  b.bytes.assign(reinterpret_cast<const char*>(&big), 8);
  for (std::string wrap : {"", "state_dict"}) {
    std::string zip = serialize_torch_zip({{"x.w", a}, {"n", b}}, wrap);
    auto f = parse_torch_file(std::make_shared<std::string>(zip), "mem.zip");
    const Value* d = wrap.empty() ? f.root() : f.root()->get(wrap);
    ASSERT_NE(d, nullptr);
    auto t = tensors_of(f, d, "mem");
    EXPECT_EQ(t["x.w"].bytes, a.bytes);
    EXPECT_EQ(t["x.w"].shape, a.shape);
    EXPECT_EQ(t["n"].bytes, b.bytes);
    // Every record's data starts on a 64-byte boundary (local header 30 + name + extra).
    size_t pos = 0;
    while ((pos = zip.find(B("PK\x03\x04"), pos)) != std::string::npos) {
      uint16_t nl, el;
      std::memcpy(&nl, &zip[pos + 26], 2);
      std::memcpy(&el, &zip[pos + 28], 2);
      EXPECT_EQ((pos + 30 + nl + el) % 64, 0u);
      pos += 4;
    }
  }
}

TEST(TorchArchive, HostileArchives) {
  // _rebuild_tensor_v2 of 4 floats with stride 2: reads element 6 of a 4-element storage.
  const std::string pkl = B("\x80\x02" "ctorch._utils\n_rebuild_tensor_v2\n((X\x07\x00\x00\x00" "storage" "ctorch\nFloatStorage\n"
                            "X\x01\x00\x00\x00" "0" "X\x03\x00\x00\x00" "cpu" "K\x04tQK\x00K\x04\x85K\x02\x85\x89)tR.");
  const std::string data(16, '\0');
  auto f = parse_torch_file(std::make_shared<std::string>(write_stored_zip({{"a/data.pkl", pkl}, {"a/data/0", data}})), "z");
  ASSERT_EQ(f.root()->kind, K::Tensor);
  EXPECT_THROW(materialize(*f.root()->tensor, "z", "t"), FileError);
  // Storage shorter than the pickle says.
  EXPECT_THROW(parse_torch_file(std::make_shared<std::string>(write_stored_zip({{"a/data.pkl", pkl}, {"a/data/0", data.substr(0, 8)}})), "z"),
               FileError);
  // Storage missing.
  EXPECT_THROW(parse_torch_file(std::make_shared<std::string>(write_stored_zip({{"a/data.pkl", pkl}})), "z"), FileError);
  // A zip entry with a lying size: the central directory claims 2 GB for data/0.
  std::string zip = write_stored_zip({{"a/data.pkl", pkl}, {"a/data/0", data}});
  size_t cd = zip.find(B("PK\x01\x02" "\x14\x00\x14\x00"), zip.find("a/data/0") + 8);
  ASSERT_NE(cd, std::string::npos);
  zip[cd + 24 + 3] = 0x7f;  // uncompressed size, high byte
  EXPECT_THROW(parse_torch_file(std::make_shared<std::string>(zip), "lying.pth"), FileError);
  // Every truncation of a real file is an error, never a crash.
  const std::string real = read_file(fixture_path("views_legacy.pth"));
  for (size_t n = 0; n < real.size(); n += 7)
    EXPECT_THROW(parse_torch_file(std::make_shared<std::string>(real.substr(0, n)), "cut.pth"), FileError) << n;
  const std::string rz = read_file(fixture_path("views.pth"));
  for (size_t n = 0; n < rz.size(); n += 97)
    EXPECT_THROW(parse_torch_file(std::make_shared<std::string>(rz.substr(0, n)), "cut.pth"), FileError) << n;
}

TEST(Sha256, KnownDigests) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Checkpoint, OfficialNameRule) {
  // Every "agent." goes (as the official loader's replace), then the model root.
  EXPECT_EQ(io::official_name("agent._transfuser_model._backbone.encoder.conv1.weight"), "_backbone.encoder.conv1.weight");
  EXPECT_EQ(io::official_name("_transfuser_model._agent_head._mlp_states.0.weight"), "_agent_head._mlp_states.0.weight");
  EXPECT_EQ(io::official_name("agent._transfuser_model._trajectory_head.diff_decoder.layers.0.cross_agent_attention.attn.in_proj_weight"),
            "_trajectory_head.diff_decoder.layers.0.cross_agent_attention.attn.in_proj_weight");
  EXPECT_EQ(io::official_name("bev_proj.0.weight"), "bev_proj.0.weight");
  EXPECT_EQ(io::official_name("module.agent.x"), "module.x");  // no other prefix is guessed
}

TEST(Checkpoint, HalfBfloatDoubleToF32) {
  auto make = [](DType d, std::vector<uint16_t> v) {
    StTensor t;
    t.dtype = d;
    t.shape = {(int64_t)v.size()};
    t.bytes.assign(reinterpret_cast<const char*>(v.data()), v.size() * 2);
    return t;
  };
  // F16: 1.0, -2.0, smallest subnormal 2^-24, 65504 (max), +inf, 0
  StTensor h = make(DType::F16, {0x3C00, 0xC000, 0x0001, 0x7BFF, 0x7C00, 0x0000});
  ASSERT_TRUE(io::to_f32(h));
  EXPECT_EQ(h.dtype, DType::F32);
  auto f = as<float>(h);
  EXPECT_EQ(f[0], 1.0f);
  EXPECT_EQ(f[1], -2.0f);
  EXPECT_EQ(f[2], std::ldexp(1.0f, -24));
  EXPECT_EQ(f[3], 65504.0f);
  EXPECT_TRUE(std::isinf(f[4]));
  EXPECT_EQ(f[5], 0.0f);
  StTensor nan = make(DType::F16, {0x7E00});
  io::to_f32(nan);
  EXPECT_TRUE(std::isnan(as<float>(nan)[0]));
  StTensor b = make(DType::BF16, {0x3F80, 0xC0A0});  // 1.0, -5.0
  io::to_f32(b);
  EXPECT_EQ(as<float>(b), (std::vector<float>{1.0f, -5.0f}));
  StTensor d;
  d.dtype = DType::F64;
  d.shape = {2};
  double dv[2] = {0.1, -3.0};
  d.bytes.assign(reinterpret_cast<const char*>(dv), 16);
  io::to_f32(d);
  EXPECT_EQ(as<float>(d), (std::vector<float>{0.1f, -3.0f}));
  StTensor i;
  i.dtype = DType::I64;
  EXPECT_FALSE(io::to_f32(i));
}

// Limits on what an archive may demand (issue 35): a compressed storage is refused before it is
// expanded (a 408 KB .pth expanded to 400 MB took 1 GB), and lying sizes or offsets say what they
// mean instead of libzip's "No such file".
namespace {
// A zip written by libzip itself, each entry deflated or stored as asked.
std::string libzip_archive(const std::vector<std::tuple<std::string, std::string, bool>>& entries) {
  const std::string path = ::testing::TempDir() + "/prix_deflated_" + std::to_string(::getpid()) + ".zip";
  std::remove(path.c_str());
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  EXPECT_NE(z, nullptr);
  for (auto& [name, bytes, deflate] : entries) {
    zip_source_t* src = zip_source_buffer(z, bytes.data(), bytes.size(), 0);
    const zip_int64_t i = zip_file_add(z, name.c_str(), src, ZIP_FL_OVERWRITE);
    EXPECT_GE(i, 0);
    zip_set_file_compression(z, (zip_uint64_t)i, deflate ? ZIP_CM_DEFLATE : ZIP_CM_STORE, deflate ? 9 : 0);
  }
  EXPECT_EQ(zip_close(z), 0);
  std::string out = read_file(path);
  std::remove(path.c_str());
  return out;
}
std::string message_of(const std::string& bytes, const std::string& name) {
  try {
    parse_torch_file(std::make_shared<std::string>(bytes), name);
  } catch (const FileError& e) {
    return e.what();
  }
  return "(no error)";
}
// _rebuild_tensor_v2 of a FloatStorage "0" with `n` elements.
std::string float_tensor_pickle(uint32_t n) {
  std::string cnt = "J" + std::string(reinterpret_cast<const char*>(&n), 4);
  return B("\x80\x02" "ctorch._utils\n_rebuild_tensor_v2\n((X\x07\x00\x00\x00" "storage" "ctorch\nFloatStorage\n"
           "X\x01\x00\x00\x00" "0" "X\x03\x00\x00\x00" "cpu") + cnt + B("tQK\x00") + cnt + B("\x85K\x01\x85\x89)tR.");
}
}  // namespace

TEST(TorchArchive, CompressedStoragesAreRefusedBeforeExpanding) {
  const uint32_t n = 12u << 20;  // 48 MB of zeros deflate to ~50 KB
  const std::string zeros(size_t(n) * 4, '\0');
  const std::string bomb = libzip_archive({{"a/data.pkl", float_tensor_pickle(n), false}, {"a/data/0", zeros, true}});
  EXPECT_LT(bomb.size(), 200u * 1000);
  EXPECT_EQ(message_of(bomb, "bomb.pth"), "bomb.pth: storage 'a/data/0' is compressed (torch.save stores tensors uncompressed; "
                                          "refused, as it could expand to 50331648 bytes)");
  // The same archive stored reads, and a deflated data.pkl (not a storage) is still fine.
  const std::string small(16, '\0');
  auto ok = parse_torch_file(std::make_shared<std::string>(libzip_archive({{"a/data.pkl", float_tensor_pickle(4), true},
                                                                         {"a/data/0", small, false}})), "ok.pth");
  ASSERT_EQ(ok.root()->kind, K::Tensor);
  EXPECT_EQ(materialize(*ok.root()->tensor, "ok.pth", "t").numel(), 4);
}

TEST(TorchArchive, LyingSizesAndOffsetsSayWhatTheyMean) {
  const std::string pkl = float_tensor_pickle(4);
  const std::string good = write_stored_zip({{"a/data.pkl", pkl}, {"a/data/0", std::string(16, '\0')}});
  const size_t cd = good.find(B("PK\x01\x02"));
  ASSERT_NE(cd, std::string::npos);
  auto put32 = [](std::string s, size_t at, uint32_t v) {
    std::memcpy(&s[at], &v, 4);
    return s;
  };
  // zip64 markers (0xffffffff sizes) with no zip64 record: libzip said "No such file".
  std::string z64 = put32(put32(good, cd + 20, 0xffffffffu), cd + 24, 0xffffffffu);
  EXPECT_EQ(message_of(z64, "z64.pth"), "z64.pth: not a readable zip archive: its directory does not match its data (a truncated "
                                        "or altered file; libzip: No such file)");
  // A local header offset past the data.
  EXPECT_EQ(message_of(put32(good, cd + 42, 0x7fffffu), "off.pth"),
            "off.pth: cannot open entry 'a/data.pkl': its local header is missing or does not match the directory (a truncated or "
            "altered file; libzip: Invalid argument)");
  // The central directory's size.
  const size_t eocd = good.rfind(B("PK\x05\x06"));
  EXPECT_EQ(message_of(put32(good, eocd + 12, 0x7fffffffu), "cd.pth").find("cd.pth: not a readable zip archive: its directory does not match"),
            0u);
}
