// The nuScenes table reader under the inputs of its libFuzzer target (fuzz/fuzz_nuscenes_tables.cpp):
// every input that found a bug (review-*: by review while writing the target; crash-*: by the
// fuzzer) is kept in tests/fixtures/fuzz/nuscenes_tables/ and replayed here through the same steps
// as the target, with the seeds (fuzz/corpus/nuscenes_tables/, written by
// fuzz/nuscenes_tables_seeds.py); each must end in success or a prix::Error (run under
// PRIX_SANITIZE=address for the full check). The seeds must open to the same source as the
// fixture's folder, so the in-memory reader the fuzzer runs is the file reader.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/scene/nuscenes.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;
using namespace prix::scene;

const std::string kRoot = std::string(PRIX_FIXTURES_DIR) + "/nuscenes-mini";
const char* const kTables[11] = {"sensor", "calibrated_sensor", "sample_data", "ego_pose", "log", "category",
                                 "instance", "visibility", "scene", "sample", "sample_annotation"};

NuscenesTableBytes with_input(const std::string& bytes) {
  NuscenesTableBytes t;
  for (const char* name : kTables) t[name] = read_file(kRoot + "/v1.0-mini/" + name + ".json");
  if (!bytes.empty()) t[kTables[(unsigned char)bytes[0] % 11]] = bytes.substr(1);
  return t;
}

std::vector<std::string> all_tokens(const NuscenesSource& src) {
  std::vector<std::string> tokens;
  for (const auto& split : src.splits())
    for (auto& t : src.tokens(split)) tokens.push_back(t);
  return tokens;
}

// fuzz/fuzz_nuscenes_tables.cpp's steps; returns the number of scenes built.
int steps(const std::string& bytes) {
  if (bytes.empty()) return 0;
  NuscenesSource src(kRoot, "v1.0-mini", with_input(bytes));
  auto tokens = all_tokens(src);
  if (tokens.empty()) return 0;
  int built = 0;
  for (size_t k : std::set<size_t>{0, tokens.size() / 2, tokens.size() - 1}) {
    try {
      (void)src.scene_name_of(tokens[k]);
      Scene s = src.load(tokens[k], false);
      (void)s.current();
      ++built;
    } catch (const Error&) {
    }
  }
  return built;
}

std::string input(const std::string& name) {
  return read_file(PRIX_SOURCE_DIR + std::string("/tests/fixtures/fuzz/nuscenes_tables/") + name);
}

}  // namespace

TEST(NuscenesFuzzRegressions, Replay) {
  size_t n = 0;
  for (const char* base : {"/tests/fixtures/fuzz/", "/fuzz/corpus/"}) {
    const fs::path dir = fs::path(PRIX_SOURCE_DIR + std::string(base) + "nuscenes_tables");
    if (!fs::exists(dir)) continue;
    for (auto& e : fs::directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      SCOPED_TRACE(e.path().string());
      try {
        (void)steps(read_file(e.path().string()));
      } catch (const Error&) {
      }
      ++n;
    }
  }
  EXPECT_GE(n, 11u);
}

// Each seed (one fixture table as compact JSON) opens to what the folder opens to.
TEST(NuscenesFuzzSeeds, EverySeedOpensAsTheFolder) {
  NuscenesSource files(kRoot, "v1.0-mini");
  const auto expected = all_tokens(files);
  ASSERT_FALSE(expected.empty());
  const Scene ref = files.load(expected[expected.size() / 2], false);
  for (const char* name : kTables) {
    SCOPED_TRACE(name);
    const std::string b = read_file(PRIX_SOURCE_DIR + std::string("/fuzz/corpus/nuscenes_tables/") + name + ".seed");
    ASSERT_EQ(std::string(kTables[(unsigned char)b[0] % 11]), name);
    NuscenesSource mem(kRoot, "v1.0-mini", with_input(b));
    EXPECT_EQ(all_tokens(mem), expected);
    EXPECT_EQ(mem.scene_names(), files.scene_names());
    const Scene s = mem.load(expected[expected.size() / 2], false);
    EXPECT_EQ(s.ego.size(), ref.ego.size());
    EXPECT_EQ(s.current().rear_axle.x, ref.current().rear_axle.x);
    EXPECT_EQ(s.agent_frames.size(), ref.agent_frames.size());
    EXPECT_EQ(s.can_status, ref.can_status);
    EXPECT_EQ(steps(b), 3);
  }
  // A table the map lacks is missing, named as in the folder.
  NuscenesTableBytes t = with_input("");
  t.erase("ego_pose");
  try {
    NuscenesSource mem(kRoot, "v1.0-mini", t);
    ADD_FAILURE() << "no error";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("v1.0-mini/ego_pose.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("missing nuScenes table 'ego_pose'"), std::string::npos) << e.what();
  }
}

// Each bug fails at open with the error that names it (file, record, field), so the replay above
// also checks them without a sanitizer.
TEST(NuscenesFuzzRegressions, BugsAreFileErrors) {
  const std::pair<const char*, const char*> cases[] = {
      // Numbers nlohmann's get<int64_t> / get<int> would cast as they are (UB past the type's range).
      {"review-timestamp_float", "sample.json: record 5283974eaee1339141c7a8df8d7371c5: timestamp must be an integer in [0, 4611686018427387904], not 1e+30"},
      {"review-width_float", "sample_data.json: record "},
      // A time stamp whose difference to another overflowed int64 in load() (velocity, CAN match).
      {"review-timestamp_min", "sample.json: record c8e7412b0b8978f617cc45c2626decc0: timestamp must be an integer in [0, "},
      // A sample its scene's chain never reaches: has() said yes and load() threw std::out_of_range.
      {"review-sample_off_chain", "sample.json: record 0ff0c4a1n0ff0c4a1n0ff0c4a1n00000: not on the sample.next chain of its scene scene-0061"},
      // A token listed twice replaced the first record in the index.
      {"review-duplicate_sample", ": duplicate token"},
      {"review-duplicate_annotation", "sample_annotation.json: record "},
  };
  for (auto [name, what] : cases) {
    SCOPED_TRACE(name);
    try {
      (void)steps(input(name));
      ADD_FAILURE() << "no error";
    } catch (const FileError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
  try {
    (void)steps(input("review-width_float"));
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("width must be an integer in [0, 2147483647], not 1e+30"), std::string::npos) << e.what();
  }
  try {
    (void)steps(input("review-duplicate_annotation"));
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find(": duplicate token"), std::string::npos) << e.what();
  }
}
