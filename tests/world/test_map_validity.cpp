// Every polygon the world writes must be one NAVSIM accepts: a valid simple polygon (GEOS
// isValid, which refuses self-intersections) with a counter-clockwise outer ring. Run over
// 2,000 generated scenes of the default catalogue (scene data only, no images).
#include <gtest/gtest.h>

#include <map>

#include "prix/geom/polygon.h"
#include "prix/scene/map_check.h"
#include "prix/world/world.h"

using namespace prix;

TEST(MapValidity, EveryWorldPolygonIsValidSimpleAndCounterClockwise2000) {
  world::WorldConfig cfg;
  world::GenerateOptions opt;
  opt.render = false;
  std::map<std::string, int> kinds;
  size_t polygons = 0;
  for (int i = 0; i < 2000; ++i) {
    const uint64_t seed = 70000 + i;
    scene::Scene s = world::generate_scene(cfg, seed, opt);
    kinds[s.scenario]++;
    const auto& m = s.map;
    polygons += m.lanes.size() + m.lane_connectors.size() + m.roadblocks.size() + m.roadblock_connectors.size();
    auto bad = scene::map_polygon_problems(m, true);
    ASSERT_TRUE(bad.empty()) << "seed " << seed << " (" << s.scenario << "): " << scene::describe(bad[0]) << " and "
                             << bad.size() - 1 << " more";
  }
  EXPECT_GT(polygons, 2000u * 20);
  for (auto& k : world::scenario_kinds()) EXPECT_GT(kinds[k], 20) << k;
}

// The checker itself, on hand-made rings.
TEST(MapValidity, RingProblemFindsBowTiesClockwiseAndDegenerateRings) {
  geom::Ring square{{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  EXPECT_EQ(geom::ring_problem(square, true), "");
  geom::Ring cw(square.rbegin(), square.rend());
  EXPECT_NE(geom::ring_problem(cw, true).find("clockwise"), std::string::npos);
  EXPECT_EQ(geom::ring_problem(cw, false), "");
  geom::make_ccw(cw);
  EXPECT_EQ(geom::ring_problem(cw, true), "");
  geom::Ring bow{{0, 0}, {1, 1}, {1, 0}, {0, 1}};  // crosses itself at (0.5, 0.5)
  const std::string why = geom::ring_problem(bow, false);
  EXPECT_NE(why.find("not a valid simple polygon"), std::string::npos) << why;
  EXPECT_NE(why.find("(0.50, 0.50)"), std::string::npos) << why;
  EXPECT_NE(geom::ring_problem({{0, 0}, {1, 0}, {0, 0}}, false).find("fewer than 3"), std::string::npos);
  // The corridor of a hairpin tighter than its half width is still valid.
  geom::Polyline hairpin{{0, 0}, {5, 0}, {5.5, 0.5}, {5, 1}, {0, 1}};
  EXPECT_EQ(geom::ring_problem(geom::corridor_ring(hairpin, 1.8), true), "");
}
