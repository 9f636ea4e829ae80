#include "prix/geom/polygon.h"

#include <geos_c.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <string>

#include "prix/core/error.h"

namespace prix::geom {

namespace {
using geos::checked;
using geos::ctx;
GEOSCoordSequence* seq(const std::vector<Vec2>& pts, bool close) { return geos::coord_seq(pts, close); }
bool pred(char r, const char* what) { return geos::predicate(r, what); }
}  // namespace

namespace {
// Twice the signed (shoelace) area of a ring: > 0 counter-clockwise, < 0 clockwise.
double twice_signed_area(const Ring& r) {
  double a = 0;
  for (size_t i = 0; i < r.size(); ++i) {
    const Vec2 &p = r[i], &q = r[(i + 1) % r.size()];
    a += p.x * q.y - q.x * p.y;
  }
  return a;
}
}  // namespace

bool is_empty(const Geometry& g) { return !g || GEOSisEmpty_r(ctx(), g.get()) == 1; }

Geometry make_polygon(const Ring& ring) {
  if (ring.size() < 3) return checked(GEOSGeom_createEmptyPolygon_r(ctx()), "empty polygon");
  GEOSGeometry* shell = GEOSGeom_createLinearRing_r(ctx(), seq(ring, true));
  if (!shell) throw Error("GEOS: invalid ring");
  return checked(GEOSGeom_createPolygon_r(ctx(), shell, nullptr, 0), "polygon");
}
Geometry make_linestring(const Polyline& line) {
  if (line.size() < 2) return checked(GEOSGeom_createEmptyLineString_r(ctx()), "empty line");
  return checked(GEOSGeom_createLineString_r(ctx(), seq(line, false)), "linestring");
}
std::string ring_problem(const Ring& ring, bool need_ccw) {
  Ring r = ring;
  while (r.size() > 1 && r.front().x == r.back().x && r.front().y == r.back().y) r.pop_back();
  if (r.size() < 3) return "fewer than 3 distinct points";
  Geometry p = make_polygon(r);
  char* reason = nullptr;
  GEOSGeometry* where = nullptr;
  const char valid = GEOSisValidDetail_r(ctx(), p.get(), 0, &reason, &where);
  std::string out;
  if (valid == 2) throw Error("GEOS isValidDetail failed");
  if (valid == 0) {
    out = "not a valid simple polygon (" + std::string(reason ? reason : "invalid");
    double x = 0, y = 0;
    if (where && GEOSGeomGetX_r(ctx(), where, &x) == 1 && GEOSGeomGetY_r(ctx(), where, &y) == 1) {
      char buf[64];
      std::snprintf(buf, sizeof buf, " at (%.2f, %.2f)", x, y);
      out += buf;
    }
    out += ")";
  }
  if (reason) GEOSFree_r(ctx(), reason);
  if (where) GEOSGeom_destroy_r(ctx(), where);
  if (!out.empty() || !need_ccw) return out;
  if (twice_signed_area(r) <= 0) return "outer ring is clockwise (map polygons are counter-clockwise)";
  return "";
}

Ring corridor_ring(const Polyline& line, double half_width) {
  Geometry l = make_linestring(line);
  Geometry b = checked(GEOSBufferWithStyle_r(ctx(), l.get(), half_width, 8, GEOSBUF_CAP_FLAT, GEOSBUF_JOIN_ROUND, 5.0), "corridor");
  auto rings = exterior_rings(b);
  if (rings.empty()) throw Error("corridor of a degenerate line");
  Ring r = largest_ring(rings);
  make_ccw(r);
  return r;
}

void make_ccw(Ring& ring) {
  if (twice_signed_area(ring) < 0) std::reverse(ring.begin(), ring.end());
}

Ring largest_ring(const std::vector<Ring>& rings) {
  size_t best = 0;
  double best_area = -1;
  for (size_t i = 0; i < rings.size(); ++i) {
    const double a = ring_area(rings[i]);
    if (a > best_area) best_area = a, best = i;  // first of equals
  }
  return rings.empty() ? Ring{} : rings[best];
}

Ring union_outline(const std::vector<Ring>& parts) { return largest_ring(exterior_rings(union_all(parts))); }

Geometry make_point(const Vec2& p) { return checked(GEOSGeom_createPointFromXY_r(ctx(), p.x, p.y), "point"); }
Geometry make_box(double x0, double y0, double x1, double y1) {
  return make_polygon({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}});
}

bool intersects(const Geometry& a, const Geometry& b) { return pred(GEOSIntersects_r(ctx(), a.get(), b.get()), "intersects"); }
bool contains(const Geometry& a, const Geometry& b) { return pred(GEOSContains_r(ctx(), a.get(), b.get()), "contains"); }
bool covers(const Geometry& a, const Geometry& b) { return pred(GEOSCovers_r(ctx(), a.get(), b.get()), "covers"); }
double area(const Geometry& g) {
  double a = 0;
  if (!GEOSArea_r(ctx(), g.get(), &a)) throw Error("GEOS area failed");
  return a;
}
double distance(const Geometry& a, const Geometry& b) {
  double d = 0;
  if (!GEOSDistance_r(ctx(), a.get(), b.get(), &d)) throw Error("GEOS distance failed");
  return d;
}
Geometry union_all(const std::vector<Ring>& rings) {
  std::vector<GEOSGeometry*> parts;
  for (auto& r : rings) {
    if (r.size() < 3) continue;
    Geometry p = make_polygon(r);
    // Repair self-touching rings so the union never throws on slightly bad input.
    if (GEOSisValid_r(ctx(), p.get()) != 1) p = checked(GEOSMakeValid_r(ctx(), p.get()), "make valid");
    parts.push_back(p.release());
  }
  // NB: ownership of the parts moves into the collection.
  GEOSGeometry* coll = GEOSGeom_createCollection_r(ctx(), GEOS_GEOMETRYCOLLECTION, parts.data(), (unsigned)parts.size());
  Geometry c = checked(coll, "collection");
  return checked(GEOSUnaryUnion_r(ctx(), c.get()), "union");
}
Geometry intersection(const Geometry& a, const Geometry& b) {
  return checked(GEOSIntersection_r(ctx(), a.get(), b.get()), "intersection");
}
Geometry buffer(const Geometry& g, double width, int quadsegs) {
  return checked(GEOSBuffer_r(ctx(), g.get(), width, quadsegs), "buffer");
}

Geometry convex_hull(const std::vector<Vec2>& points) {
  std::vector<GEOSGeometry*> parts;
  for (auto& p : points) parts.push_back(make_point(p).release());
  Geometry c = checked(GEOSGeom_createCollection_r(ctx(), GEOS_MULTIPOINT, parts.data(), (unsigned)parts.size()), "multipoint");
  return checked(GEOSConvexHull_r(ctx(), c.get()), "convex hull");
}

Prepared::Prepared(Geometry g) : g_(std::move(g)) { prep_ = GEOSPrepare_r(ctx(), g_.get()); }
Prepared::~Prepared() {
  if (prep_) GEOSPreparedGeom_destroy_r(ctx(), (const GEOSPreparedGeometry*)prep_);
}
bool Prepared::contains_point(const Vec2& p) const {
  Geometry pt = make_point(p);
  return pred(GEOSPreparedContains_r(ctx(), (const GEOSPreparedGeometry*)prep_, pt.get()), "contains");
}
bool Prepared::covers_point(const Vec2& p) const {
  Geometry pt = make_point(p);
  return pred(GEOSPreparedCovers_r(ctx(), (const GEOSPreparedGeometry*)prep_, pt.get()), "covers");
}
bool Prepared::intersects(const Geometry& g) const {
  return pred(GEOSPreparedIntersects_r(ctx(), (const GEOSPreparedGeometry*)prep_, g.get()), "intersects");
}
bool Prepared::covers(const Geometry& g) const {
  return pred(GEOSPreparedCovers_r(ctx(), (const GEOSPreparedGeometry*)prep_, g.get()), "covers");
}

namespace {
Ring ring_of(const GEOSGeometry* lr) {
  Ring r;
  const GEOSCoordSequence* s = GEOSGeom_getCoordSeq_r(ctx(), lr);
  unsigned n = 0;
  GEOSCoordSeq_getSize_r(ctx(), s, &n);
  for (unsigned i = 0; i < n; ++i) {
    double x, y;
    GEOSCoordSeq_getXY_r(ctx(), s, i, &x, &y);
    r.push_back({x, y});
  }
  return r;
}
void collect(const GEOSGeometry* g, std::vector<Ring>& out) {
  const int t = GEOSGeomTypeId_r(ctx(), g);
  if (t == GEOS_POLYGON) {
    if (GEOSisEmpty_r(ctx(), g) != 1) out.push_back(ring_of(GEOSGetExteriorRing_r(ctx(), g)));
  } else if (t == GEOS_MULTIPOLYGON || t == GEOS_GEOMETRYCOLLECTION) {
    const int n = GEOSGetNumGeometries_r(ctx(), g);
    for (int i = 0; i < n; ++i) collect(GEOSGetGeometryN_r(ctx(), g, i), out);
  }
}
}  // namespace

std::vector<Ring> exterior_rings(const Geometry& g) {
  std::vector<Ring> out;
  if (g) collect(g.get(), out);
  return out;
}

bool rings_intersect(const Ring& a, const Ring& b) { return intersects(make_polygon(a), make_polygon(b)); }
double ring_area(const Ring& r) { return area(make_polygon(r)); }
bool ring_contains_point(const Ring& r, const Vec2& p) { return contains(make_polygon(r), make_point(p)); }

}  // namespace prix::geom
