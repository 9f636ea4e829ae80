// The NAVSIM log reader and the GeoPackage geometry decoder under the inputs of their libFuzzer
// targets (fuzz/fuzz_navsim_log.cpp, fuzz/fuzz_gpkg_geometry.cpp): every input a fuzzer found a
// bug with is kept in tests/fixtures/fuzz/<target>/ and replayed here through the same steps as
// the target, with the seed corpora (fuzz/corpus/<target>/); each must end in success or a
// prix::Error (run under PRIX_SANITIZE=address for the full check). The seeds are also checked to
// decode as their scripts (fuzz/*_seeds.py) wrote them, so the fuzzers start from real formats.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>

#include "../../src/scene/gpkg_geometry.h"
#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/geom/geos.h"
#include "prix/geom/polygon.h"
#include "prix/scene/navsim.h"
#include "prix/scene/navsim_log.h"

namespace {
namespace fs = std::filesystem;
using namespace prix;

size_t replay(const std::string& target, const std::function<void(const std::string&)>& fn) {
  size_t n = 0;
  for (const char* base : {"/tests/fixtures/fuzz/", "/fuzz/corpus/"}) {
    const fs::path dir = fs::path(PRIX_SOURCE_DIR + std::string(base) + target);
    if (!fs::exists(dir)) continue;
    for (auto& e : fs::directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      const std::string bytes = read_file(e.path().string());
      SCOPED_TRACE(e.path().string());
      try {
        fn(bytes);
      } catch (const Error&) {
      }
      ++n;
    }
  }
  return n;
}

// fuzz/fuzz_navsim_log.cpp's steps; returns the number of scenes built.
int navsim_log_steps(const std::string& bytes) {
  auto frames = scene::read_navsim_log_bytes(bytes, "fuzz");
  scene::NavsimSceneFilter every;
  every.frame_interval = 1;
  int built = 0;
  for (const scene::NavsimSceneFilter& filter : {scene::NavsimSceneFilter{}, every}) {
    for (const auto& w : scene::navsim_windows(frames, filter)) {
      try {
        scene::Scene s = scene::navsim_scene(frames, w.start, filter, "/nonexistent-blobs", nullptr, false, "fuzz");
        (void)s.current();
        ++built;
      } catch (const Error&) {
      }
    }
  }
  return built;
}

scene::detail::GpkgGeometry decode(const std::string& b) {
  return scene::detail::decode_gpkg(reinterpret_cast<const uint8_t*>(b.data()), b.size());
}

std::string seed(const std::string& target, const std::string& name) {
  return read_file(PRIX_SOURCE_DIR + std::string("/fuzz/corpus/") + target + "/" + name);
}

}  // namespace

TEST(NavsimFuzzRegressions, NavsimLog) {
  EXPECT_GT(replay("navsim_log", [](const std::string& b) { (void)navsim_log_steps(b); }), 0u);
}

// Each bug found (by the fuzzer: crash-*; by review while fixing it: review-*) fails with the
// error that names it, so the replay above also checks them without a sanitizer.
TEST(NavsimFuzzRegressions, NavsimLogBugsAreFileErrors) {
  const std::pair<const char*, const char*> cases[] = {
      // A NumPy array whose BUILD state carried a list (or nothing) instead of bytes: its shape
      // was read from bytes that were never there (ASan: heap-buffer-overflow in array_elem).
      {"crash-62db5c53449ec733024ab4b41274f354ed62da63", "'cams.CAM_L0.distortion': an array of 5 x <f8 has 0 bytes"},
      {"review-list_data.pkl", "an array of 100000 x <f8 has 0 bytes"},
      // driving_command as floats out of int64's range: UB in the cast (UBSan).
      {"review-cmd_float.pkl", "'driving_command': not an integer"},
      {"review-cmd_nan.pkl", "'driving_command': not an integer"},
      // '<U' string arrays: a width std::stoul threw std::invalid_argument / out_of_range for, a
      // width whose n * width * 4 wrapped around, a shape whose product wrapped around.
      {"review-u_bad.pkl", "bad string dtype <Uxx"},
      {"review-u_range.pkl", "bad string dtype"},
      {"review-u_huge.pkl", "bad string dtype"},
      {"review-u_shape.pkl", "array shape overflows"},
      // One memo'd value referenced thousands of times: nested lists (10^9 visits: a hang), a
      // 30 kB string 10^4 times (300 MB of copies), one frame dict 2*10^4 times.
      {"review-nested_bomb.pkl", "more than 16x its size"},
      {"review-string_bomb.pkl", "more than 16x its size"},
      {"review-frame_bomb.pkl", "more than 16x its size"},
  };
  for (auto [name, what] : cases) {
    SCOPED_TRACE(name);
    const std::string b = read_file(PRIX_SOURCE_DIR + std::string("/tests/fixtures/fuzz/navsim_log/") + name);
    try {
      (void)scene::read_navsim_log_bytes(b, "fuzz");
      ADD_FAILURE() << "no error";
    } catch (const FileError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
}

TEST(NavsimFuzzRegressions, GpkgGeometry) {
  EXPECT_GT(replay("gpkg_geometry", [](const std::string& b) {
              auto g = decode(b);
              for (auto& poly : g.polygons)
                for (auto& ring : poly)
                  for (auto& p : ring) EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y));
              for (auto& line : g.lines)
                for (auto& p : line) EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y));
              std::vector<geom::Ring> outers;
              for (auto& poly : g.polygons)
                if (!poly.empty() && poly[0].size() >= 4) outers.push_back(poly[0]);
              if (!outers.empty()) {
                geom::Ring ring = outers.size() == 1 ? outers[0] : geom::largest_ring(outers);
                if (ring.front().x != ring.back().x || ring.front().y != ring.back().y) ring.push_back(ring.front());
                geom::make_ccw(ring);
                (void)geos::bbox_of(ring);
              }
            }),
            0u);
}

TEST(NavsimFuzzSeeds, LogSeedsBuildScenesInEveryProtocol) {
  // 16 frames: one window of the default filter, three of frame_interval 1; log b's first five
  // frames have no route, which leaves one window (frame_interval 1, current frame 5).
  for (auto [name, scenes] : {std::pair{"log_a_p2.pkl", 4}, {"log_b_p4.pkl", 1}, {"log_a_p5.pkl", 4}}) {
    SCOPED_TRACE(name);
    const std::string b = seed("navsim_log", name);
    EXPECT_EQ(scene::read_navsim_log_bytes(b, name).size(), 16u);
    EXPECT_EQ(navsim_log_steps(b), scenes);
  }
  auto p2 = scene::read_navsim_log_bytes(seed("navsim_log", "log_a_p2.pkl"), "p2");
  auto p5 = scene::read_navsim_log_bytes(seed("navsim_log", "log_a_p5.pkl"), "p5");
  for (size_t i = 0; i < p2.size(); ++i) {
    EXPECT_EQ(p2[i].token, p5[i].token);
    EXPECT_EQ(p2[i].ego_rotation, p5[i].ego_rotation);
    EXPECT_EQ(p2[i].anns.size(), p5[i].anns.size());
  }
  // Variants (float32 / int32 / Fortran arrays, tuples, string arrays): log b's frames 2-16, the
  // first three without route: one default window, two of frame_interval 1.
  EXPECT_EQ(navsim_log_steps(seed("navsim_log", "log_b_variants_p5.pkl")), 3);
  EXPECT_EQ(navsim_log_steps(seed("navsim_log", "log_b_variants_p2.pkl")), 2);
  auto v = scene::read_navsim_log_bytes(seed("navsim_log", "log_b_variants_p5.pkl"), "variants");
  ASSERT_EQ(v.size(), 15u);
  EXPECT_TRUE(v[7].has_anns);
  EXPECT_TRUE(v[7].anns.empty());
  EXPECT_EQ(v[0].roadblock_ids.size(), 0u);
  EXPECT_FALSE(v[10].roadblock_ids.empty());
  // A private-test log parses but makes no scene (no anns).
  auto priv = scene::read_navsim_log_bytes(seed("navsim_log", "private_p4.pkl"), "private");
  ASSERT_EQ(priv.size(), 14u);
  EXPECT_FALSE(priv[0].has_anns);
  EXPECT_EQ(navsim_log_steps(seed("navsim_log", "private_p4.pkl")), 0);
}

TEST(NavsimFuzzSeeds, GpkgSeedsDecodeAsWritten) {
  const double x0 = 331000.0, y0 = 4691000.0;
  for (const char* name : {"line_le_env0.gpkg", "line_be_env1.gpkg", "line_z_iso.gpkg", "line_m_iso_be.gpkg",
                           "line_zm_ewkb_srid.gpkg"}) {
    SCOPED_TRACE(name);
    auto g = decode(seed("gpkg_geometry", name));
    ASSERT_EQ(g.lines.size(), 1u);
    ASSERT_EQ(g.lines[0].size(), 8u);
    EXPECT_TRUE(g.polygons.empty());
    EXPECT_DOUBLE_EQ(g.lines[0][3].x, x0 + 9.0);
    EXPECT_DOUBLE_EQ(g.lines[0][3].y, y0 - 1.75 + 0.9);
  }
  for (const char* name : {"polygon_holes_le.gpkg", "polygon_holes_be_z.gpkg", "polygon_ewkb_z_srid_be.gpkg",
                           "polygon_ewkb_m.gpkg", "polygon_zm_iso.gpkg"}) {
    SCOPED_TRACE(name);
    auto g = decode(seed("gpkg_geometry", name));
    ASSERT_EQ(g.polygons.size(), 1u);
    ASSERT_FALSE(g.polygons[0].empty());
    ASSERT_EQ(g.polygons[0][0].size(), 5u);
    EXPECT_DOUBLE_EQ(g.polygons[0][0][2].x, x0 + 70.0);
    EXPECT_DOUBLE_EQ(g.polygons[0][0][2].y, y0 + 20.0);
  }
  EXPECT_EQ(decode(seed("gpkg_geometry", "polygon_holes_le.gpkg")).polygons[0].size(), 3u);
  for (const char* name : {"multipolygon_le.gpkg", "multipolygon_mixed_order.gpkg", "multipolygon_z_iso_be.gpkg"}) {
    SCOPED_TRACE(name);
    EXPECT_EQ(decode(seed("gpkg_geometry", name)).polygons.size(), 2u);
  }
  for (const char* name : {"multiline_zm_ewkb.gpkg", "multiline_m_iso.gpkg"}) {
    SCOPED_TRACE(name);
    EXPECT_EQ(decode(seed("gpkg_geometry", name)).lines.size(), 2u);
  }
  auto empty = decode(seed("gpkg_geometry", "empty_flag.gpkg"));
  EXPECT_TRUE(empty.polygons.empty() && empty.lines.empty());
  auto ep = decode(seed("gpkg_geometry", "empty_polygon.gpkg"));
  ASSERT_EQ(ep.polygons.size(), 1u);
  EXPECT_TRUE(ep.polygons[0].empty());
  EXPECT_THROW(decode(seed("gpkg_geometry", "point_le.gpkg")), Error);
}
