// Polygon operations on rings and polylines, over the project's one GEOS layer (geos.h).
// Predicates follow GEOS semantics: intersects counts touching, contains excludes the boundary.
// Rings may be open or closed; they are closed when converted.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "prix/geom/geos.h"
#include "prix/geom/types.h"

namespace prix::geom {

// An owned GEOS geometry (polygon, multipolygon, linestring, point, ...): the one GEOS owner
// type of the project (geos.h).
using Geometry = geos::Geom;
// True for a null or empty geometry.
bool is_empty(const Geometry& g);

Geometry make_polygon(const Ring& ring);
Geometry make_linestring(const Polyline& line);
Geometry make_point(const Vec2& p);
Geometry make_box(double xmin, double ymin, double xmax, double ymax);

bool intersects(const Geometry& a, const Geometry& b);
bool contains(const Geometry& a, const Geometry& b);  // b strictly inside a (GEOS contains)
bool covers(const Geometry& a, const Geometry& b);
double area(const Geometry& g);
double distance(const Geometry& a, const Geometry& b);
Geometry union_all(const std::vector<Ring>& rings);            // unary union
Geometry intersection(const Geometry& a, const Geometry& b);
Geometry buffer(const Geometry& g, double width, int quadsegs = 16);
Geometry convex_hull(const std::vector<Vec2>& points);
// A prepared geometry for many repeated predicate queries against the same polygon.
class Prepared {
 public:
  explicit Prepared(Geometry g);
  ~Prepared();
  Prepared(const Prepared&) = delete;
  Prepared& operator=(const Prepared&) = delete;
  bool contains_point(const Vec2& p) const;   // strict interior
  bool covers_point(const Vec2& p) const;     // interior or boundary
  bool intersects(const Geometry& g) const;
  bool covers(const Geometry& g) const;
  const Geometry& geometry() const { return g_; }

 private:
  Geometry g_;
  const void* prep_ = nullptr;
};

// Exterior rings of a polygon / multipolygon (holes are dropped), closed.
std::vector<Ring> exterior_rings(const Geometry& g);

// What is wrong with a polygon's outer ring as a map polygon ("" if nothing): fewer than 3
// distinct points, not a valid simple polygon (GEOS isValid reason with its location, e.g. a
// self-intersection), or a clockwise ring when `need_ccw`.
std::string ring_problem(const Ring& ring, bool need_ccw);

// The corridor of a polyline: buffered by half_width with flat caps and round joins; always a
// valid polygon, unlike joined offset curves on a bend tighter than half_width.
Ring corridor_ring(const Polyline& line, double half_width);
// The ring of largest area (the first of equals); empty for no rings.
Ring largest_ring(const std::vector<Ring>& rings);
// The largest outer ring of the union of the parts (how a roadblock connector's polygon is made
// from its lane connectors').
Ring union_outline(const std::vector<Ring>& parts);
// The ring reversed if it is clockwise (shoelace area < 0), so map polygons are counter-clockwise.
void make_ccw(Ring& ring);

// Convenience on rings.
bool rings_intersect(const Ring& a, const Ring& b);
double ring_area(const Ring& r);          // absolute area
bool ring_contains_point(const Ring& r, const Vec2& p);

}  // namespace prix::geom
