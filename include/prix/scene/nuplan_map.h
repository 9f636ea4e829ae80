// nuPlan GeoPackage maps (`<maps_root>/<location>/<version>/map.gpkg` + `nuplan-maps-v1.0.json`)
// read through SQLite into scene::Map, in each city's UTM frame, without Python. Torch-free.
//
// Verified in motional/nuplan-devkit (nuplan/database/maps_db/gpkg_mapsdb.py,
// nuplan/common/maps/nuplan_map/{nuplan_map,lane,lane_connector,roadblock,roadblock_connector,
// polygon_map_object,polyline_map_object,utils}.py):
// * Files: `<root>/<map_version>.json` (map_version "nuplan-maps-v1.0") maps location ->
//   {"version": "9.12.1817", "layers": {raster layer -> {"transform_matrix", "shape"}}}; the
//   vector map is `<root>/<location>/<json version>/map.gpkg`. A ".gpkg" suffix on the location
//   is stripped. The `las_vegas` that logs carry means `us-nv-las-vegas-strip` (NAVSIM's rule,
//   not nuPlan's; nuPlan logs carry the full name as map_version).
// * CRS: each layer is read with its own CRS and reprojected with `to_crs(projection_system)`,
//   where projection_system is the `value` of the `meta` layer's row with key
//   "projectedCoordSystem". geopandas' to_crs is always_xy (x = longitude), as GeoPackage stores.
// * Ids: the layer's fid (GPKG integer primary key) as a decimal string; foreign keys are
//   compared as integers (`astype(int)`), then used as strings.
// * lanes_polygons: polygon; lane_group_fid (-> roadblock), lane_index (0 = left, "lanes are
//   numbered left to right with smaller indices on the left"), left_boundary_fid /
//   right_boundary_fid (-> boundaries.fid), speed_limit_mps (NULL/NaN -> None). nuPlan also
//   tests membership against a `lane_fid` column; it is not read here.
// * lane_connectors: exit_lane_fid = the lane it leaves (incoming edge), entry_lane_fid = the lane
//   it enters (outgoing edge), lane_group_connector_fid (-> roadblock connector),
//   speed_limit_mps; its polygon and boundary fids come from
//   gen_lane_connectors_scaled_width_polygons (lane_connector_fid, left/right_boundary_fid), while
//   the proximity query tests the lane_connectors layer's own geometry.
// * lane_groups_polygons = roadblocks; interior lanes = lanes with that lane_group_fid in table
//   order (prix orders them by lane_index, then fid: scene.h's "left to right").
// * lane_group_connectors: from_lane_group_fid, to_lane_group_fid, intersection_fid; interior =
//   lane connectors with that lane_group_connector_fid (table order = fid order here).
// * baseline_paths: linestrings keyed by lane_fid or lane_connector_fid (exactly one row each).
// * intersections, walkways, crosswalks, carpark_areas, stop_polygons: polygons by fid.
// * get_proximal_map_objects(point, radius) tests each layer's geometry with shapely
//   `intersects` against the SQUARE box(x - r, y - r, x + r, y + r), not a circle; region()
//   does the same (touching counts), so NAVSIM's 100 m metric cache and the 32 m BEV query
//   select what nuPlan selects.
// Not verified (no real map here; only the fixture, tests/fixtures/navsim/nuplan_map_fixture.py):
// which CRS the released files store, whether their geometries carry Z, and the geometry type
// of the lane_connectors layer. The reader handles either CRS, 2-D/Z/M/ZM ISO and EWKB, single
// and multi geometries.
#pragma once
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "prix/scene/scene.h"

namespace prix::scene {

// "las_vegas" -> "us-nv-las-vegas-strip", a trailing ".gpkg" stripped; other names unchanged.
std::string canonical_map_location(const std::string& log_map_location);

// One city's vector map, read whole into memory at load (then immutable, so region() may be
// called from any number of threads) with an R-tree (GEOS STRtree) per layer.
class NuplanMap {
 public:
  // Reads every layer prix needs. Throws prix::FileError naming the file (and layer, fid and
  // column where one is at fault) for a missing/corrupt file, a missing layer or column, a
  // geometry that is not what the layer needs, a CRS PROJ cannot use, or a dangling reference.
  // Uncached: use NuplanMaps::open for the per-process cache.
  static std::shared_ptr<const NuplanMap> load(const std::string& gpkg_path, const std::string& location);
  ~NuplanMap();
  NuplanMap(const NuplanMap&) = delete;
  NuplanMap& operator=(const NuplanMap&) = delete;

  const std::string& location() const;
  const std::string& path() const;
  const std::string& crs() const;  // the meta layer's projectedCoordSystem, e.g. "EPSG:32619"

  // The map around (x, y) (map frame, metres): every lane, lane connector, roadblock, roadblock
  // connector, intersection, walkway, crosswalk, car park and stop polygon whose layer geometry
  // intersects the square [x - r, x + r] x [y - r, y + r] (nuPlan's proximity query, see above),
  // plus the roadblocks / roadblock connectors named in extra_roadblock_ids at any distance (the
  // route; ids the map lacks are skipped). Closed under parent and children: each selected lane
  // (connector) brings its roadblock (connector), and each selected roadblock (connector) brings
  // all its lanes (connectors), as nuPlan's interior_edges / parent look them up at any
  // distance. Each vector is in fid order. Polygons are closed counter-clockwise rings, the
  // largest part of a multi-polygon, holes dropped; the largest part of a multi-line. Lane
  // boundaries are the boundary lines as stored. Map::name = location(); markings stay empty.
  Map region(double x, double y, double radius_m, const std::vector<std::string>& extra_roadblock_ids = {}) const;
  // Everything (for tools and tests).
  Map all() const;

  struct Stats {
    size_t lanes = 0, lane_connectors = 0, roadblocks = 0, roadblock_connectors = 0, areas = 0;
    size_t vertices = 0;       // every stored vertex (lines, rings, index shapes)
    size_t approx_bytes = 0;   // vertices + per-object overhead, a lower bound of the heap held
    double load_s = 0;         // wall time of load()
  };
  Stats stats() const;

  struct Impl;

 private:
  explicit NuplanMap(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// A nuPlan maps root: reads `<root>/<map_version>.json` at construction (FileError if it is
// missing or malformed) and opens maps through one per-process cache shared by every
// NuplanMaps (keyed by the .gpkg's path, size and modification time; concurrent opens of one
// city load it once, a failed load is not cached).
class NuplanMaps {
 public:
  explicit NuplanMaps(std::string maps_root, std::string map_version = "nuplan-maps-v1.0");

  const std::string& root() const { return root_; }
  const std::string& json_path() const { return json_path_; }
  // Locations in the JSON, sorted.
  std::vector<std::string> locations() const;
  // The JSON's version for a (log) location; FileError naming the JSON if it has none.
  std::string version(const std::string& log_map_location) const;
  // <root>/<location>/<version>/map.gpkg for a (log) location.
  std::string gpkg_path(const std::string& log_map_location) const;
  // The cached map of a (log) location, e.g. "us-ma-boston" or "las_vegas".
  std::shared_ptr<const NuplanMap> open(const std::string& log_map_location) const;

 private:
  std::string root_, json_path_;
  std::vector<std::pair<std::string, std::string>> versions_;  // location -> version
};

}  // namespace prix::scene
