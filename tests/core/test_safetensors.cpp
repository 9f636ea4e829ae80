#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/core/safetensors.h"
#include "../common/scratch.h"

using namespace prix;

namespace {
StTensor make(DType d, std::vector<int64_t> shape) {
  StTensor t;
  t.dtype = d;
  t.shape = shape;
  t.bytes.assign(t.numel() * dtype_size(d), '\0');
  for (size_t i = 0; i < t.bytes.size(); ++i) t.bytes[i] = (char)(i * 7 + 1);
  return t;
}
// Builds a file from a hand-written header (the oracle for the on-disk layout).
std::string raw_file(const std::string& header, const std::string& data) {
  std::string out(8, '\0');
  uint64_t n = header.size();
  std::memcpy(&out[0], &n, 8);  // little-endian host
  return out + header + data;
}
void expect_parse_error(const std::string& bytes, const std::string& needle) {
  try {
    parse_safetensors(bytes, "bad.safetensors");
    ADD_FAILURE() << "accepted a bad file (" << needle << ")";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.safetensors"), std::string::npos);
  }
}
}  // namespace

TEST(Safetensors, RoundTripAllDtypesAndMetadata) {
  SafeTensors st;
  st.metadata["format"] = "pt";
  st.metadata["config"] = "a: 1\nb: two";
  DType all[] = {DType::F32, DType::F16, DType::BF16, DType::I64, DType::U8, DType::BOOL, DType::F64, DType::I32};
  int i = 0;
  for (DType d : all) st.add("t" + std::to_string(i++), make(d, {2, 3}));
  st.add("scalar", make(DType::I64, {}));
  st.add("empty", make(DType::F32, {0, 4}));
  auto back = parse_safetensors(serialize_safetensors(st), "mem");
  EXPECT_EQ(back.metadata, st.metadata);
  ASSERT_EQ(back.tensors.size(), st.tensors.size());
  for (size_t k = 0; k < st.tensors.size(); ++k) {
    EXPECT_EQ(back.tensors[k].first, st.tensors[k].first);
    EXPECT_EQ(back.tensors[k].second.dtype, st.tensors[k].second.dtype);
    EXPECT_EQ(back.tensors[k].second.shape, st.tensors[k].second.shape);
    EXPECT_EQ(back.tensors[k].second.bytes, st.tensors[k].second.bytes);
  }
}

TEST(Safetensors, ReadsAHandWrittenFile) {
  // Two F32 values 1.0, 2.0 and a U8 tensor, as the reference format lays them out.
  float v[2] = {1.0f, 2.0f};
  std::string data((const char*)v, 8);
  data += std::string("\x05\x06\x07", 3);
  std::string h = R"({"__metadata__":{"k":"v"},"b":{"dtype":"U8","shape":[3],"data_offsets":[8,11]},"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})";
  auto st = parse_safetensors(raw_file(h, data), "hand");
  ASSERT_EQ(st.tensors.size(), 2u);
  EXPECT_EQ(st.tensors[0].first, "a");  // sorted by offset
  float got[2];
  std::memcpy(got, st.find("a")->bytes.data(), 8);
  EXPECT_EQ(got[0], 1.0f);
  EXPECT_EQ(got[1], 2.0f);
  EXPECT_EQ(st.find("b")->bytes, std::string("\x05\x06\x07", 3));
  EXPECT_EQ(st.metadata.at("k"), "v");
}

TEST(Safetensors, WriterOutputHeaderIsAlignedAndValidJson) {
  SafeTensors st;
  st.add("x", make(DType::F16, {3}));
  auto bytes = serialize_safetensors(st);
  uint64_t n;
  std::memcpy(&n, bytes.data(), 8);
  EXPECT_EQ((8 + n) % 8, 0u);
  auto j = nlohmann::json::parse(bytes.substr(8, n));
  EXPECT_EQ(j["x"]["dtype"], "F16");
  EXPECT_EQ(j["x"]["data_offsets"][1], 6);
}

TEST(Safetensors, HostileAndTruncatedFilesAreClearErrors) {
  SafeTensors st;
  st.add("w", make(DType::F32, {4, 4}));
  const std::string good = serialize_safetensors(st);
  expect_parse_error(good.substr(0, 4), "shorter than 8 bytes");
  expect_parse_error(good.substr(0, 20), "truncated");
  expect_parse_error(good.substr(0, good.size() - 1), "truncated file");
  std::string huge = good;
  uint64_t big = 1ull << 62;
  std::memcpy(&huge[0], &big, 8);
  expect_parse_error(huge, "implausible");
  expect_parse_error(raw_file("{not json", ""), "corrupt safetensors header JSON");
  expect_parse_error(raw_file("[1,2]", ""), "not a JSON object");
  expect_parse_error(raw_file(R"({"a":{"dtype":"Q7","shape":[1],"data_offsets":[0,4]}})", std::string(4, 0)), "unsupported");
  expect_parse_error(raw_file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,4]}})", std::string(4, 0)), "does not match shape");
  expect_parse_error(raw_file(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,0]}})", std::string(4, 0)), "begin > end");
  expect_parse_error(raw_file(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", std::string(4, 0)), "non-negative");
  expect_parse_error(raw_file(R"({"a":{"dtype":"F32","shape":[1]}})", std::string(4, 0)), "data_offsets");
  expect_parse_error(raw_file(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
                              std::string(8, 0)),
                     "overlaps");
  expect_parse_error(raw_file(R"({"__metadata__":{"k":1}})", ""), "not a string");
  expect_parse_error(raw_file(R"({"a":{"dtype":"F32","shape":[4294967296,4294967296,4294967296],"data_offsets":[0,4]}})",
                              std::string(4, 0)),
                     "overflows");
}

TEST(Safetensors, FileWriteIsAtomicAndReadable) {
  const std::string p = prix::test_support::scratch_path("st_atomic.safetensors");
  SafeTensors st;
  st.add("a", make(DType::I64, {5}));
  write_safetensors(p, st);
  EXPECT_EQ(read_safetensors(p).find("a")->bytes, st.find("a")->bytes);
  EXPECT_THROW(read_safetensors(prix::test_support::scratch_path("nope.safetensors")), FileError);
}
