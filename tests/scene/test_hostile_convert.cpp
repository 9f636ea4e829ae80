// `prix convert navsim|nuscenes` on hostile datasets (issue 35, docs/security.md): each finding's
// input, the one error line expected, and nothing written outside --out (the folder around it is
// listed before and after). --skip-bad skips and counts what it refused.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "../common/navsim_fixture.h"
#include "../common/run_command.h"
#include "../common/scratch.h"
#include "prix/core/atomic_file.h"
#include "prix/scene/dataset_folder.h"

using namespace prix;
using nlohmann::json;
namespace fs = std::filesystem;
using test_support::run_command;

namespace {
const std::string kPrix = PRIX_BINARY;

fs::path fresh(const std::string& name) {
  const fs::path p = test_support::scratch_path(name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// Every path under `root` (symlinks not followed), except those under `skip`.
std::set<std::string> listing(const fs::path& root, const fs::path& skip) {
  std::set<std::string> out;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    const std::string rel = fs::relative(it->path(), root).string();
    if (it->path() == skip) {
      it.disable_recursion_pending();
      continue;
    }
    out.insert(rel);
  }
  return out;
}

std::string lines_with(const std::string& out, const std::string& what) {
  std::string r;
  size_t a = 0;
  while (a < out.size()) {
    size_t b = out.find('\n', a);
    if (b == std::string::npos) b = out.size();
    const std::string line = out.substr(a, b - a);
    if (line.find(what) != std::string::npos) r += line + "\n";
    a = b + 1;
  }
  return r;
}

// A NAVSIM tree in `work`/src: the fixture's first log edited by Python (the test's own oracle of
// the hostile log), the fixture's maps, and its blobs (copied when `copy_blobs`, to be broken).
struct NavsimTree {
  std::string logs, blobs, maps, log;
};
NavsimTree navsim_tree(const fs::path& work, const std::string& python_edit, bool copy_blobs = false) {
  const std::string fx = test_support::navsim_fixture_dir();
  NavsimTree t;
  t.logs = (work / "src" / "navsim_logs" / "mini").string();
  fs::create_directories(t.logs);
  std::string log;
  for (auto& e : fs::directory_iterator(fx + "/navsim_logs/mini"))
    if (log.empty() || e.path().filename().string() < log) log = e.path().filename().string();
  t.log = t.logs + "/" + log;
  const std::string py = "import pickle,sys; f=pickle.load(open(sys.argv[1],'rb')); " + python_edit +
                         "; pickle.dump(f, open(sys.argv[2],'wb'), protocol=2)";
  auto r = run_command(std::string(PRIX_PYTHON) + " -c \"" + py + "\" " + fx + "/navsim_logs/mini/" + log + " " + t.log);
  EXPECT_EQ(r.code, 0) << r.out;
  t.maps = fx + "/maps";
  t.blobs = fx + "/sensor_blobs/mini";
  if (copy_blobs) {
    t.blobs = (work / "src" / "blobs").string();
    fs::copy(fx + "/sensor_blobs/mini", t.blobs, fs::copy_options::recursive);
  }
  return t;
}

std::string convert_navsim(const NavsimTree& t, const fs::path& out, const std::string& extra = "") {
  return kPrix + " convert navsim --logs " + t.logs + " --blobs " + t.blobs + " --maps " + t.maps + " --out " + out.string() +
         " --no-progress " + extra;
}
}  // namespace

TEST(HostileConvert, NavsimTokenThatEscapesOutIsRefusedAndNothingIsWrittenOutside) {
  const fs::path work = fresh("conv_token");
  // Every 5th frame's token walks out of --out/scenes (to work/elsewhere/ESCAPEDn).
  const NavsimTree t = navsim_tree(work, "[x.__setitem__('token', '../../../../elsewhere/ESCAPED' + str(i)) for i, x in enumerate(f) if i % 5 == 3]");
  const fs::path out = work / "a" / "b" / "out";
  fs::create_directories(out.parent_path());
  const auto before = listing(work, out);
  auto r = run_command(convert_navsim(t, out));
  EXPECT_NE(r.code, 0) << r.out;
  const std::string err = lines_with(r.out, "prix: error:");
  EXPECT_EQ(err.rfind("prix: error: " + t.log + ": frame ", 0), 0u) << r.out;
  EXPECT_NE(err.find(": token '../../../../elsewhere/ESCAPED"), std::string::npos) << err;
  EXPECT_NE(err.find("' is not a plain name (holds '/')\n"), std::string::npos) << err;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n') >= 1, true);
  EXPECT_EQ(listing(work, out), before);  // nothing outside --out: no work/elsewhere
  EXPECT_FALSE(fs::exists(work / "elsewhere"));
  EXPECT_FALSE(fs::exists(out / "splits"));  // no split file listing the ../ tokens

  // --skip-bad: the refused scenes are skipped and counted; the split holds only what was written.
  fs::remove_all(out);
  r = run_command(convert_navsim(t, out, "--skip-bad"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(listing(work, out), before);
  const json m = json::parse(read_file((out / "manifest.json").string()));
  const auto skipped = m["skipped"].get<std::vector<std::string>>();
  ASSERT_FALSE(skipped.empty());
  for (auto& s : skipped) EXPECT_EQ(s.rfind("../../../../elsewhere/ESCAPED", 0), 0u) << s;
  scene::FolderSource folder(out.string());
  const auto written = folder.tokens(folder.splits().at(0));
  EXPECT_EQ(written.size(), m["scenes"].get<size_t>());
  EXPECT_GT(written.size(), 0u);
  for (auto& w : written) EXPECT_EQ(w.find('/'), std::string::npos) << w;
  EXPECT_NE(r.out.find("skipped " + std::to_string(skipped.size()) + " (--skip-bad)"), std::string::npos) << r.out;
  fs::remove_all(work);
}

TEST(HostileConvert, NavsimDataPathOutsideTheBlobsIsRefused) {
  const fs::path work = fresh("conv_datapath");
  const NavsimTree t = navsim_tree(
      work, "[x['cams']['CAM_F0'].__setitem__('data_path', '../../../../../../etc/passwd') for x in f if 'CAM_F0' in x.get('cams', {})]");
  const fs::path out = work / "out";
  const auto before = listing(work, out);
  auto r = run_command(convert_navsim(t, out, "--copy-images"));
  EXPECT_NE(r.code, 0) << r.out;
  const std::string err = lines_with(r.out, "prix: error:");
  EXPECT_EQ(err.rfind("prix: error: " + t.log + ": scene ", 0), 0u) << r.out;
  EXPECT_NE(err.find(": cams.CAM_F0.data_path '../../../../../../etc/passwd' has a '..' component\n"), std::string::npos) << err;
  EXPECT_EQ(listing(work, out), before);
  // No /etc/passwd anywhere in the output.
  if (fs::exists(out))
    for (auto& e : fs::recursive_directory_iterator(out))
      if (e.is_regular_file()) EXPECT_NE(read_file(e.path().string()).find("root:"), 0u) << e.path();
  fs::remove_all(work);
}

TEST(HostileConvert, NavsimTruncatedJpegIsNotCopied) {
  const fs::path work = fresh("conv_jpeg");
  const NavsimTree t = navsim_tree(work, "pass", true);
  // The first scene's front image, cut in half (the log names it: read the path off a direct load).
  std::string victim;
  for (auto& e : fs::recursive_directory_iterator(t.blobs))
    if (e.is_regular_file() && e.path().string().find("CAM_F0") != std::string::npos && (victim.empty() || e.path().string() < victim))
      victim = e.path().string();
  ASSERT_FALSE(victim.empty());
  // Cut every CAM_F0 image, so whichever the scenes use is broken.
  std::vector<std::string> cut;
  for (auto& e : fs::recursive_directory_iterator(t.blobs))
    if (e.is_regular_file() && e.path().string().find("CAM_F0") != std::string::npos) {
      const std::string b = read_file(e.path().string());
      write_file_atomic(e.path().string(), b.substr(0, b.size() / 2));
      cut.push_back(e.path().string());
    }
  const fs::path out = work / "out";
  auto r = run_command(convert_navsim(t, out, "--copy-images"));
  EXPECT_NE(r.code, 0) << r.out;
  const std::string err = lines_with(r.out, "prix: error:");
  bool named = false;
  for (auto& c : cut) named |= err.rfind("prix: error: " + c + ": ", 0) == 0;
  EXPECT_TRUE(named) << err;
  r = run_command(convert_navsim(t, out, "--copy-images --skip-bad"));
  ASSERT_EQ(r.code, 0) << r.out;
  const json m = json::parse(read_file((out / "manifest.json").string()));
  EXPECT_EQ(m["scenes"], 0);
  EXPECT_GT(m["skipped"].size(), 0u);
  fs::remove_all(work);
}

namespace {
class HostileConvertNuscenes : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fresh("conv_nusc");
    root_ = work_ / "root";
    fs::copy(std::string(PRIX_FIXTURES_DIR) + "/nuscenes-mini", root_, fs::copy_options::recursive);
  }
  void TearDown() override { fs::remove_all(work_); }
  std::string table(const std::string& t) const { return (root_ / "v1.0-mini" / (t + ".json")).string(); }
  json read(const std::string& t) const { return json::parse(read_file(table(t))); }
  void rename_everywhere(const std::string& from, const std::string& to) const {
    for (auto& e : fs::directory_iterator(root_ / "v1.0-mini")) {
      std::string s = read_file(e.path().string());
      for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
      write_file_atomic(e.path().string(), s);
    }
  }
  std::string convert(const fs::path& out, const std::string& extra = "") const {
    return kPrix + " convert nuscenes --root " + root_.string() + " --version v1.0-mini --no-progress --out " + out.string() + " " + extra;
  }
  // A keyframe of the mini_train split (the first scene's second keyframe).
  std::string keyframe() const {
    json sc = read("scene"), sa = read("sample");
    for (auto& s : sa)
      if (s["prev"] == sc[0]["first_sample_token"]) return s["token"];
    return "";
  }
  fs::path work_, root_;
};
}  // namespace

TEST_F(HostileConvertNuscenes, SampleTokenThatEscapesOutIsRefused) {
  const std::string tok = keyframe();
  ASSERT_FALSE(tok.empty());
  rename_everywhere(tok, "../../../../elsewhere/ESCAPED");
  const fs::path out = work_ / "a" / "b" / "out";
  fs::create_directories(out.parent_path());
  const auto before = listing(work_, out);
  auto r = run_command(convert(out));
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_EQ(lines_with(r.out, "prix: error:"),
            "prix: error: " + table("sample") + ": sample token '../../../../elsewhere/ESCAPED' is not a plain name (holds '/')\n");
  EXPECT_EQ(listing(work_, out), before);
  EXPECT_FALSE(fs::exists(work_ / "elsewhere"));
  fs::remove_all(out);
  r = run_command(convert(out, "--skip-bad"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(listing(work_, out), before);
  const json m = json::parse(read_file((out / "manifest.json").string()));
  EXPECT_EQ(m["skipped"], json::array({"../../../../elsewhere/ESCAPED"}));
  EXPECT_EQ(m["scenes"], 12);  // the fixture's 13 keyframes but one
  for (auto& e : fs::directory_iterator(out / "splits"))
    EXPECT_EQ(read_file(e.path().string()).find("ESCAPED"), std::string::npos) << e.path();
  EXPECT_NE(r.out.find("skipped 1 scene(s) (--skip-bad; listed in manifest.json)"), std::string::npos) << r.out;
}

TEST_F(HostileConvertNuscenes, ImageFilenameOutsideTheRootIsNotCopied) {
  const std::string tok = keyframe();
  json sd = read("sample_data");
  std::string rec;
  for (auto& x : sd)
    if (x["sample_token"] == tok && x["filename"].get<std::string>().find("samples/CAM_BACK/") == 0) {
      x["filename"] = "../../../../../../../etc/hostname";
      rec = x["token"];
    }
  ASSERT_FALSE(rec.empty());
  write_file_atomic(table("sample_data"), sd.dump());
  const fs::path out = work_ / "out";
  const auto before = listing(work_, out);
  auto r = run_command(convert(out));
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_EQ(lines_with(r.out, "prix: error:"), "prix: error: " + table("sample_data") + ": record " + rec +
                                                   ": filename '../../../../../../../etc/hostname' has a '..' component\n");
  EXPECT_EQ(listing(work_, out), before);
  EXPECT_FALSE(fs::exists(out / "scenes" / tok));
}

TEST_F(HostileConvertNuscenes, CorruptJpegIsRefusedNamingTheFile) {
  const std::string tok = keyframe();
  std::string img;
  for (auto& x : read("sample_data"))
    if (x["sample_token"] == tok && x["filename"].get<std::string>().find("samples/CAM_FRONT/") == 0) img = (root_ / x["filename"].get<std::string>()).string();
  ASSERT_FALSE(img.empty());
  const std::string b = read_file(img);
  write_file_atomic(img, b.substr(0, b.size() * 2 / 3));
  const fs::path out = work_ / "out";
  auto r = run_command(convert(out));
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_EQ(lines_with(r.out, "prix: error:").rfind("prix: error: " + img + ": ", 0), 0u) << r.out;
  EXPECT_FALSE(fs::exists(out / "scenes" / tok / "CAM_FRONT.jpg"));
  r = run_command(convert(out, "--skip-bad"));
  ASSERT_EQ(r.code, 0) << r.out;
  const json m = json::parse(read_file((out / "manifest.json").string()));
  EXPECT_EQ(m["skipped"], json::array({tok}));
  // A file that is no JPEG at all (the finding: /etc/passwd copied as cam_f0.jpg).
  write_file_atomic(img, "root:x:0:0:root:/root:/bin/bash\n");
  r = run_command(convert(work_ / "out2"));
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_EQ(lines_with(r.out, "prix: error:").rfind("prix: error: " + img + ": ", 0), 0u) << r.out;
}

TEST_F(HostileConvertNuscenes, TwoConversionsIntoOneFolderDoNotMix) {
  const fs::path out = work_ / "out";
  fs::create_directories(out);
  // A live process holds the folder's run lock (this test's own pid).
  write_file_atomic((out / ".lock").string(), std::to_string(::getpid()) + "\n");
  auto r = run_command(convert(out));
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(lines_with(r.out, "prix: error:").find("the run folder is in use by process " + std::to_string(::getpid())), std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  fs::remove(out / ".lock");
  r = run_command(convert(out));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(out / ".lock"));  // released
}
