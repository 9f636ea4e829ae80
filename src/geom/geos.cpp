#include "prix/geom/geos.h"

#include <cstdarg>
#include <cstdio>
#include <string>

#include "prix/core/error.h"

namespace prix::geos {
namespace {
// GEOS reports errors through a handler; the message is kept for the exception that follows.
thread_local std::string g_last_error;
void geos_notice(const char*, void*) {}
void geos_error(const char* msg, void*) { g_last_error = msg ? msg : ""; }

struct Ctx {
  GEOSContextHandle_t h;
  Ctx() {
    h = GEOS_init_r();
    GEOSContext_setNoticeMessageHandler_r(h, geos_notice, nullptr);
    GEOSContext_setErrorMessageHandler_r(h, geos_error, nullptr);
  }
  ~Ctx() { GEOS_finish_r(h); }
};
}  // namespace

GEOSContextHandle_t ctx() {
  thread_local Ctx c;
  return c.h;
}

GEOSCoordSequence* coord_seq(const std::vector<geom::Vec2>& pts, bool close) {
  size_t n = pts.size();
  bool need_close = close && n > 0 && (pts.front().x != pts.back().x || pts.front().y != pts.back().y);
  GEOSCoordSequence* s = GEOSCoordSeq_create_r(ctx(), n + (need_close ? 1 : 0), 2);
  for (size_t i = 0; i < n; ++i) GEOSCoordSeq_setXY_r(ctx(), s, i, pts[i].x, pts[i].y);
  if (need_close) GEOSCoordSeq_setXY_r(ctx(), s, n, pts[0].x, pts[0].y);
  return s;
}

Geom checked(GEOSGeometry* g, const char* what) {
  if (!g) throw Error(std::string("GEOS ") + what + " failed" + (g_last_error.empty() ? "" : ": " + g_last_error));
  return Geom(g);
}
bool predicate(char r, const char* what) {
  if (r == 2) throw Error(std::string("GEOS ") + what + " failed" + (g_last_error.empty() ? "" : ": " + g_last_error));
  return r == 1;
}

void GeomDeleter::operator()(GEOSGeometry* g) const {
  if (g) GEOSGeom_destroy_r(ctx(), g);
}
void PreparedDeleter::operator()(const GEOSPreparedGeometry* g) const {
  if (g) GEOSPreparedGeom_destroy_r(ctx(), g);
}

BBox bbox_of(const std::vector<geom::Vec2>& pts) {
  BBox b;
  if (pts.empty()) return b;
  b.minx = b.maxx = pts[0].x;
  b.miny = b.maxy = pts[0].y;
  for (auto& p : pts) {
    b.minx = std::min(b.minx, p.x);
    b.maxx = std::max(b.maxx, p.x);
    b.miny = std::min(b.miny, p.y);
    b.maxy = std::max(b.maxy, p.y);
  }
  return b;
}

Geom polygon(const std::vector<geom::Vec2>& ring) {
  if (ring.size() < 3) throw Error("polygon needs at least 3 vertices, got " + std::to_string(ring.size()));
  GEOSGeometry* shell = GEOSGeom_createLinearRing_r(ctx(), coord_seq(ring, true));
  if (!shell) throw Error("GEOS: invalid polygon ring");
  return checked(GEOSGeom_createPolygon_r(ctx(), shell, nullptr, 0), "polygon");
}

Geom linestring(const std::vector<geom::Vec2>& pts) {
  if (pts.size() < 2) throw Error("linestring needs at least 2 vertices");
  return checked(GEOSGeom_createLineString_r(ctx(), coord_seq(pts, false)), "linestring");
}

Geom point(double x, double y) { return checked(GEOSGeom_createPointFromXY_r(ctx(), x, y), "point"); }

Prepared prepare(const GEOSGeometry* g) {
  const GEOSPreparedGeometry* p = GEOSPrepare_r(ctx(), g);
  if (!p) throw Error("GEOS prepare failed");
  return Prepared(p);
}

bool intersects(const GEOSGeometry* a, const GEOSGeometry* b) { return predicate(GEOSIntersects_r(ctx(), a, b), "intersects"); }
bool within(const GEOSGeometry* a, const GEOSGeometry* b) { return predicate(GEOSWithin_r(ctx(), a, b), "within"); }
double distance(const GEOSGeometry* a, const GEOSGeometry* b) {
  double d = 0;
  if (!GEOSDistance_r(ctx(), a, b, &d)) throw Error("GEOS distance failed");
  return d;
}
double area(const GEOSGeometry* g) {
  double a = 0;
  if (!GEOSArea_r(ctx(), g, &a)) throw Error("GEOS area failed");
  return a;
}
geom::Vec2 centroid(const GEOSGeometry* g) {
  Geom c = checked(GEOSGetCentroid_r(ctx(), g), "centroid");
  geom::Vec2 v;
  GEOSGeomGetX_r(ctx(), c.get(), &v.x);
  GEOSGeomGetY_r(ctx(), c.get(), &v.y);
  return v;
}
double project(const GEOSGeometry* line, double x, double y) {
  Geom p = point(x, y);
  return GEOSProject_r(ctx(), line, p.get());
}
geom::Vec2 interpolate(const GEOSGeometry* line, double s) {
  Geom p = checked(GEOSInterpolate_r(ctx(), line, s), "interpolate");
  geom::Vec2 v;
  GEOSGeomGetX_r(ctx(), p.get(), &v.x);
  GEOSGeomGetY_r(ctx(), p.get(), &v.y);
  return v;
}
double length(const GEOSGeometry* g) {
  double l = 0;
  GEOSLength_r(ctx(), g, &l);
  return l;
}
Geom buffer(const GEOSGeometry* g, double width, int cap_style) {
  return checked(GEOSBufferWithStyle_r(ctx(), g, width, 16, cap_style, GEOSBUF_JOIN_ROUND, 5.0), "buffer");
}
Geom intersection(const GEOSGeometry* a, const GEOSGeometry* b) { return checked(GEOSIntersection_r(ctx(), a, b), "intersection"); }

std::vector<geom::Vec2> exterior(const GEOSGeometry* g) {
  std::vector<geom::Vec2> out;
  if (!g || GEOSGeomTypeId_r(ctx(), g) != GEOS_POLYGON) return out;
  const GEOSGeometry* ring = GEOSGetExteriorRing_r(ctx(), g);
  const GEOSCoordSequence* s = GEOSGeom_getCoordSeq_r(ctx(), ring);
  unsigned int n = 0;
  GEOSCoordSeq_getSize_r(ctx(), s, &n);
  for (unsigned i = 0; i < n; ++i) {
    geom::Vec2 v;
    GEOSCoordSeq_getXY_r(ctx(), s, i, &v.x, &v.y);
    out.push_back(v);
  }
  return out;
}

}  // namespace prix::geos
