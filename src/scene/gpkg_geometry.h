// The GeoPackage geometry blob decoder of nuplan_map.cpp, declared here (not in include/) only so
// that fuzz/fuzz_gpkg_geometry.cpp and tests/scene/ can call it on raw bytes: it is an
// implementation detail of NuplanMap, not part of prix's API.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "prix/geom/types.h"

namespace prix::scene::detail {

struct GpkgGeometry {
  std::vector<std::vector<std::vector<geom::Vec2>>> polygons;  // polygon -> rings (exterior first)
  std::vector<std::vector<geom::Vec2>> lines;
};

// A GeoPackage binary geometry ("GP" header, optional envelope, then ISO WKB or EWKB, either byte
// order): LineString, Polygon, MultiLineString, MultiPolygon, with Z / M / ZM dropped to x, y.
// Every count is checked against the bytes left before anything is allocated. Throws prix::Error
// ("bad WKB: ...", or naming the header field) on anything else.
GpkgGeometry decode_gpkg(const uint8_t* p, size_t n);

}  // namespace prix::scene::detail
