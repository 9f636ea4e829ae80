// Validity of a scene map's polygons. NAVSIM (through nuPlan's map API and shapely) refuses a
// scene whose lane, connector, roadblock or area polygon is not a valid simple polygon; prix
// checks the same before scoring, and the world checks everything it writes (also orientation).
#pragma once
#include <string>
#include <vector>

#include "prix/scene/scene.h"

namespace prix::scene {

struct MapPolygonProblem {
  std::string layer;  // "lane", "lane_connector", "roadblock", "roadblock_connector", "intersection", ...
  std::string id;
  std::string what;   // geom::ring_problem's reason
};

// Every polygon of the map with a problem; `need_ccw` also requires counter-clockwise rings.
std::vector<MapPolygonProblem> map_polygon_problems(const Map& map, bool need_ccw);
// Reverses every clockwise polygon ring of the map (NAVSIM/nuPlan maps are counter-clockwise).
void orient_ccw(Map& map);
// "lane_connector 2201: not a valid simple polygon (Self-intersection at (3.10, -4.00))".
std::string describe(const MapPolygonProblem& p);

}  // namespace prix::scene
