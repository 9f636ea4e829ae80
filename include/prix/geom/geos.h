// The one RAII layer over the thread-safe GEOS C API (one context handle per thread), used by
// geometry (polygon.h), the world and the scorer alike. The scorer uses GEOS for every predicate
// so that boundary semantics match shapely (which is GEOS): `intersects` counts touching,
// `contains` excludes the boundary. Every failure GEOS reports becomes a prix::Error carrying
// GEOS's message; nothing is printed. Torch-free.
#pragma once
#include <geos_c.h>

#include <memory>
#include <vector>

#include "prix/geom/types.h"

namespace prix::geos {

// The calling thread's GEOS context (created on first use, destroyed at thread exit).
GEOSContextHandle_t ctx();

struct GeomDeleter {
  void operator()(GEOSGeometry* g) const;
};
struct PreparedDeleter {
  void operator()(const GEOSPreparedGeometry* g) const;
};
using Geom = std::unique_ptr<GEOSGeometry, GeomDeleter>;
using Prepared = std::unique_ptr<const GEOSPreparedGeometry, PreparedDeleter>;

// Owns a GEOS result; throws prix::Error("GEOS <what> failed: <GEOS message>") for null.
Geom checked(GEOSGeometry* g, const char* what);
// A GEOS predicate's char result (2 = exception) as bool; throws on 2.
bool predicate(char r, const char* what);
// A coordinate sequence of the points (closed if `close` and open).
GEOSCoordSequence* coord_seq(const std::vector<geom::Vec2>& pts, bool close);

// Axis-aligned bounding box, used as an exact pre-filter (disjoint boxes => disjoint shapes).
struct BBox {
  double minx = 0, miny = 0, maxx = -1, maxy = -1;
  bool overlaps(const BBox& o) const {
    return !(o.minx > maxx || o.maxx < minx || o.miny > maxy || o.maxy < miny);
  }
  bool contains(double x, double y) const { return x >= minx && x <= maxx && y >= miny && y <= maxy; }
};
BBox bbox_of(const std::vector<geom::Vec2>& pts);

// Polygon from an outer ring (open or closed; closed here if open).
Geom polygon(const std::vector<geom::Vec2>& ring);
Geom linestring(const std::vector<geom::Vec2>& pts);
Geom point(double x, double y);
Prepared prepare(const GEOSGeometry* g);

bool intersects(const GEOSGeometry* a, const GEOSGeometry* b);
bool within(const GEOSGeometry* a, const GEOSGeometry* b);
double distance(const GEOSGeometry* a, const GEOSGeometry* b);
double area(const GEOSGeometry* g);
geom::Vec2 centroid(const GEOSGeometry* g);
// shapely LineString.project(point): arc length of the nearest point.
double project(const GEOSGeometry* line, double x, double y);
// shapely LineString.interpolate(s) (s clamped to [0, length] by GEOS).
geom::Vec2 interpolate(const GEOSGeometry* line, double s);
double length(const GEOSGeometry* g);
// Buffer with round joins, 16 segments per quarter circle; cap: 1 round, 2 flat, 3 square.
Geom buffer(const GEOSGeometry* g, double width, int cap_style);
Geom intersection(const GEOSGeometry* a, const GEOSGeometry* b);
// Outer ring vertices of a polygon (for drawing).
std::vector<geom::Vec2> exterior(const GEOSGeometry* g);

}  // namespace prix::geos
