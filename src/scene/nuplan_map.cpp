#include "prix/scene/nuplan_map.h"

#include <proj.h>
#include <sqlite3.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <future>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <unordered_map>

#include "prix/core/error.h"
#include "prix/geom/geos.h"
#include "prix/geom/polygon.h"
#include "gpkg_geometry.h"

namespace prix::scene {
namespace {

using geom::Vec2;

// ---------------------------------------------------------------- GeoPackage binary + WKB
// Decoded by hand rather than by GEOS's WKB reader: every count is checked against the bytes
// left before anything is allocated (GEOS 3.11 sizes its sequences from the declared count), and
// the coordinates are needed as plain arrays for PROJ anyway.
using Decoded = detail::GpkgGeometry;

class WkbReader {
 public:
  WkbReader(const uint8_t* p, size_t n) : p_(p), n_(n) {}
  void geometry(Decoded& out, int depth) {
    if (depth > 1) fail("nested collection");
    const bool le = byte() == 1;
    uint32_t type = u32(le);
    // EWKB flags, then ISO's thousands (Z 1000, M 2000, ZM 3000).
    bool z = type & 0x80000000u, m = type & 0x40000000u;
    if (type & 0x20000000u) u32(le);  // EWKB SRID
    type &= 0x0fffffffu;
    if (type >= 1000 && type < 4000) {
      const uint32_t dims = type / 1000;
      z = z || dims == 1 || dims == 3;
      m = m || dims == 2 || dims == 3;
      type %= 1000;
    }
    const size_t dim = 2 + (z ? 1 : 0) + (m ? 1 : 0);
    switch (type) {
      case 2: out.lines.push_back(points(le, dim)); break;
      case 3: {
        const uint32_t rings = count(le, 4);
        std::vector<std::vector<Vec2>> poly;
        for (uint32_t i = 0; i < rings; ++i) poly.push_back(points(le, dim));
        out.polygons.push_back(std::move(poly));
        break;
      }
      case 5:
      case 6: {
        const uint32_t parts = count(le, 9);
        for (uint32_t i = 0; i < parts; ++i) {
          const size_t before = out.lines.size() + out.polygons.size();
          geometry(out, depth + 1);
          if (out.lines.size() + out.polygons.size() != before + 1) fail("bad multi-geometry part");
        }
        break;
      }
      default: fail("unsupported WKB geometry type " + std::to_string(type));
    }
  }
  size_t left() const { return n_ - i_; }

 private:
  [[noreturn]] void fail(const std::string& what) const { throw Error("bad WKB: " + what); }
  void need(size_t k) const {
    if (k > n_ - i_) fail("truncated (needs " + std::to_string(k) + " more bytes, has " + std::to_string(n_ - i_) + ")");
  }
  uint8_t byte() {
    need(1);
    const uint8_t b = p_[i_++];
    if (b > 1) fail("byte order " + std::to_string(b));
    return b;
  }
  uint32_t u32(bool le) {
    need(4);
    uint32_t v = le ? (uint32_t(p_[i_]) | uint32_t(p_[i_ + 1]) << 8 | uint32_t(p_[i_ + 2]) << 16 | uint32_t(p_[i_ + 3]) << 24)
                    : (uint32_t(p_[i_ + 3]) | uint32_t(p_[i_ + 2]) << 8 | uint32_t(p_[i_ + 1]) << 16 | uint32_t(p_[i_]) << 24);
    i_ += 4;
    return v;
  }
  double f64(bool le) {
    need(8);
    uint8_t b[8];
    for (int k = 0; k < 8; ++k) b[k] = le ? p_[i_ + k] : p_[i_ + 7 - k];
    i_ += 8;
    double d;
    std::memcpy(&d, b, 8);  // the host is little endian (x86-64, aarch64)
    return d;
  }
  // A count whose items need at least min_item_bytes each must fit in what is left.
  uint32_t count(bool le, size_t min_item_bytes) {
    const uint32_t c = u32(le);
    if (c > (n_ - i_) / min_item_bytes) fail("count " + std::to_string(c) + " exceeds the blob");
    return c;
  }
  std::vector<Vec2> points(bool le, size_t dim) {
    const uint32_t c = count(le, dim * 8);
    std::vector<Vec2> v(c);
    for (uint32_t k = 0; k < c; ++k) {
      v[k].x = f64(le);
      v[k].y = f64(le);
      for (size_t e = 2; e < dim; ++e) f64(le);
      if (!std::isfinite(v[k].x) || !std::isfinite(v[k].y)) fail("non-finite coordinate");
    }
    return v;
  }
  const uint8_t* p_;
  size_t n_, i_ = 0;
};

}  // namespace

// GeoPackage binary: "GP", version, flags (bit 0 byte order, bits 1-3 envelope kind, bit 4
// empty), srs_id, envelope, then standard WKB.
detail::GpkgGeometry detail::decode_gpkg(const uint8_t* p, size_t n) {
  if (n < 8 || p[0] != 'G' || p[1] != 'P') throw Error("not a GeoPackage geometry blob (no 'GP' header)");
  if (p[2] != 0) throw Error("unsupported GeoPackage geometry version " + std::to_string(p[2]));
  const int env = (p[3] >> 1) & 7;
  static const size_t env_bytes[] = {0, 32, 48, 48, 64};
  if (env > 4) throw Error("bad GeoPackage envelope code " + std::to_string(env));
  const size_t off = 8 + env_bytes[env];
  if (n < off) throw Error("truncated GeoPackage geometry header");
  Decoded d;
  if (p[3] & 0x10) return d;  // empty geometry
  WkbReader r(p + off, n - off);
  r.geometry(d, 0);
  return d;
}

namespace {

// ---------------------------------------------------------------- SQLite
struct Db {
  sqlite3* db = nullptr;
  std::string path;
  ~Db() {
    if (db) sqlite3_close(db);
  }
  [[noreturn]] void fail(const std::string& where, int rc = SQLITE_OK) const {
    std::string msg = where;
    if (rc != SQLITE_OK) msg += std::string(": ") + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
    throw FileError(path, msg);
  }
};

struct Stmt {
  sqlite3_stmt* s = nullptr;
  const Db& db;
  std::string where;
  Stmt(const Db& d, const std::string& sql, std::string w) : db(d), where(std::move(w)) {
    const int rc = sqlite3_prepare_v2(d.db, sql.c_str(), -1, &s, nullptr);
    if (rc != SQLITE_OK) d.fail(where, rc);
  }
  ~Stmt() { sqlite3_finalize(s); }
  bool step() {
    const int rc = sqlite3_step(s);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    db.fail(where, rc);
  }
};

std::string quote_ident(const std::string& s) {
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

// One column value of a row, as SQLite typed it.
struct Value {
  int type = SQLITE_NULL;
  int64_t i = 0;
  double d = 0;
  std::string s;
};

struct Row {
  int64_t fid = 0;
  Decoded geom;
  std::vector<Value> v;
};

struct LayerRows {
  std::string name;
  std::vector<std::string> columns;
  std::vector<Row> rows;
};

// Maps a layer's coordinates into the meta CRS; identity when the layer already is in it.
class Projector {
 public:
  Projector(PJ_CONTEXT* ctx, const std::string& src, const std::string& dst, bool identity) : ctx_(ctx) {
    if (identity) return;
    PJ* p = proj_create_crs_to_crs(ctx, src.c_str(), dst.c_str(), nullptr);
    if (!p) throw Error("PROJ cannot transform " + src + " -> " + dst + ": " + err());
    pj_ = proj_normalize_for_visualization(ctx, p);  // x = longitude, as GeoPackage stores
    proj_destroy(p);
    if (!pj_) throw Error("PROJ cannot normalise " + src + " -> " + dst + ": " + err());
  }
  ~Projector() {
    if (pj_) proj_destroy(pj_);
  }
  Projector(const Projector&) = delete;
  Projector& operator=(const Projector&) = delete;
  void apply(std::vector<Vec2>& pts) const {
    if (!pj_ || pts.empty()) return;
    proj_errno_reset(pj_);
    proj_trans_generic(pj_, PJ_FWD, &pts[0].x, sizeof(Vec2), pts.size(), &pts[0].y, sizeof(Vec2), pts.size(),
                       nullptr, 0, 0, nullptr, 0, 0);
    const int e = proj_errno(pj_);
    if (e) throw Error(std::string("PROJ transform failed: ") + proj_context_errno_string(ctx_, e));
    for (auto& p : pts)
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) throw Error("PROJ transform gave a non-finite coordinate");
  }

 private:
  std::string err() const { return proj_context_errno_string(ctx_, proj_context_errno(ctx_)); }
  PJ_CONTEXT* ctx_;
  PJ* pj_ = nullptr;
};

std::string upper(std::string s) {
  for (auto& c : s) c = char(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

class Reader {
 public:
  Reader(const std::string& path) {
    db_.path = path;
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) throw FileError(path, "nuPlan map not found");
    const int rc = sqlite3_open_v2(path.c_str(), &db_.db, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr);
    if (rc != SQLITE_OK) db_.fail("cannot open as SQLite", rc);
    Stmt s(db_, "SELECT name FROM sqlite_master WHERE type IN ('table', 'view')", "not a GeoPackage (SQLite) file");
    while (s.step()) tables_.push_back(reinterpret_cast<const char*>(sqlite3_column_text(s.s, 0)));
    for (auto* t : {"gpkg_geometry_columns", "gpkg_spatial_ref_sys"})
      if (!has_table(t)) db_.fail(std::string("not a GeoPackage: no table ") + t);
    ctx_.reset(proj_context_create());
    read_meta();
  }
  const std::string& crs() const { return crs_; }
  const std::string& path() const { return db_.path; }

  // Every row of a layer in fid order, geometry in the meta CRS, the named columns as values.
  LayerRows read(const std::string& layer, const std::vector<std::string>& columns) {
    if (!has_table(layer)) db_.fail("missing layer " + layer);
    const std::string where = "layer " + layer;
    std::string geom_col, src;
    bool identity = false;
    {
      Stmt s(db_,
             "SELECT g.column_name, g.srs_id, s.organization, s.organization_coordsys_id, s.definition "
             "FROM gpkg_geometry_columns g LEFT JOIN gpkg_spatial_ref_sys s ON s.srs_id = g.srs_id "
             "WHERE g.table_name = ?",
             where);
      sqlite3_bind_text(s.s, 1, layer.c_str(), -1, SQLITE_TRANSIENT);
      if (!s.step()) db_.fail(where + ": not in gpkg_geometry_columns");
      geom_col = text(s.s, 0);
      const int64_t srs = sqlite3_column_int64(s.s, 1);
      if (sqlite3_column_type(s.s, 2) == SQLITE_NULL)
        db_.fail(where + ": srs_id " + std::to_string(srs) + " is not in gpkg_spatial_ref_sys");
      const std::string org = upper(text(s.s, 2));
      const int64_t code = sqlite3_column_int64(s.s, 3);
      if (srs == 0 || srs == -1 || org == "NONE") db_.fail(where + ": undefined CRS (srs_id " + std::to_string(srs) + ")");
      src = org == "EPSG" ? "EPSG:" + std::to_string(code) : text(s.s, 4);
      identity = upper(src) == upper(crs_);
    }
    std::string pk;
    std::vector<std::string> have;
    {
      Stmt s(db_, "PRAGMA table_info(" + quote_ident(layer) + ")", where);
      while (s.step()) {
        have.push_back(text(s.s, 1));
        if (sqlite3_column_int(s.s, 5) == 1) pk = have.back();
      }
    }
    if (pk.empty()) db_.fail(where + ": no integer primary key (fid)");
    for (auto& c : columns)
      if (std::find(have.begin(), have.end(), c) == have.end()) db_.fail(where + ": missing column " + c);
    auto& proj = projector(src, identity, where);

    std::string sql = "SELECT " + quote_ident(pk) + ", " + quote_ident(geom_col);
    for (auto& c : columns) sql += ", " + quote_ident(c);
    sql += " FROM " + quote_ident(layer) + " ORDER BY 1";
    Stmt s(db_, sql, where);
    LayerRows out{layer, columns, {}};
    while (s.step()) {
      Row r;
      r.fid = sqlite3_column_int64(s.s, 0);
      const std::string at = where + " fid " + std::to_string(r.fid);
      if (sqlite3_column_type(s.s, 1) != SQLITE_BLOB) db_.fail(at + ": geometry is NULL or not a blob");
      const auto* blob = static_cast<const uint8_t*>(sqlite3_column_blob(s.s, 1));
      const size_t n = size_t(sqlite3_column_bytes(s.s, 1));
      try {
        r.geom = detail::decode_gpkg(blob, n);
        for (auto& poly : r.geom.polygons)
          for (auto& ring : poly) proj.apply(ring);
        for (auto& line : r.geom.lines) proj.apply(line);
      } catch (const FileError&) {
        throw;
      } catch (const Error& e) {
        db_.fail(at + ": " + e.what());
      }
      for (size_t k = 0; k < columns.size(); ++k) {
        Value v;
        const int col = int(k) + 2;
        v.type = sqlite3_column_type(s.s, col);
        if (v.type == SQLITE_INTEGER) v.i = sqlite3_column_int64(s.s, col);
        if (v.type == SQLITE_FLOAT) v.d = sqlite3_column_double(s.s, col);
        if (v.type == SQLITE_TEXT) v.s = text(s.s, col);
        r.v.push_back(std::move(v));
      }
      out.rows.push_back(std::move(r));
    }
    return out;
  }
  [[noreturn]] void fail(const std::string& what) const { db_.fail(what); }

 private:
  static std::string text(sqlite3_stmt* s, int col) {
    const auto* t = sqlite3_column_text(s, col);
    return t ? reinterpret_cast<const char*>(t) : "";
  }
  bool has_table(const std::string& t) const { return std::find(tables_.begin(), tables_.end(), t) != tables_.end(); }
  void read_meta() {
    if (!has_table("meta")) db_.fail("missing layer meta");
    Stmt s(db_, "SELECT value FROM meta WHERE key = 'projectedCoordSystem'", "layer meta");
    if (!s.step() || sqlite3_column_type(s.s, 0) == SQLITE_NULL)
      db_.fail("layer meta: no projectedCoordSystem row");
    crs_ = text(s.s, 0);
    PJ* p = proj_create(ctx_.get(), crs_.c_str());
    if (!p) db_.fail("layer meta: projectedCoordSystem '" + crs_ + "' is not a CRS PROJ knows");
    const PJ_TYPE t = proj_get_type(p);
    proj_destroy(p);
    if (t != PJ_TYPE_PROJECTED_CRS) db_.fail("layer meta: projectedCoordSystem '" + crs_ + "' is not a projected CRS");
  }
  const Projector& projector(const std::string& src, bool identity, const std::string& where) {
    auto it = projectors_.find(src);
    if (it != projectors_.end()) return *it->second;
    try {
      auto p = std::make_unique<Projector>(ctx_.get(), src, crs_, identity);
      return *projectors_.emplace(src, std::move(p)).first->second;
    } catch (const Error& e) {
      db_.fail(where + ": " + e.what());
    }
  }
  struct CtxDeleter {
    void operator()(PJ_CONTEXT* c) const { proj_context_destroy(c); }
  };
  Db db_;
  std::vector<std::string> tables_;
  std::unique_ptr<PJ_CONTEXT, CtxDeleter> ctx_;  // outlives projectors_ (declared after it)
  std::string crs_;
  std::map<std::string, std::unique_ptr<Projector>> projectors_;
};

// Column access with errors naming layer, fid and column.
struct Cols {
  const Reader& rd;
  const LayerRows& l;
  const Row& r;
  size_t idx(const std::string& c) const {
    return size_t(std::find(l.columns.begin(), l.columns.end(), c) - l.columns.begin());
  }
  [[noreturn]] void fail(const std::string& c, const std::string& what) const {
    rd.fail("layer " + l.name + " fid " + std::to_string(r.fid) + ": column " + c + " " + what);
  }
  std::optional<int64_t> opt_int(const std::string& c) const {
    const Value& v = r.v.at(idx(c));
    if (v.type == SQLITE_NULL) return std::nullopt;
    if (v.type == SQLITE_INTEGER) return v.i;
    if (v.type == SQLITE_FLOAT) {
      if (std::isnan(v.d)) return std::nullopt;
      if (v.d == std::floor(v.d) && std::fabs(v.d) < 9e15) return int64_t(v.d);
    }
    if (v.type == SQLITE_TEXT && !v.s.empty()) {
      char* end = nullptr;
      const long long x = std::strtoll(v.s.c_str(), &end, 10);
      if (end && *end == 0) return x;
    }
    fail(c, "is not an integer");
  }
  int64_t req_int(const std::string& c) const {
    auto v = opt_int(c);
    if (!v) fail(c, "is NULL");
    return *v;
  }
  std::optional<double> opt_real(const std::string& c) const {
    const Value& v = r.v.at(idx(c));
    if (v.type == SQLITE_NULL) return std::nullopt;
    if (v.type == SQLITE_INTEGER) return double(v.i);
    if (v.type == SQLITE_FLOAT) return std::isnan(v.d) ? std::nullopt : std::optional<double>(v.d);
    fail(c, "is not a number");
  }
};

std::string sid(int64_t v) { return std::to_string(v); }

// ---------------------------------------------------------------- index
// The geometry a layer's proximity query tests, with its bounding box.
struct Shape {
  bool line = false;
  std::vector<Vec2> pts;
  geos::BBox box;
};

class Index {
 public:
  Index() = default;
  Index(const Index&) = delete;
  Index& operator=(const Index&) = delete;
  ~Index() {
    if (tree_) GEOSSTRtree_destroy_r(geos::ctx(), tree_);
  }
  void build(const std::vector<Shape>& shapes) {
    shapes_ = &shapes;
    ids_.resize(shapes.size());
    tree_ = GEOSSTRtree_create_r(geos::ctx(), 10);
    if (!tree_) throw Error("GEOS STRtree_create failed");
    for (size_t i = 0; i < shapes.size(); ++i) {
      ids_[i] = i;
      const auto& b = shapes[i].box;
      // STRtree keeps only the envelope of what is inserted.
      auto env = geos::linestring({{b.minx, b.miny}, {b.maxx, b.maxy}});
      GEOSSTRtree_insert_r(geos::ctx(), tree_, env.get(), &ids_[i]);
    }
    // GEOS builds the tree on its first query; do that here, single-threaded, so that later
    // concurrent queries only read it.
    std::vector<size_t> unused;
    query({0, 0, 0, 0}, nullptr, unused);
  }
  // Indices (ascending) of the shapes intersecting the box (exactly, with GEOS for shapes that
  // straddle its edge).
  void query(const geos::BBox& q, const GEOSPreparedGeometry* qgeom, std::vector<size_t>& out) const {
    out.clear();
    if (!tree_) return;
    auto env = geos::linestring({{q.minx, q.miny}, {q.maxx, q.maxy}});
    std::vector<size_t> cand;
    GEOSSTRtree_query_r(
        geos::ctx(), tree_, env.get(),
        [](void* item, void* user) { static_cast<std::vector<size_t>*>(user)->push_back(*static_cast<size_t*>(item)); },
        &cand);
    if (!qgeom) return;
    std::sort(cand.begin(), cand.end());
    for (size_t i : cand) {
      const Shape& s = (*shapes_)[i];
      if (!s.box.overlaps(q)) continue;
      const bool inside = s.box.minx >= q.minx && s.box.maxx <= q.maxx && s.box.miny >= q.miny && s.box.maxy <= q.maxy;
      if (!inside) {
        auto g = s.line ? geos::linestring(s.pts) : geos::polygon(s.pts);
        if (!geos::predicate(GEOSPreparedIntersects_r(geos::ctx(), qgeom, g.get()), "prepared intersects")) continue;
      }
      out.push_back(i);
    }
  }

 private:
  const std::vector<Shape>* shapes_ = nullptr;
  std::vector<size_t> ids_;
  GEOSSTRtree* tree_ = nullptr;
};

template <class T>
struct Layer {
  std::vector<T> items;  // fid order
  std::vector<Shape> shapes;
  std::unordered_map<std::string, size_t> by_id;
  Index index;
  void finish() {
    for (size_t i = 0; i < items.size(); ++i) by_id.emplace(items[i].id, i);
    index.build(shapes);
  }
  const T* find(const std::string& id) const {
    auto it = by_id.find(id);
    return it == by_id.end() ? nullptr : &items[it->second];
  }
};

double line_length(const std::vector<Vec2>& l) {
  double s = 0;
  for (size_t i = 1; i < l.size(); ++i) s += std::hypot(l[i].x - l[i - 1].x, l[i].y - l[i - 1].y);
  return s;
}

DrivingCommand turn_of(const geom::Polyline& c) {
  if (c.size() < 2) return DrivingCommand::Straight;
  const size_t n = c.size();
  const double h0 = std::atan2(c[1].y - c[0].y, c[1].x - c[0].x);
  const double h1 = std::atan2(c[n - 1].y - c[n - 2].y, c[n - 1].x - c[n - 2].x);
  const double d = geom::wrap_angle(h1 - h0);
  if (d > M_PI / 4) return DrivingCommand::Left;
  if (d < -M_PI / 4) return DrivingCommand::Right;
  return DrivingCommand::Straight;
}

}  // namespace

// ---------------------------------------------------------------- the map
struct NuplanMap::Impl {
  std::string location, path, crs;
  Layer<Lane> lanes;
  Layer<LaneConnector> connectors;
  Layer<Roadblock> roadblocks;
  Layer<RoadblockConnector> rb_connectors;
  Layer<MapArea> intersections, walkways, crosswalks, carparks, stop_polygons;
  double load_s = 0;

  // Exterior ring of the largest polygon part, closed and counter-clockwise.
  static geom::Ring ring_of(const Reader& rd, const LayerRows& l, const Row& r) {
    if (r.geom.polygons.empty() || !r.geom.lines.empty())
      rd.fail("layer " + l.name + " fid " + std::to_string(r.fid) + ": geometry is not a (multi)polygon");
    std::vector<geom::Ring> outers;
    for (auto& p : r.geom.polygons) {
      if (p.empty() || p[0].size() < 4)
        rd.fail("layer " + l.name + " fid " + std::to_string(r.fid) + ": polygon ring with fewer than 4 points");
      outers.push_back(p[0]);
    }
    geom::Ring ring = outers.size() == 1 ? outers[0] : geom::largest_ring(outers);
    if (ring.front().x != ring.back().x || ring.front().y != ring.back().y) ring.push_back(ring.front());
    geom::make_ccw(ring);
    return ring;
  }
  static geom::Polyline line_of(const Reader& rd, const LayerRows& l, const Row& r) {
    if (r.geom.lines.empty() || !r.geom.polygons.empty())
      rd.fail("layer " + l.name + " fid " + std::to_string(r.fid) + ": geometry is not a (multi)linestring");
    size_t best = 0;
    for (size_t i = 1; i < r.geom.lines.size(); ++i)
      if (line_length(r.geom.lines[i]) > line_length(r.geom.lines[best])) best = i;
    if (r.geom.lines[best].size() < 2)
      rd.fail("layer " + l.name + " fid " + std::to_string(r.fid) + ": linestring with fewer than 2 points");
    return r.geom.lines[best];
  }
  static Shape shape_of(const Reader& rd, const LayerRows& l, const Row& r) {
    Shape s;
    s.line = !r.geom.lines.empty();
    s.pts = s.line ? line_of(rd, l, r) : ring_of(rd, l, r);
    s.box = geos::bbox_of(s.pts);
    return s;
  }

  void read_area(Reader& rd, const std::string& layer, Layer<MapArea>& out) {
    auto l = rd.read(layer, {});
    for (auto& r : l.rows) {
      out.items.push_back({sid(r.fid), ring_of(rd, l, r)});
      out.shapes.push_back(shape_of(rd, l, r));
    }
    out.finish();
  }

  using PathMap = std::unordered_map<int64_t, geom::Polyline>;

  // lanes_polygons: each lane with its roadblock, index, speed limit, boundaries and baseline path.
  void read_lanes(Reader& rd, const PathMap& boundaries, const PathMap& lane_paths) {
    auto boundary = [&](const Cols& c, const std::string& col) -> geom::Polyline {
      const auto id = c.opt_int(col);
      if (!id) return {};
      auto it = boundaries.find(*id);
      if (it == boundaries.end()) c.fail(col, std::to_string(*id) + " is not in layer boundaries");
      return it->second;
    };
    auto l = rd.read("lanes_polygons", {"lane_group_fid", "lane_index", "left_boundary_fid", "right_boundary_fid",
                                        "speed_limit_mps"});
    for (auto& r : l.rows) {
      Cols c{rd, l, r};
      Lane lane;
      lane.id = sid(r.fid);
      lane.roadblock_id = sid(c.req_int("lane_group_fid"));
      lane.lane_index = int(c.req_int("lane_index"));
      lane.speed_limit_mps = c.opt_real("speed_limit_mps");
      lane.left_boundary = boundary(c, "left_boundary_fid");
      lane.right_boundary = boundary(c, "right_boundary_fid");
      lane.polygon = ring_of(rd, l, r);
      auto it = lane_paths.find(r.fid);
      if (it == lane_paths.end()) rd.fail("layer baseline_paths: no row with lane_fid " + lane.id);
      lane.centerline = it->second;
      lanes.items.push_back(std::move(lane));
      lanes.shapes.push_back(shape_of(rd, l, r));
    }
  }

  // lane_connectors with their scaled-width polygons, boundaries and baseline paths.
  void read_lane_connectors(Reader& rd, const PathMap& boundaries, const PathMap& connector_paths) {
    struct Poly {
      geom::Ring ring;
      std::optional<int64_t> left, right;
    };
    std::unordered_map<int64_t, Poly> polys;
    auto l = rd.read("gen_lane_connectors_scaled_width_polygons",
                     {"lane_connector_fid", "left_boundary_fid", "right_boundary_fid"});
    for (auto& r : l.rows) {
      Cols c{rd, l, r};
      const int64_t id = c.req_int("lane_connector_fid");
      Poly p{ring_of(rd, l, r), c.opt_int("left_boundary_fid"), c.opt_int("right_boundary_fid")};
      for (auto& b : {p.left, p.right})
        if (b && !boundaries.count(*b)) c.fail(b == p.left ? "left_boundary_fid" : "right_boundary_fid",
                                               std::to_string(*b) + " is not in layer boundaries");
      if (!polys.emplace(id, std::move(p)).second) c.fail("lane_connector_fid", "repeats " + std::to_string(id));
    }
    auto lc = rd.read("lane_connectors",
                      {"entry_lane_fid", "exit_lane_fid", "lane_group_connector_fid", "speed_limit_mps"});
    for (auto& r : lc.rows) {
      Cols c{rd, lc, r};
      LaneConnector k;
      k.id = sid(r.fid);
      k.roadblock_connector_id = sid(c.req_int("lane_group_connector_fid"));
      k.from_lane_id = sid(c.req_int("exit_lane_fid"));
      k.to_lane_id = sid(c.req_int("entry_lane_fid"));
      k.speed_limit_mps = c.opt_real("speed_limit_mps");
      auto pit = polys.find(r.fid);
      if (pit == polys.end())
        rd.fail("layer gen_lane_connectors_scaled_width_polygons: no row with lane_connector_fid " + k.id);
      k.polygon = pit->second.ring;
      if (pit->second.left) k.left_boundary = boundaries.at(*pit->second.left);
      if (pit->second.right) k.right_boundary = boundaries.at(*pit->second.right);
      auto bit = connector_paths.find(r.fid);
      if (bit == connector_paths.end()) rd.fail("layer baseline_paths: no row with lane_connector_fid " + k.id);
      k.centerline = bit->second;
      k.turn = turn_of(k.centerline);
      connectors.items.push_back(std::move(k));
      connectors.shapes.push_back(shape_of(rd, lc, r));
    }
  }

  // lane_groups_polygons (roadblocks) and lane_group_connectors (roadblock connectors).
  void read_roadblocks(Reader& rd) {
    auto g = rd.read("lane_groups_polygons", {});
    for (auto& r : g.rows) {
      roadblocks.items.push_back({sid(r.fid), {}, ring_of(rd, g, r)});
      roadblocks.shapes.push_back(shape_of(rd, g, r));
    }
    auto l = rd.read("lane_group_connectors", {"from_lane_group_fid", "to_lane_group_fid", "intersection_fid"});
    for (auto& r : l.rows) {
      Cols c{rd, l, r};
      RoadblockConnector k;
      k.id = sid(r.fid);
      k.from_roadblock_id = sid(c.req_int("from_lane_group_fid"));
      k.to_roadblock_id = sid(c.req_int("to_lane_group_fid"));
      if (auto i = c.opt_int("intersection_fid")) k.intersection_id = sid(*i);
      k.polygon = ring_of(rd, l, r);
      rb_connectors.items.push_back(std::move(k));
      rb_connectors.shapes.push_back(shape_of(rd, l, r));
    }
  }

  // Children, left to right (lane_index, then fid) / in fid order.
  void link_children(Reader& rd) {
    std::vector<const Lane*> by_block;
    for (auto& l : lanes.items) by_block.push_back(&l);
    std::stable_sort(by_block.begin(), by_block.end(), [](const Lane* a, const Lane* b) {
      return a->lane_index < b->lane_index;
    });
    for (auto* l : by_block) {
      auto it = roadblocks.by_id.find(l->roadblock_id);
      if (it == roadblocks.by_id.end())
        rd.fail("layer lanes_polygons fid " + l->id + ": lane_group_fid " + l->roadblock_id +
                " is not in layer lane_groups_polygons");
      roadblocks.items[it->second].lane_ids.push_back(l->id);
    }
    for (auto& k : connectors.items) {
      auto it = rb_connectors.by_id.find(k.roadblock_connector_id);
      if (it == rb_connectors.by_id.end())
        rd.fail("layer lane_connectors fid " + k.id + ": lane_group_connector_fid " + k.roadblock_connector_id +
                " is not in layer lane_group_connectors");
      rb_connectors.items[it->second].lane_connector_ids.push_back(k.id);
    }
  }

  void read(Reader& rd) {
    crs = rd.crs();
    // Boundaries and baseline paths are only looked up by id.
    PathMap boundaries, lane_paths, connector_paths;
    {
      auto l = rd.read("boundaries", {});
      for (auto& r : l.rows) boundaries.emplace(r.fid, line_of(rd, l, r));
    }
    {
      auto l = rd.read("baseline_paths", {"lane_fid", "lane_connector_fid"});
      for (auto& r : l.rows) {
        Cols c{rd, l, r};
        const auto lane = c.opt_int("lane_fid"), conn = c.opt_int("lane_connector_fid");
        if (!lane && !conn) c.fail("lane_fid", "and lane_connector_fid are both NULL");
        auto& dst = lane ? lane_paths : connector_paths;
        if (!dst.emplace(lane ? *lane : *conn, line_of(rd, l, r)).second)
          c.fail(lane ? "lane_fid" : "lane_connector_fid", "names a lane (connector) that has another baseline path");
      }
    }
    read_lanes(rd, boundaries, lane_paths);
    read_lane_connectors(rd, boundaries, connector_paths);
    read_roadblocks(rd);
    read_area(rd, "intersections", intersections);
    read_area(rd, "walkways", walkways);
    read_area(rd, "crosswalks", crosswalks);
    read_area(rd, "carpark_areas", carparks);
    read_area(rd, "stop_polygons", stop_polygons);
    lanes.finish();
    connectors.finish();
    roadblocks.finish();
    rb_connectors.finish();

    link_children(rd);
  }

  Map select(const std::vector<char>* pick_all, double x, double y, double r,
             const std::vector<std::string>& extra) const {
    Map m;
    m.name = location;
    const geos::BBox q{x - r, y - r, x + r, y + r};
    auto sq = geos::polygon({{q.minx, q.miny}, {q.maxx, q.miny}, {q.maxx, q.maxy}, {q.minx, q.maxy}});
    auto prep = geos::prepare(sq.get());
    auto hits = [&](const auto& layer) {
      std::vector<char> on(layer.items.size(), pick_all ? 1 : 0);
      if (!pick_all) {
        std::vector<size_t> idx;
        layer.index.query(q, prep.get(), idx);
        for (size_t i : idx) on[i] = 1;
      }
      return on;
    };
    auto on_lanes = hits(lanes), on_conn = hits(connectors), on_rb = hits(roadblocks), on_rbc = hits(rb_connectors);
    for (auto& id : extra) {
      if (auto it = roadblocks.by_id.find(id); it != roadblocks.by_id.end()) on_rb[it->second] = 1;
      if (auto it = rb_connectors.by_id.find(id); it != rb_connectors.by_id.end()) on_rbc[it->second] = 1;
    }
    for (size_t i = 0; i < lanes.items.size(); ++i)
      if (on_lanes[i]) on_rb[roadblocks.by_id.at(lanes.items[i].roadblock_id)] = 1;
    for (size_t i = 0; i < connectors.items.size(); ++i)
      if (on_conn[i]) on_rbc[rb_connectors.by_id.at(connectors.items[i].roadblock_connector_id)] = 1;
    for (size_t i = 0; i < roadblocks.items.size(); ++i)
      if (on_rb[i])
        for (auto& id : roadblocks.items[i].lane_ids) on_lanes[lanes.by_id.at(id)] = 1;
    for (size_t i = 0; i < rb_connectors.items.size(); ++i)
      if (on_rbc[i])
        for (auto& id : rb_connectors.items[i].lane_connector_ids) on_conn[connectors.by_id.at(id)] = 1;
    auto copy = [](const auto& layer, const std::vector<char>& on, auto& dst) {
      for (size_t i = 0; i < on.size(); ++i)
        if (on[i]) dst.push_back(layer.items[i]);
    };
    copy(lanes, on_lanes, m.lanes);
    copy(connectors, on_conn, m.lane_connectors);
    copy(roadblocks, on_rb, m.roadblocks);
    copy(rb_connectors, on_rbc, m.roadblock_connectors);
    copy(intersections, hits(intersections), m.intersections);
    copy(walkways, hits(walkways), m.walkways);
    copy(crosswalks, hits(crosswalks), m.crosswalks);
    copy(carparks, hits(carparks), m.carparks);
    copy(stop_polygons, hits(stop_polygons), m.stop_polygons);
    return m;
  }
};

NuplanMap::NuplanMap(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
NuplanMap::~NuplanMap() = default;

std::shared_ptr<const NuplanMap> NuplanMap::load(const std::string& gpkg_path, const std::string& location) {
  const auto t0 = std::chrono::steady_clock::now();
  auto impl = std::make_unique<Impl>();
  impl->location = location;
  impl->path = gpkg_path;
  {
    Reader rd(gpkg_path);
    impl->read(rd);
  }
  impl->load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return std::shared_ptr<const NuplanMap>(new NuplanMap(std::move(impl)));
}

const std::string& NuplanMap::location() const { return impl_->location; }
const std::string& NuplanMap::path() const { return impl_->path; }
const std::string& NuplanMap::crs() const { return impl_->crs; }

Map NuplanMap::region(double x, double y, double radius_m, const std::vector<std::string>& extra_roadblock_ids) const {
  if (!(radius_m >= 0) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(radius_m))
    throw Error("nuPlan map region: bad centre/radius (" + std::to_string(x) + ", " + std::to_string(y) + ", " +
                std::to_string(radius_m) + ")");
  return impl_->select(nullptr, x, y, radius_m, extra_roadblock_ids);
}

Map NuplanMap::all() const {
  std::vector<char> every;
  return impl_->select(&every, 0, 0, 0, {});
}

NuplanMap::Stats NuplanMap::stats() const {
  Stats s;
  const Impl& m = *impl_;
  s.lanes = m.lanes.items.size();
  s.lane_connectors = m.connectors.items.size();
  s.roadblocks = m.roadblocks.items.size();
  s.roadblock_connectors = m.rb_connectors.items.size();
  size_t objects = s.lanes + s.lane_connectors + s.roadblocks + s.roadblock_connectors;
  auto shapes = [&](const auto& layer) {
    for (auto& sh : layer.shapes) s.vertices += sh.pts.size();
  };
  for (auto& l : m.lanes.items)
    s.vertices += l.centerline.size() + l.left_boundary.size() + l.right_boundary.size() + l.polygon.size();
  for (auto& l : m.connectors.items)
    s.vertices += l.centerline.size() + l.left_boundary.size() + l.right_boundary.size() + l.polygon.size();
  for (auto& r : m.roadblocks.items) s.vertices += r.polygon.size();
  for (auto& r : m.rb_connectors.items) s.vertices += r.polygon.size();
  for (const auto* a : {&m.intersections, &m.walkways, &m.crosswalks, &m.carparks, &m.stop_polygons}) {
    s.areas += a->items.size();
    objects += a->items.size();
    for (auto& x : a->items) s.vertices += x.polygon.size();
    shapes(*a);
  }
  shapes(m.lanes);
  shapes(m.connectors);
  shapes(m.roadblocks);
  shapes(m.rb_connectors);
  s.approx_bytes = s.vertices * sizeof(Vec2) + objects * 256;
  s.load_s = m.load_s;
  return s;
}

// ---------------------------------------------------------------- maps root + cache
std::string canonical_map_location(const std::string& log_map_location) {
  std::string s = log_map_location;
  if (s.size() > 5 && s.compare(s.size() - 5, 5, ".gpkg") == 0) s.resize(s.size() - 5);
  if (s == "las_vegas") return "us-nv-las-vegas-strip";
  return s;
}

NuplanMaps::NuplanMaps(std::string maps_root, std::string map_version) : root_(std::move(maps_root)) {
  json_path_ = root_ + "/" + map_version + ".json";
  std::ifstream f(json_path_);
  if (!f) throw FileError(json_path_, "cannot open the nuPlan maps version file");
  nlohmann::json j;
  try {
    f >> j;
  } catch (const std::exception& e) {
    throw FileError(json_path_, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw FileError(json_path_, "expected an object of map locations");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const auto& v = it.value();
    if (!v.is_object() || !v.contains("version") || !(v["version"].is_string() || v["version"].is_number()))
      throw FileError(json_path_, "location " + it.key() + ": no \"version\"");
    versions_.emplace_back(it.key(), v["version"].is_string() ? v["version"].get<std::string>() : v["version"].dump());
  }
  std::sort(versions_.begin(), versions_.end());
}

std::vector<std::string> NuplanMaps::locations() const {
  std::vector<std::string> v;
  for (auto& p : versions_) v.push_back(p.first);
  return v;
}

std::string NuplanMaps::version(const std::string& log_map_location) const {
  const std::string loc = canonical_map_location(log_map_location);
  for (auto& p : versions_)
    if (p.first == loc) return p.second;
  std::string known;
  for (auto& p : versions_) known += (known.empty() ? "" : ", ") + p.first;
  throw FileError(json_path_, "no map location '" + loc + "'" +
                                  (loc != log_map_location ? " (from '" + log_map_location + "')" : "") + "; known: " +
                                  known);
}

std::string NuplanMaps::gpkg_path(const std::string& log_map_location) const {
  return root_ + "/" + canonical_map_location(log_map_location) + "/" + version(log_map_location) + "/map.gpkg";
}

std::shared_ptr<const NuplanMap> NuplanMaps::open(const std::string& log_map_location) const {
  const std::string loc = canonical_map_location(log_map_location);
  const std::string path = gpkg_path(log_map_location);
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw FileError(path, "nuPlan map not found (location " + loc + ")");
  const std::string key = path + "|" + loc + "|" + std::to_string(st.st_size) + "|" + std::to_string(st.st_mtim.tv_sec) +
                          "." + std::to_string(st.st_mtim.tv_nsec);

  using Future = std::shared_future<std::shared_ptr<const NuplanMap>>;
  static std::mutex mu;
  static std::map<std::string, Future> cache;
  std::promise<std::shared_ptr<const NuplanMap>> promise;
  Future fut;
  bool mine = false;
  {
    std::lock_guard<std::mutex> lock(mu);
    auto it = cache.find(key);
    if (it != cache.end()) {
      fut = it->second;
    } else {
      fut = promise.get_future().share();
      cache.emplace(key, fut);
      mine = true;
    }
  }
  if (mine) {
    try {
      promise.set_value(NuplanMap::load(path, loc));
    } catch (...) {
      {
        std::lock_guard<std::mutex> lock(mu);
        cache.erase(key);
      }
      promise.set_exception(std::current_exception());
    }
  }
  return fut.get();
}

}  // namespace prix::scene
