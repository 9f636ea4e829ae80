#include "prix/scene/map_check.h"

#include "prix/geom/polygon.h"

namespace prix::scene {

std::vector<MapPolygonProblem> map_polygon_problems(const Map& map, bool need_ccw) {
  std::vector<MapPolygonProblem> out;
  auto check = [&](const char* layer, const std::string& id, const geom::Ring& ring) {
    std::string what = geom::ring_problem(ring, need_ccw);
    if (!what.empty()) out.push_back({layer, id, what});
  };
  for (auto& l : map.lanes) check("lane", l.id, l.polygon);
  for (auto& l : map.lane_connectors) check("lane_connector", l.id, l.polygon);
  for (auto& r : map.roadblocks) check("roadblock", r.id, r.polygon);
  for (auto& r : map.roadblock_connectors) check("roadblock_connector", r.id, r.polygon);
  auto areas = [&](const char* layer, const std::vector<MapArea>& v) {
    for (auto& a : v) check(layer, a.id, a.polygon);
  };
  areas("intersection", map.intersections);
  areas("walkway", map.walkways);
  areas("crosswalk", map.crosswalks);
  areas("carpark", map.carparks);
  areas("stop_polygon", map.stop_polygons);
  return out;
}

void orient_ccw(Map& map) {
  for (auto& l : map.lanes) geom::make_ccw(l.polygon);
  for (auto& l : map.lane_connectors) geom::make_ccw(l.polygon);
  for (auto& r : map.roadblocks) geom::make_ccw(r.polygon);
  for (auto& r : map.roadblock_connectors) geom::make_ccw(r.polygon);
  for (auto* v : {&map.intersections, &map.walkways, &map.crosswalks, &map.carparks, &map.stop_polygons})
    for (auto& a : *v) geom::make_ccw(a.polygon);
}

std::string describe(const MapPolygonProblem& p) { return p.layer + " " + p.id + ": " + p.what; }

}  // namespace prix::scene
