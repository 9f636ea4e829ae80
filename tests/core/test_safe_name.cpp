// The plain-name rule and the under-root checks (core/safe_name.h): each refusal is one line
// naming the file, the field and the (escaped) value; symlinks that lead out are refused.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <string>

#include "../common/scratch.h"
#include "prix/core/error.h"
#include "prix/core/safe_name.h"

using namespace prix;
namespace fs = std::filesystem;

namespace {
std::string refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(SafeName, PlainNamesPass) {
  for (const char* n : {"abc", "0123456789abcdef", "a.b", "a..b", "cam_f0.jpg", "x-y_z", "d\xc3\xa9j\xc3\xa0", "a b"})
    EXPECT_TRUE(is_plain_name(n)) << n << ": " << plain_name_problem(n);
  EXPECT_TRUE(is_plain_name(std::string(255, 'a')));
}

TEST(SafeName, EveryEscapeIsRefusedWithItsReason) {
  const std::pair<std::string, std::string> cases[] = {
      {"", "empty"},
      {".", "is '.'"},
      {"..", "is '..'"},
      {".hidden", "starts with '.'"},
      {"../x", "holds '/'"},
      {"a/b", "holds '/'"},
      {"/etc", "holds '/'"},
      {"..\\x", "holds '\\'"},
      {std::string("a\0b", 3), "holds a NUL byte"},
      {"abc\r", "holds a control character"},
      {"a\nb", "holds a control character"},
      {"a\x7f", "holds a control character"},
      {std::string(256, 'a'), "longer than 255 bytes: 256"},
  };
  for (auto& [name, why] : cases) EXPECT_EQ(plain_name_problem(name), why) << quote_for_message(name);
}

TEST(SafeName, MessageNamesFileFieldAndEscapedValue) {
  const std::string m = refusal([] { check_plain_name("../../x\r", "d/splits/test.txt", "line 3: scene token"); });
  EXPECT_EQ(m, "d/splits/test.txt: line 3: scene token '../../x\\x0d' is not a plain name (holds '/')");
  EXPECT_EQ(m.find('\r'), std::string::npos);
  const std::string nul = refusal([] { check_plain_name(std::string("a\0b", 3), "f", "token"); });
  EXPECT_EQ(nul, "f: token 'a\\x00b' is not a plain name (holds a NUL byte)");
  const std::string longm = refusal([] { check_plain_name(std::string(1000, 'z'), "f", "token"); });
  EXPECT_NE(longm.find("... (1000 bytes) is not a plain name (longer than 255 bytes: 1000)"), std::string::npos);
  EXPECT_LT(longm.size(), 250u);
  EXPECT_EQ(quote_for_message("it's\\"), "'it\\'s\\\\'");
}

TEST(SafeName, JoinUnderRefusesASymlinkThatLeadsOut) {
  const fs::path base = test_support::scratch_path("join_under");
  fs::remove_all(base);
  fs::create_directories(base / "root" / "inside");
  fs::create_directories(base / "outside");
  fs::create_directory_symlink(base / "outside", base / "root" / "link");
  fs::create_directory_symlink(base / "root" / "inside", base / "root" / "inlink");
  const std::string root = (base / "root").string();
  EXPECT_EQ(join_under(root, "inside", "f", "token"), root + "/inside");
  EXPECT_EQ(join_under(root, "not-yet", "f", "token"), root + "/not-yet");
  EXPECT_EQ(join_under(root, "inlink", "f", "token"), root + "/inlink");  // a symlink that stays inside is fine
  EXPECT_EQ(refusal([&] { join_under(root, "link", "f", "token"); }),
            "f: token 'link' leads outside " + root + " (a symlink?)");
  EXPECT_EQ(refusal([&] { join_under(root, "..", "f", "token"); }), "f: token '..' is not a plain name (is '..')");
  // A root that is itself a symlink (sensor_blobs -> /mnt/big) is resolved first, so its names pass.
  fs::create_directory_symlink(base / "root", base / "rootlink");
  EXPECT_EQ(join_under((base / "rootlink").string(), "inside", "f", "token"), (base / "rootlink").string() + "/inside");
  fs::remove_all(base);
}

TEST(SafeName, ResolveUnderAllowsSubfoldersOnly) {
  const fs::path base = test_support::scratch_path("resolve_under");
  fs::remove_all(base);
  fs::create_directories(base / "blobs" / "log1" / "CAM_F0");
  fs::create_directories(base / "secret");
  fs::create_directory_symlink(base / "secret", base / "blobs" / "log2");
  const std::string root = (base / "blobs").string();
  EXPECT_EQ(resolve_under(root, "log1/CAM_F0/a.jpg", "f", "data_path"), root + "/log1/CAM_F0/a.jpg");
  EXPECT_EQ(resolve_under(root, "log1//CAM_F0/a.jpg", "f", "data_path"), root + "/log1//CAM_F0/a.jpg");
  const std::pair<std::string, std::string> bad[] = {
      {"../../../../etc/passwd", "has a '..' component"},
      {"log1/../../secret/x.jpg", "has a '..' component"},
      {"log1/./a.jpg", "has a '.' component"},
      {"/etc/passwd", "is absolute; expected a path relative to " + root},
      {"", "is empty"},
      {"log1\\..\\x", "holds '\\'"},
      {std::string("a\0.jpg", 6), "holds a NUL byte"},
      {"log2/a.jpg", "leads outside " + root + " (a symlink?)"},
  };
  for (auto& [rel, why] : bad)
    EXPECT_EQ(refusal([&] { resolve_under(root, rel, "log.pkl", "cams.CAM_F0.data_path"); }),
              "log.pkl: cams.CAM_F0.data_path " + quote_for_message(rel) + " " + why);
  EXPECT_TRUE(path_is_under(root, root));
  EXPECT_FALSE(path_is_under(root, (base / "blobsX").string()));  // a prefix of the name is not a parent
  fs::remove_all(base);
}
