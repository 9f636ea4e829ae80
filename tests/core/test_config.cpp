#include <gtest/gtest.h>

#include "prix/core/atomic_file.h"
#include "prix/core/config.h"
#include "../common/scratch.h"

using namespace prix;

namespace {
struct Cfg {
  int n = 3;
  double rate_hz = 2.0;
  std::string mode = "a";
  int inner_k = 1;
};
Cfg load(const std::string& yaml) {
  Cfg c;
  auto r = ConfigReader::from_string(yaml, "test.yaml");
  r.get("n", c.n, 1, 10);
  r.get("rate_hz", c.rate_hz);
  r.get_choice("mode", c.mode, {"a", "b"});
  auto in = r.child("inner");
  in.get("k", c.inner_k);
  in.finish();
  r.finish();
  return c;
}
std::string error_of(const std::string& yaml) {
  try {
    load(yaml);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, DefaultsKeptAndValuesRead) {
  auto c = load("inner: {}\n");
  EXPECT_EQ(c.n, 3);
  EXPECT_EQ(c.mode, "a");
  c = load("n: 7\nrate_hz: 10\nmode: b\ninner: {k: 5}\n");
  EXPECT_EQ(c.n, 7);
  EXPECT_DOUBLE_EQ(c.rate_hz, 10.0);
  EXPECT_EQ(c.mode, "b");
  EXPECT_EQ(c.inner_k, 5);
}

TEST(Config, UnknownKeysAndBadValuesAreErrorsNamingTheField) {
  EXPECT_EQ(error_of("nn: 3\n"), "test.yaml: nn: unknown key");
  EXPECT_EQ(error_of("inner: {j: 3}\n"), "test.yaml: inner.j: unknown key");
  EXPECT_NE(error_of("n: 11\n").find("test.yaml: n: value 11 is outside [1, 10]"), std::string::npos);
  EXPECT_NE(error_of("n: abc\n").find("test.yaml: n: cannot read"), std::string::npos);
  EXPECT_NE(error_of("mode: c\n").find("unknown value 'c' (valid: a, b)"), std::string::npos);
  EXPECT_NE(error_of("n: [1\n").find("invalid YAML"), std::string::npos);
  EXPECT_NE(error_of("- 1\n- 2\n").find("expected a mapping"), std::string::npos);
}

TEST(Config, DuplicateKeysEmptyValuesAndEmptyFilesAreErrors) {
  EXPECT_EQ(error_of("n: 3\nn: 4\n"), "test.yaml: n: duplicate key");
  EXPECT_EQ(error_of("inner: {k: 1, k: 2}\n"), "test.yaml: inner.k: duplicate key");
  EXPECT_EQ(error_of("n:\n"), "test.yaml: n: empty value (give a value or remove the key)");
  EXPECT_EQ(error_of("inner:\n"), "test.yaml: inner: empty value (give a value or remove the key)");
  EXPECT_NE(error_of("").find("empty config"), std::string::npos);
  EXPECT_NE(error_of("# only a comment\n").find("empty config"), std::string::npos);
}

TEST(AtomicFile, WritesCompletelyOrNotAtAll) {
  const std::string p = prix::test_support::scratch_path("sub/dir/file.txt");
  write_file_atomic(p, std::string("hello"));
  EXPECT_EQ(read_file(p), "hello");
  EXPECT_THROW(write_file_atomic(p, [](std::ostream&) { throw Error("writer failed"); }), Error);
  EXPECT_EQ(read_file(p), "hello");  // the old content survives a failed write
  EXPECT_THROW(read_file(prix::test_support::scratch_path("missing")), FileError);
}

// Found by fuzz_world_config: a YAML complex key (`? key`) made finish() throw yaml-cpp's own
// exception (uncaught: abort) instead of a ConfigError.
TEST(Config, FuzzRegressionComplexKeyIsAConfigError) {
  const std::string crash = read_file(std::string(PRIX_FIXTURES_DIR) +
                                      "/fuzz/world_config/crash-efd5064d51ee6dacd1b8632467dabd37476a7082");
  EXPECT_NE(error_of(crash).find("keys must be plain names"), std::string::npos) << error_of(crash);
  EXPECT_NE(error_of("? [1, 2]\n: 3\n").find("keys must be plain names"), std::string::npos);
  EXPECT_NE(error_of("inner:\n  ? {a: 1}\n  : 2\n").find("keys must be plain names"), std::string::npos);
}

// Limits on what a config may demand (issue 35): a 50 MB model name went into every checkpoint.
TEST(Config, LongValuesAndHugeConfigsAreRefused) {
  EXPECT_EQ(load("mode: b\ninner: {k: 2}\n").inner_k, 2);
  const std::string long_value = std::string(5000, 'x');
  EXPECT_EQ(error_of("n: 2\ninner:\n  k: " + long_value + "\n"), "test.yaml: inner.k: a value of 5000 bytes (at most 4096)");
  EXPECT_EQ(error_of("mode: a\nlist: [1, " + long_value + "]\n"), "test.yaml: list[1]: a value of 5000 bytes (at most 4096)");
  EXPECT_EQ(error_of("mode: " + std::string(4096, 'y') + "\n").find("a value of"), std::string::npos);  // 4096 is allowed
  const std::string big = "n: 2\n# " + std::string(5 << 20, 'c') + "\n";
  EXPECT_EQ(error_of(big), "test.yaml: a config of " + std::to_string(big.size()) + " bytes (at most 4194304; configs are a few KB)");
}
