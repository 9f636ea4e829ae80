// Any bytes as a GeoPackage geometry blob (the GP header + WKB decoder of nuplan_map.cpp, see
// src/scene/gpkg_geometry.h): every nuPlan map feature's geometry goes through it before PROJ
// and GEOS see it. Only prix::Error may escape into the catch; anything else (a crash, a
// sanitizer report, a huge allocation, another exception) is a bug.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "../src/scene/gpkg_geometry.h"
#include "prix/core/error.h"
#include "prix/geom/geos.h"
#include "prix/geom/polygon.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    auto g = prix::scene::detail::decode_gpkg(data, size);
    // The decoder promises finite x, y: check it, and touch every point.
    auto check = [](const std::vector<prix::geom::Vec2>& pts) {
      for (auto& p : pts)
        if (!std::isfinite(p.x) || !std::isfinite(p.y)) std::abort();
    };
    for (auto& poly : g.polygons)
      for (auto& ring : poly) check(ring);
    for (auto& line : g.lines) check(line);
    // Then what NuplanMap does with a polygon feature (Impl::ring_of): the largest exterior
    // ring, closed, counter-clockwise, and its box.
    std::vector<prix::geom::Ring> outers;
    for (auto& poly : g.polygons)
      if (!poly.empty() && poly[0].size() >= 4) outers.push_back(poly[0]);
    if (!outers.empty()) {
      prix::geom::Ring ring = outers.size() == 1 ? outers[0] : prix::geom::largest_ring(outers);
      if (ring.front().x != ring.back().x || ring.front().y != ring.back().y) ring.push_back(ring.front());
      prix::geom::make_ccw(ring);
      (void)prix::geos::bbox_of(ring);
    }
  } catch (const prix::Error&) {
  }
  return 0;
}
