"""Seeds for fuzz_gpkg_geometry (fuzz/corpus/gpkg_geometry/): GeoPackage geometry blobs.

Each is a "GP" header (version 0, flags: byte order, envelope kind 0-4, empty bit; srs_id; the
envelope) followed by WKB, written by hand the way GDAL / nuPlan's maps write them and covering
what the decoder in src/scene/nuplan_map.cpp reads: linestrings, polygons with holes,
multilinestrings, multipolygons, ISO Z / M / ZM (type + 1000 / 2000 / 3000), EWKB flags (Z, M,
SRID), both byte orders (also mixed inside one multi-geometry), the empty flag, and a point (not
used by nuPlan maps: the decoder refuses it). Plain python3 (no NumPy needed):
  python3 fuzz/gpkg_geometry_seeds.py
"""
import os
import struct

out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus", "gpkg_geometry")
os.makedirs(out, exist_ok=True)

X0, Y0 = 331000.0, 4691000.0  # UTM-like coordinates, as in the nuPlan map fixture


def e(le):
    return "<" if le else ">"


def coords(pts, dim, le):
    b = struct.pack(e(le) + "I", len(pts))
    for i, (x, y) in enumerate(pts):
        extra = [10.0 + i, 0.5 * i][: dim - 2]
        b += struct.pack(e(le) + "d" * dim, x, y, *extra)
    return b


def type_code(base, dims, ewkb, srid):
    """dims: '', 'Z', 'M', 'ZM'. ISO adds 1000/2000/3000; EWKB sets high bits."""
    if not ewkb:
        return base + {"": 0, "Z": 1000, "M": 2000, "ZM": 3000}[dims], b""
    t = base
    if "Z" in dims:
        t |= 0x80000000
    if "M" in dims:
        t |= 0x40000000
    if srid is not None:
        t |= 0x20000000
    return t, (b"" if srid is None else b"SRID")  # placeholder, packed below


def head(base, dims, le, ewkb=False, srid=None):
    t, s = type_code(base, dims, ewkb, srid)
    b = struct.pack(e(le) + "BI", 1 if le else 0, t)
    if s:
        b += struct.pack(e(le) + "I", srid)
    return b


def ndim(dims):
    return 2 + len(dims)


def linestring(pts, dims="", le=True, **kw):
    return head(2, dims, le, **kw) + coords(pts, ndim(dims), le)


def polygon(rings, dims="", le=True, **kw):
    b = head(3, dims, le, **kw) + struct.pack(e(le) + "I", len(rings))
    for r in rings:
        b += coords(r, ndim(dims), le)
    return b


def multi(base, parts, dims="", le=True, **kw):
    return head(base, dims, le, **kw) + struct.pack(e(le) + "I", len(parts)) + b"".join(parts)


def point(x, y, le=True):
    return struct.pack(e(le) + "BIdd", 1 if le else 0, 1, x, y)


def gpkg(wkb, pts, env=1, le=True, empty=False, srs_id=32619):
    flags = (1 if le else 0) | (env << 1) | (0x10 if empty else 0)
    b = b"GP" + bytes([0, flags]) + struct.pack(e(le) + "i", srs_id)
    xs = [p[0] for p in pts] or [0.0]
    ys = [p[1] for p in pts] or [0.0]
    env_vals = {0: [], 1: [min(xs), max(xs), min(ys), max(ys)]}
    env_vals[2] = env_vals[1] + [10.0, 20.0]  # xyz
    env_vals[3] = env_vals[1] + [0.0, 5.0]  # xym
    env_vals[4] = env_vals[1] + [10.0, 20.0, 0.0, 5.0]  # xyzm
    return b + struct.pack(e(le) + "d" * len(env_vals[env]), *env_vals[env]) + wkb


def sq(cx, cy, h):
    return [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h), (cx - h, cy - h)]


line = [(X0 + 3.0 * i, Y0 - 1.75 + 0.1 * i * i) for i in range(8)]
outer, hole, hole2 = sq(X0 + 50, Y0, 20), sq(X0 + 45, Y0, 3), sq(X0 + 58, Y0 + 5, 2)
lonlat = [(-71.0 + 1e-4 * i, 42.3 + 5e-5 * i) for i in range(5)]  # an EPSG:4326 layer's blob

seeds = {
    "line_le_env0.gpkg": gpkg(linestring(line), line, env=0),
    "line_be_env1.gpkg": gpkg(linestring(line, le=False), line, env=1, le=False),
    "line_lonlat_4326.gpkg": gpkg(linestring(lonlat), lonlat, srs_id=4326),
    "line_z_iso.gpkg": gpkg(linestring(line, "Z"), line, env=2),
    "line_m_iso_be.gpkg": gpkg(linestring(line, "M", le=False), line, env=3, le=False),
    "line_zm_ewkb_srid.gpkg": gpkg(linestring(line, "ZM", ewkb=True, srid=32619), line, env=4),
    "polygon_holes_le.gpkg": gpkg(polygon([outer, hole, hole2]), outer),
    "polygon_holes_be_z.gpkg": gpkg(polygon([outer, hole], "Z", le=False), outer, env=2, le=False),
    "polygon_ewkb_z_srid_be.gpkg": gpkg(polygon([outer, hole], "Z", le=False, ewkb=True, srid=32619), outer, env=1),
    "polygon_ewkb_m.gpkg": gpkg(polygon([outer], "M", ewkb=True), outer, env=3),
    "polygon_zm_iso.gpkg": gpkg(polygon([outer, hole], "ZM"), outer, env=4),
    "multipolygon_le.gpkg": gpkg(multi(6, [polygon([outer, hole]), polygon([sq(X0 + 120, Y0, 5)])]), outer),
    "multipolygon_mixed_order.gpkg": gpkg(
        multi(6, [polygon([outer, hole], le=False), polygon([sq(X0 + 120, Y0, 5)])]), outer, env=0),
    "multipolygon_z_iso_be.gpkg": gpkg(
        multi(6, [polygon([outer], "Z", le=False), polygon([hole2], "Z", le=False)], "Z", le=False), outer, le=False),
    "multiline_zm_ewkb.gpkg": gpkg(
        multi(5, [linestring(line, "ZM", ewkb=True), linestring(line[:3], "ZM", ewkb=True)], "ZM", ewkb=True), line, env=4),
    "multiline_m_iso.gpkg": gpkg(multi(5, [linestring(line, "M"), linestring(line[2:], "M")], "M"), line, env=3),
    "empty_flag.gpkg": gpkg(b"", [], env=0, empty=True),
    "empty_polygon.gpkg": gpkg(polygon([]), [], env=0),
    "point_le.gpkg": gpkg(point(X0, Y0), [(X0, Y0)]),
    "point_be.gpkg": gpkg(point(X0, Y0, le=False), [(X0, Y0)], le=False),
}
for name, data in seeds.items():
    with open(os.path.join(out, name), "wb") as f:
        f.write(data)
    print(name, len(data))
