// Datasets are untrusted input (issue 35, docs/security.md): the readers refuse names and paths
// that leave their root, each with the one error line expected, and read nothing outside.
// The converters' side (what they write) is tests/scene/test_hostile_convert.cpp.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <regex>

#include "../common/navsim_fixture.h"
#include "../common/run_command.h"
#include "../common/scratch.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/scene/dataset_folder.h"
#include "prix/scene/navsim.h"
#include "prix/scene/nuscenes.h"
#include "prix/scene/scene_json.h"
#include "prix/scene/source.h"

using namespace prix;
using namespace prix::scene;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

// A fresh scratch folder for this test process.
fs::path fresh(const std::string& name) {
  const fs::path p = test_support::scratch_path(name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// A minimal dataset folder: manifest.json, one scene written by scene_to_json, split files.
fs::path tiny_dataset(const fs::path& dir, const std::string& token) {
  write_file_atomic((dir / "manifest.json").string(), R"({"format": "prix-dataset", "format_version": 1})");
  Scene s;
  s.token = token;
  s.ego.resize(1);
  s.current_index = 0;
  write_file_atomic((dir / "scenes" / token / "scene.json").string(), scene_to_json(s));
  return dir;
}
}  // namespace

// ---- the prix dataset folder: split files, --split, scene folders, image paths ----

TEST(HostileDatasetFolder, CrlfAndBlankLinesInASplitFileAreRead) {
  const fs::path d = tiny_dataset(fresh("crlf"), "abc");
  write_file_atomic((d / "splits" / "test.txt").string(), "abc\r\n\r\n\nabc\r\n");
  FolderSource src(d.string());
  EXPECT_EQ(src.tokens("test"), (std::vector<std::string>{"abc", "abc"}));
  EXPECT_EQ(src.load("abc", false).token, "abc");  // was: scene 'abc\r' not found
  fs::remove_all(d);
}

TEST(HostileDatasetFolder, ASplitLineThatLeavesTheDatasetIsRefusedNamingFileAndLine) {
  const fs::path base = fresh("splitline");
  const fs::path d = tiny_dataset(base / "data", "abc");
  tiny_dataset(base / "outside", "x");  // a scene that must never be read from the dataset
  const std::string split = (d / "splits" / "test.txt").string();
  write_file_atomic(split, "abc\n../../outside/scenes/x\n");
  FolderSource src(d.string());
  EXPECT_EQ(error_of([&] { src.tokens("test"); }),
            split + ": line 2: scene token '../../outside/scenes/x' is not a plain name (holds '/')");
  write_file_atomic(split, "abc\n..\n");
  EXPECT_EQ(error_of([&] { src.tokens("test"); }), split + ": line 2: scene token '..' is not a plain name (is '..')");
  write_file_atomic(split, std::string("abc\n\x1b[31mred\n"));
  EXPECT_EQ(error_of([&] { src.tokens("test"); }),
            split + ": line 2: scene token '\\x1b[31mred' is not a plain name (holds a control character)");
  fs::remove_all(base);
}

TEST(HostileDatasetFolder, SplitNamesAndTokensFromTheCommandLineAreChecked) {
  const fs::path base = fresh("splitname");
  const fs::path d = tiny_dataset(base / "data", "abc");
  write_file_atomic((base / "evil.txt").string(), "abc\n");  // what --split ../../evil would read
  FolderSource src(d.string());
  EXPECT_EQ(error_of([&] { src.tokens("../../evil"); }), d.string() + ": split '../../evil' is not a plain name (holds '/')");
  EXPECT_EQ(error_of([&] { src.tokens(".hidden"); }), d.string() + ": split '.hidden' is not a plain name (starts with '.')");
  EXPECT_EQ(error_of([&] { src.load("../../outside", false); }),
            d.string() + ": scene token '../../outside' is not a plain name (holds '/')");
  EXPECT_FALSE(src.has("../scenes/abc"));
  EXPECT_TRUE(src.has("abc"));
  fs::remove_all(base);
}

TEST(HostileDatasetFolder, ASceneFolderSymlinkThatLeadsOutIsRefused) {
  const fs::path base = fresh("symlink");
  const fs::path d = tiny_dataset(base / "data", "abc");
  tiny_dataset(base / "outside", "x");
  fs::create_directory_symlink(base / "outside" / "scenes" / "x", d / "scenes" / "link");
  FolderSource src(d.string());
  EXPECT_EQ(error_of([&] { src.load("link", false); }),
            d.string() + ": scene token 'link' leads outside " + d.string() + "/scenes (a symlink?)");
  fs::remove_all(base);
}

TEST(HostileDatasetFolder, ARelativeImagePathMustBeAFileOfTheSceneFolder) {
  const fs::path base = fresh("imagepath");
  const fs::path d = tiny_dataset(base / "data", "abc");
  const std::string sj = (d / "scenes" / "abc" / "scene.json").string();
  json j = json::parse(read_file(sj));
  json cam = {{"name", "cam_f0"}, {"width", 4}, {"height", 4}, {"intrinsics", {1, 1, 2, 2}},
              {"rotation", {1, 0, 0, 0, 1, 0, 0, 0, 1}}, {"translation", {0, 0, 0}}, {"image_path", "../../../../../etc/passwd"}};
  j["cameras"] = json::array({cam});
  write_file_atomic(sj, j.dump());
  EXPECT_EQ(error_of([&] { load_scene(d.string(), "abc", true); }),
            sj + ": cameras.cam_f0.image_path '../../../../../etc/passwd' is not a plain name (holds '/')");
  fs::remove_all(base);
}

// ---- nuScenes: sample_data.filename, sample tokens, scene names, poses ----

class HostileNuscenes : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = fresh("nusc");
    dir_ = base_ / "root";
    fs::copy(std::string(PRIX_FIXTURES_DIR) + "/nuscenes-mini", dir_, fs::copy_options::recursive);
  }
  void TearDown() override { fs::remove_all(base_); }
  std::string table(const std::string& t) const { return (dir_ / "v1.0-mini" / (t + ".json")).string(); }
  json read(const std::string& t) const { return json::parse(read_file(table(t))); }
  void write(const std::string& t, const json& j) const { write_file_atomic(table(t), j.dump()); }
  // Every occurrence of a token string in every table (all references stay consistent).
  void rename_everywhere(const std::string& from, const std::string& to) const {
    for (auto& e : fs::directory_iterator(dir_ / "v1.0-mini")) {
      std::string s = read_file(e.path().string());
      for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
      write_file_atomic(e.path().string(), s);
    }
  }
  std::shared_ptr<SceneSource> open() const { return open_nuscenes(dir_.string() + ",version=v1.0-mini"); }
  fs::path base_, dir_;
};

TEST_F(HostileNuscenes, AnImageFilenameOutsideTheRootIsRefused) {
  auto s = open();
  const std::string tok = s->tokens("train")[0];
  json sd = read("sample_data");
  std::string rec;
  for (auto& r : sd)
    if (r["sample_token"] == tok && r["is_key_frame"] == true && r["filename"].get<std::string>().find("CAM_FRONT/") != std::string::npos) {
      r["filename"] = "../../../../../../etc/hostname";
      rec = r["token"];
      break;
    }
  ASSERT_FALSE(rec.empty());
  write("sample_data", sd);
  auto s2 = open();
  const std::string want = table("sample_data") + ": record " + rec + ": filename '../../../../../../etc/hostname' has a '..' component";
  EXPECT_EQ(error_of([&] { s2->load(tok, false); }), want);  // without images too: the path goes into converted datasets
  EXPECT_EQ(error_of([&] { s2->load(tok, true); }), want);
}

TEST_F(HostileNuscenes, ASampleTokenThatIsNotAPlainNameIsRefused) {
  const std::string tok = open()->tokens("train")[1];
  rename_everywhere(tok, "../../../../elsewhere/ESCAPED");
  auto s = open();
  EXPECT_EQ(error_of([&] { s->load("../../../../elsewhere/ESCAPED", false); }),
            table("sample") + ": sample token '../../../../elsewhere/ESCAPED' is not a plain name (holds '/')");
}

TEST_F(HostileNuscenes, ASceneNameThatLeadsOutOfCanBusIsRefused) {
  json sc = read("scene");
  const std::string name = sc[0]["name"];
  sc[0]["name"] = "../../../etc/x";
  write("scene", sc);
  auto s = open();
  std::string tok;
  for (auto& t : s->tokens("train"))
    if (static_cast<NuscenesSource&>(*s).scene_name_of(t) == "../../../etc/x") tok = t;
  if (tok.empty())  // a scene outside the official splits lists none of its keyframes: use the sample table
    for (auto& r : read("sample"))
      if (r["scene_token"] == sc[0]["token"]) tok = r["token"];
  ASSERT_FALSE(tok.empty());
  EXPECT_EQ(error_of([&] { s->load(tok, false); }), table("scene") + ": scene name '../../../etc/x' is not a plain name (holds '/')");
}

TEST_F(HostileNuscenes, PosesOfHugeValuesAreRefused) {
  std::string pose;  // the ego pose of a keyframe camera image: one the reader keeps
  for (auto& r : read("sample_data"))
    if (r["is_key_frame"] == true && r["filename"].get<std::string>().find("samples/CAM_FRONT/") == 0) pose = r["ego_pose_token"];
  ASSERT_FALSE(pose.empty());
  json ep = read("ego_pose");
  size_t k = 0;
  while (k < ep.size() && ep[k]["token"] != pose) ++k;
  ASSERT_LT(k, ep.size());
  ep[k]["translation"] = {1e308, 0.0, 0.0};
  const std::string rec = pose;
  write("ego_pose", ep);
  EXPECT_EQ(error_of([&] { open(); }),
            table("ego_pose") + ": record " + rec + ": translation must hold finite numbers within +-1e7, not 1e+308");
  ep[k]["translation"] = {1.0, 2.0, 0.0};
  ep[k]["rotation"] = {2.0, 0.0, 0.0, 0.0};
  write("ego_pose", ep);
  EXPECT_EQ(error_of([&] { open(); }),
            table("ego_pose") + ": record " + rec + ": rotation must be a unit quaternion, its norm is 2.000000");
  fs::copy(std::string(PRIX_FIXTURES_DIR) + "/nuscenes-mini/v1.0-mini/ego_pose.json", table("ego_pose"), fs::copy_options::overwrite_existing);
  json ann = read("sample_annotation");
  ann[0]["size"] = {1.0, -1e300, 1.0};
  write("sample_annotation", ann);
  EXPECT_EQ(error_of([&] { open(); }), table("sample_annotation") + ": record " + ann[0]["token"].get<std::string>() +
                                           ": size must hold finite numbers within +-1e7, not -1e+300");
}

// ---- NAVSIM: frame tokens and camera data_path ----

namespace {
// A copy of the NAVSIM fixture's first log with a Python edit (the test's own oracle of the
// broken log); sensor blobs and maps are the fixture's.
std::string navsim_copy(const std::string& name, const std::string& python_edit, std::string* log_out = nullptr) {
  const std::string fx = test_support::navsim_fixture_dir();
  const std::string dir = test_support::scratch_path("navsim-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir + "/navsim_logs/mini");
  std::string log;
  for (auto& e : fs::directory_iterator(fx + "/navsim_logs/mini"))
    if (log.empty() || e.path().filename().string() < log) log = e.path().filename().string();
  const std::string py = "import pickle,sys; f=pickle.load(open(sys.argv[1],'rb')); " + python_edit +
                         "; pickle.dump(f, open(sys.argv[2],'wb'), protocol=2)";
  auto r = test_support::run_command(std::string(PRIX_PYTHON) + " -c \"" + py + "\" " + fx + "/navsim_logs/mini/" + log + " " + dir +
                                     "/navsim_logs/mini/" + log);
  EXPECT_EQ(r.code, 0) << r.out;
  fs::create_directory_symlink(fx + "/sensor_blobs", dir + "/sensor_blobs");
  fs::create_directory_symlink(fx + "/maps", dir + "/maps");
  if (log_out) *log_out = dir + "/navsim_logs/mini/" + log;
  return dir;
}
}  // namespace

TEST(HostileNavsim, ADataPathOutsideTheBlobsIsRefused) {
  std::string log;
  const std::string dir = navsim_copy("datapath", "[x['cams']['CAM_F0'].__setitem__('data_path', '../../../../../../etc/passwd') for x in f if 'CAM_F0' in x.get('cams', {})]", &log);
  NavsimSource src(parse_navsim_spec(dir + ",split=mini"));
  const std::string tok = src.tokens(src.splits()[0]).at(0);
  const std::string m = error_of([&] { src.load(tok, false); });
  EXPECT_EQ(m, log + ": scene " + tok + ": cams.CAM_F0.data_path '../../../../../../etc/passwd' has a '..' component");
  fs::remove_all(dir);
}

TEST(HostileNavsim, AFrameTokenThatIsNotAPlainNameIsRefused) {
  std::string log;
  const std::string dir = navsim_copy("token", "[x.__setitem__('token', '../../../../elsewhere/ESCAPED' + str(i)) for i, x in enumerate(f)]", &log);
  NavsimSource src(parse_navsim_spec(dir + ",split=mini"));
  const std::string tok = src.tokens(src.splits()[0]).at(0);
  ASSERT_EQ(tok.rfind("../../../../elsewhere/ESCAPED", 0), 0u) << tok;
  const std::string m = error_of([&] { src.load(tok, false); });
  EXPECT_TRUE(std::regex_match(m, std::regex(std::regex_replace(log, std::regex("[.^$|()\\[\\]{}*+?\\\\]"), "\\$&") +
                                             ": frame [0-9]+: token '\\.\\./\\.\\./\\.\\./\\.\\./elsewhere/ESCAPED[0-9]+' is not a plain "
                                             "name \\(holds '/'\\)")))
      << m;
  fs::remove_all(dir);
}

TEST(HostileNavsim, ATimestampPast64BitsNamesTheField) {
  std::string log;
  const std::string dir = navsim_copy("bigint", "f[0].__setitem__('timestamp', 10**30)", &log);
  const std::string m = error_of([&] { NavsimSource src(parse_navsim_spec(dir + ",split=mini")); });
  // was: "expected an integer, got int"
  EXPECT_EQ(m.rfind(log + ": frame 0 (token ", 0), 0u) << m;
  EXPECT_NE(m.find("): key 'timestamp': integer out of range (13 bytes; at most 64 bits)"), std::string::npos) << m;
  fs::remove_all(dir);
}
