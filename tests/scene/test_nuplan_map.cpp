// nuPlan GeoPackage maps against tests/fixtures/navsim/nuplan_map_fixture.py: every feature equals
// what the script wrote (UTM, through the EPSG:4326 round trip for most layers, directly for the
// EPSG:32619 ones), the square region query, the route ids, the location alias, the cache and
// bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sqlite3.h>
#include <unistd.h>
#include <thread>

#include "../common/navsim_fixture.h"
#include "prix/core/error.h"
#include "prix/geom/polygon.h"
#include "prix/scene/nuplan_map.h"

using namespace prix;
using namespace prix::scene;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string& maps_root() {
  static const std::string r = test_support::navsim_fixture_dir() + "/maps";
  return r;
}
const json& expected() {
  static const json j = [] {
    std::ifstream f(test_support::navsim_fixture_dir() + "/maps_expected.json");
    return json::parse(f);
  }();
  return j;
}
std::string gpkg() { return maps_root() + "/us-ma-boston/9.12.1817/map.gpkg"; }

void expect_pts(const std::vector<geom::Vec2>& got, const json& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i].x, want[i][0].get<double>(), 1e-6) << what << " vertex " << i;
    EXPECT_NEAR(got[i].y, want[i][1].get<double>(), 1e-6) << what << " vertex " << i;
  }
}
void expect_speed(const std::optional<double>& got, const json& want, const std::string& what) {
  if (want.is_null()) {
    EXPECT_FALSE(got.has_value()) << what;
  } else {
    ASSERT_TRUE(got.has_value()) << what;
    EXPECT_DOUBLE_EQ(*got, want.get<double>()) << what;
  }
}
template <class T>
std::set<std::string> ids(const std::vector<T>& v) {
  std::set<std::string> s;
  for (auto& x : v) s.insert(x.id);
  return s;
}
geom::Vec2 local(double x, double y) {
  return {expected()["origin"][0].get<double>() + x, expected()["origin"][1].get<double>() + y};
}

// A copy of the fixture maps root in a fresh temp folder.
struct TempRoot {
  fs::path dir;
  explicit TempRoot(const std::string& name) {
    dir = fs::temp_directory_path() / ("prix_nuplan_map_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    fs::copy(maps_root(), dir, fs::copy_options::recursive);
  }
  ~TempRoot() { fs::remove_all(dir); }
  std::string gpkg() const { return (dir / "us-ma-boston/9.12.1817/map.gpkg").string(); }
};

void sql(const std::string& db, const std::string& statement) {
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  char* msg = nullptr;
  const int rc = sqlite3_exec(h, statement.c_str(), nullptr, nullptr, &msg);
  const std::string m = msg ? msg : "";
  sqlite3_free(msg);
  sqlite3_close(h);
  ASSERT_EQ(rc, SQLITE_OK) << statement << ": " << m;
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const FileError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("NOT A FileError: ") + e.what();
  }
  return "no error";
}

}  // namespace

TEST(NuplanMap, EveryFeatureEqualsTheFixture) {
  NuplanMaps maps(maps_root());
  auto map = maps.open("us-ma-boston");
  const json& e = expected();
  EXPECT_EQ(map->crs(), e["crs"].get<std::string>());
  const Map m = map->all();
  EXPECT_EQ(m.name, "us-ma-boston");

  ASSERT_EQ(m.lanes.size(), e["lanes"].size());
  for (auto& l : m.lanes) {
    ASSERT_TRUE(e["lanes"].contains(l.id)) << l.id;
    const json& w = e["lanes"][l.id];
    EXPECT_EQ(l.roadblock_id, w["roadblock_id"].get<std::string>());
    EXPECT_EQ(l.lane_index, w["lane_index"].get<int>());
    expect_speed(l.speed_limit_mps, w["speed_limit_mps"], "lane " + l.id);
    expect_pts(l.centerline, w["centerline"], "lane " + l.id + " centerline");
    expect_pts(l.left_boundary, w["left_boundary"], "lane " + l.id + " left boundary");
    expect_pts(l.right_boundary, w["right_boundary"], "lane " + l.id + " right boundary");
    expect_pts(l.polygon, w["polygon"], "lane " + l.id + " polygon");
  }
  ASSERT_EQ(m.lane_connectors.size(), e["lane_connectors"].size());
  for (auto& k : m.lane_connectors) {
    ASSERT_TRUE(e["lane_connectors"].contains(k.id)) << k.id;
    const json& w = e["lane_connectors"][k.id];
    EXPECT_EQ(k.roadblock_connector_id, w["roadblock_connector_id"].get<std::string>());
    EXPECT_EQ(k.from_lane_id, w["from_lane_id"].get<std::string>());
    EXPECT_EQ(k.to_lane_id, w["to_lane_id"].get<std::string>());
    expect_speed(k.speed_limit_mps, w["speed_limit_mps"], "connector " + k.id);
    expect_pts(k.centerline, w["centerline"], "connector " + k.id + " centerline");
    expect_pts(k.left_boundary, w["left_boundary"], "connector " + k.id + " left boundary");
    expect_pts(k.right_boundary, w["right_boundary"], "connector " + k.id + " right boundary");
    expect_pts(k.polygon, w["polygon"], "connector " + k.id + " polygon");
    const std::string turn = w["turn"];
    EXPECT_EQ(k.turn, turn == "left" ? DrivingCommand::Left : DrivingCommand::Straight) << k.id;
  }
  ASSERT_EQ(m.roadblocks.size(), e["roadblocks"].size());
  for (auto& r : m.roadblocks) {
    const json& w = e["roadblocks"][r.id];
    EXPECT_EQ(r.lane_ids, w["lane_ids"].get<std::vector<std::string>>()) << r.id;
    expect_pts(r.polygon, w["polygon"], "roadblock " + r.id);
  }
  ASSERT_EQ(m.roadblock_connectors.size(), e["roadblock_connectors"].size());
  for (auto& r : m.roadblock_connectors) {
    const json& w = e["roadblock_connectors"][r.id];
    EXPECT_EQ(r.lane_connector_ids, w["lane_connector_ids"].get<std::vector<std::string>>()) << r.id;
    EXPECT_EQ(r.from_roadblock_id, w["from_roadblock_id"].get<std::string>());
    EXPECT_EQ(r.to_roadblock_id, w["to_roadblock_id"].get<std::string>());
    ASSERT_TRUE(r.intersection_id.has_value());
    EXPECT_EQ(*r.intersection_id, w["intersection_id"].get<std::string>());
    expect_pts(r.polygon, w["polygon"], "roadblock connector " + r.id);
  }
  const std::pair<const std::vector<MapArea>*, const char*> areas[] = {
      {&m.intersections, "intersections"}, {&m.walkways, "walkways"}, {&m.crosswalks, "crosswalks"},
      {&m.carparks, "carparks"}, {&m.stop_polygons, "stop_polygons"}};
  for (auto& [v, name] : areas) {
    ASSERT_EQ(v->size(), e[name].size()) << name;
    for (auto& a : *v) {
      ASSERT_TRUE(e[name].contains(a.id)) << name << " " << a.id;
      expect_pts(a.polygon, e[name][a.id], std::string(name) + " " + a.id);
    }
  }
}

TEST(NuplanMap, BothCrsStoragesAndTheDetails) {
  const json& e = expected();
  // The fixture keeps boundaries (with Z) and walkways in EPSG:32619, the rest in EPSG:4326.
  EXPECT_EQ(e["layer_srs"]["boundaries"].get<int>(), 32619);
  EXPECT_EQ(e["layer_srs"]["walkways"].get<int>(), 32619);
  EXPECT_EQ(e["layer_srs"]["lanes_polygons"].get<int>(), 4326);
  auto map = NuplanMap::load(gpkg(), "us-ma-boston");
  const Map m = map->all();
  // The lon/lat layers come back at the metre, not just within tolerance of each other.
  const Lane* l11 = m.find_lane("11");
  ASSERT_NE(l11, nullptr);
  EXPECT_NEAR(l11->centerline.front().x, local(0, 1.75).x, 1e-6);
  EXPECT_NEAR(l11->centerline.front().y, local(0, 1.75).y, 1e-6);
  EXPECT_EQ(l11->centerline.size(), 31u);  // a vertex every 5 m over 150 m
  // NULL speed limit -> nullopt.
  EXPECT_FALSE(m.find_lane("12")->speed_limit_mps.has_value());
  EXPECT_DOUBLE_EQ(*l11->speed_limit_mps, 13.41);
  // Roadblock lanes left to right; the clockwise rings in the file come back counter-clockwise.
  EXPECT_EQ(m.find_roadblock("1")->lane_ids, (std::vector<std::string>{"11", "12"}));
  auto signed_area = [](const geom::Ring& r) {
    double a = 0;
    for (size_t i = 0; i + 1 < r.size(); ++i) a += r[i].x * r[i + 1].y - r[i + 1].x * r[i].y;
    return a / 2;
  };
  for (auto& l : m.lanes) EXPECT_GT(signed_area(l.polygon), 0) << l.id;
  EXPECT_GT(signed_area(m.find_roadblock("5")->polygon), 0);
  for (auto& w : m.walkways) EXPECT_GT(signed_area(w.polygon), 0) << w.id;
  EXPECT_EQ(m.find_connector("41")->turn, DrivingCommand::Left);
  EXPECT_EQ(m.find_connector("41")->from_lane_id, "11");
  EXPECT_EQ(m.find_connector("41")->to_lane_id, "51");
  // The multipolygon car park keeps its largest part: 40 m x 14 m.
  EXPECT_NEAR(geom::ring_area(m.carparks.at(0).polygon), 40.0 * 14.0, 1e-3);
}

TEST(NuplanMap, RegionIsTheSquareAroundThePointPlusTheRoute) {
  auto map = NuplanMaps(maps_root()).open("us-ma-boston");
  const geom::Vec2 c = local(75, 0);
  Map m = map->region(c.x, c.y, 32.0, {});
  EXPECT_EQ(ids(m.lanes), (std::set<std::string>{"11", "12", "61"}));
  EXPECT_EQ(ids(m.roadblocks), (std::set<std::string>{"1", "6"}));
  EXPECT_TRUE(m.lane_connectors.empty());
  EXPECT_TRUE(m.roadblock_connectors.empty());
  EXPECT_TRUE(m.intersections.empty());
  EXPECT_TRUE(m.crosswalks.empty());  // x 143..149 is outside [43, 107]
  EXPECT_EQ(ids(m.walkways), (std::set<std::string>{"201", "202"}));
  EXPECT_EQ(ids(m.carparks), (std::set<std::string>{"401"}));  // x 20..60: crosses the square's edge
  EXPECT_EQ(m.find_lane("31"), nullptr);

  // nuPlan's query is a box: the square's corner reaches the stop polygon and the crosswalk, which
  // are 37.1 m and 33.2 m from the centre, beyond a 27 m circle.
  const geom::Vec2 c2 = local(120, -30);
  Map sq = map->region(c2.x, c2.y, 27.0, {});
  EXPECT_EQ(ids(sq.stop_polygons), (std::set<std::string>{"501"}));
  EXPECT_EQ(ids(sq.crosswalks), (std::set<std::string>{"301"}));

  // Route ids far away come with their lanes / connectors; unknown ids are skipped.
  Map r = map->region(c.x, c.y, 32.0, {"1", "2", "3", "999"});
  EXPECT_EQ(ids(r.roadblocks), (std::set<std::string>{"1", "3", "6"}));
  EXPECT_EQ(ids(r.roadblock_connectors), (std::set<std::string>{"2"}));
  EXPECT_EQ(ids(r.lane_connectors), (std::set<std::string>{"21", "22"}));
  EXPECT_EQ(ids(r.lanes), (std::set<std::string>{"11", "12", "31", "32", "61"}));
  EXPECT_EQ(r.find_roadblock("5"), nullptr);

  // At the intersection: the connectors by their own geometry, and their parents.
  const geom::Vec2 c3 = local(160, 0);
  Map x = map->region(c3.x, c3.y, 5.0, {});
  EXPECT_EQ(ids(x.lane_connectors), (std::set<std::string>{"21", "22", "41"}));
  EXPECT_EQ(ids(x.roadblock_connectors), (std::set<std::string>{"2", "4"}));
  EXPECT_EQ(ids(x.intersections), (std::set<std::string>{"100"}));
  EXPECT_TRUE(x.lanes.empty());  // x 155..165: lanes end at 150 and start at 170
}

TEST(NuplanMap, CachedPerProcessAndThreadSafe) {
  NuplanMaps a(maps_root()), b(maps_root());
  std::vector<std::shared_ptr<const NuplanMap>> got(4);
  std::vector<std::thread> t;
  for (int i = 0; i < 4; ++i) t.emplace_back([&, i] { got[i] = (i % 2 ? a : b).open("us-ma-boston"); });
  for (auto& th : t) th.join();
  for (auto& g : got) EXPECT_EQ(g.get(), got[0].get());
  // Concurrent region queries agree.
  const geom::Vec2 c = local(75, 0);
  std::vector<size_t> n(4);
  t.clear();
  for (int i = 0; i < 4; ++i)
    t.emplace_back([&, i] {
      for (int k = 0; k < 50; ++k) n[i] = got[0]->region(c.x, c.y, 32.0, {"3"}).lanes.size();
    });
  for (auto& th : t) th.join();
  for (auto v : n) EXPECT_EQ(v, 5u);
}

TEST(NuplanMap, LocationAliasAndVersions) {
  EXPECT_EQ(canonical_map_location("las_vegas"), "us-nv-las-vegas-strip");
  EXPECT_EQ(canonical_map_location("us-ma-boston.gpkg"), "us-ma-boston");
  NuplanMaps maps(maps_root());
  EXPECT_EQ(maps.locations().size(), 4u);
  EXPECT_EQ(maps.version("las_vegas"), "9.15.1915");
  EXPECT_EQ(maps.gpkg_path("las_vegas"), maps_root() + "/us-nv-las-vegas-strip/9.15.1915/map.gpkg");
  // The fixture has no Las Vegas map: the error names the file the JSON points to.
  const std::string err = error_of([&] { maps.open("las_vegas"); });
  EXPECT_NE(err.find("us-nv-las-vegas-strip/9.15.1915/map.gpkg"), std::string::npos) << err;

  // Through the alias onto a real file: copy Boston's map where the JSON says Las Vegas is.
  TempRoot tmp("alias");
  fs::create_directories(tmp.dir / "us-nv-las-vegas-strip/9.15.1915");
  fs::copy_file(tmp.gpkg(), tmp.dir / "us-nv-las-vegas-strip/9.15.1915/map.gpkg");
  auto lv = NuplanMaps(tmp.dir.string()).open("las_vegas");
  EXPECT_EQ(lv->location(), "us-nv-las-vegas-strip");
  EXPECT_EQ(lv->all().name, "us-nv-las-vegas-strip");
}

TEST(NuplanMap, BadInputNamesTheFile) {
  TempRoot tmp("bad");
  // A location the JSON does not list; a JSON version whose folder does not exist.
  NuplanMaps maps(tmp.dir.string());
  std::string err = error_of([&] { maps.open("us-xx-nowhere"); });
  EXPECT_NE(err.find("nuplan-maps-v1.0.json"), std::string::npos) << err;
  EXPECT_NE(err.find("us-xx-nowhere"), std::string::npos) << err;
  {
    json j = json::parse(std::ifstream(tmp.dir / "nuplan-maps-v1.0.json"));
    j["us-ma-boston"]["version"] = "9.99.9999";
    std::ofstream(tmp.dir / "nuplan-maps-v1.0.json") << j.dump();
    err = error_of([&] { NuplanMaps(tmp.dir.string()).open("us-ma-boston"); });
    EXPECT_NE(err.find("us-ma-boston/9.99.9999/map.gpkg"), std::string::npos) << err;
  }
  EXPECT_NE(error_of([&] { NuplanMaps((tmp.dir / "nope").string()); }).find("nuplan-maps-v1.0.json"),
            std::string::npos);

  const std::string good = tmp.gpkg();
  auto variant = [&](const std::string& name) {
    const std::string p = (tmp.dir / (name + ".gpkg")).string();
    fs::copy_file(good, p);
    return p;
  };
  // Truncated, garbage, empty.
  {
    const std::string p = variant("truncated");
    fs::resize_file(p, fs::file_size(p) / 3);
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_EQ(err.rfind(p, 0), 0u) << err;
  }
  {
    const std::string p = (tmp.dir / "garbage.gpkg").string();
    std::ofstream(p) << std::string(5000, 'x');
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_EQ(err.rfind(p, 0), 0u) << err;
  }
  // A missing layer, a missing column, a missing meta CRS.
  {
    const std::string p = variant("no_crosswalks");
    sql(p, "DROP TABLE crosswalks;");
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_EQ(err.rfind(p, 0), 0u) << err;
    EXPECT_NE(err.find("crosswalks"), std::string::npos) << err;
  }
  {
    const std::string p = variant("no_column");
    sql(p, "ALTER TABLE lanes_polygons DROP COLUMN lane_index;");
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_NE(err.find("lanes_polygons"), std::string::npos) << err;
    EXPECT_NE(err.find("lane_index"), std::string::npos) << err;
  }
  {
    const std::string p = variant("no_meta_crs");
    sql(p, "DELETE FROM meta WHERE key = 'projectedCoordSystem';");
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_NE(err.find("projectedCoordSystem"), std::string::npos) << err;
  }
  // Hostile geometry blobs: a point count far past the blob, a cut-off blob, no GP header.
  const std::string far_count = "X'47500003E6100000" + std::string(64, '0') + "0102000000FFFFFF7F'";
  for (const std::string& blob : {far_count, std::string("substr(geom, 1, 60)"), std::string("X'0102000000'")}) {
    const std::string p = variant("blob" + std::to_string(std::hash<std::string>()(blob) % 100000));
    sql(p, "UPDATE walkways SET geom = " + blob + " WHERE fid = 202;");
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_EQ(err.rfind(p, 0), 0u) << err;
    EXPECT_NE(err.find("walkways fid 202"), std::string::npos) << err;
  }
  // A dangling reference: a lane whose roadblock is missing.
  {
    const std::string p = variant("dangling");
    sql(p, "DELETE FROM lane_groups_polygons WHERE fid = 5;");
    err = error_of([&] { NuplanMap::load(p, "us-ma-boston"); });
    EXPECT_NE(err.find("lane_group_fid 5"), std::string::npos) << err;
  }
}

TEST(NuplanMap, LoadTimeAndMemory) {
  const auto t0 = std::chrono::steady_clock::now();
  auto map = NuplanMap::load(gpkg(), "us-ma-boston");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto st = map->stats();
  EXPECT_EQ(st.lanes, 6u);
  EXPECT_EQ(st.lane_connectors, 3u);
  EXPECT_EQ(st.roadblocks, 4u);
  EXPECT_EQ(st.roadblock_connectors, 2u);
  EXPECT_EQ(st.areas, 6u);
  const geom::Vec2 c = local(75, 0);
  const auto t1 = std::chrono::steady_clock::now();
  for (int i = 0; i < 1000; ++i) map->region(c.x, c.y, 100.0, {"3"});
  const double q = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() / 1000;
  std::printf("fixture map: load %.2f ms, %zu vertices, ~%zu kB; region(100 m) %.1f us\n", s * 1e3, st.vertices,
              st.approx_bytes / 1024, q * 1e6);
}
