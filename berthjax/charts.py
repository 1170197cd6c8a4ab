"""Harbour maps from real charts (read by :mod:`berthjax.chart_sources`): OpenStreetMap data (``.osm`` XML, ``.osm.pbf``) or GeoJSON, in
WGS84, projected, assembled and rasterised into the map contract of :mod:`berthjax.maps`.

Features read (OSM tags):

* ``natural=coastline`` ways — the land/water boundary, **land on the left** of the way's
  direction (the OSM convention).  Ways are joined end to end into chains; closed chains are
  islands; open chains are clipped to the bounding box and closed *along the box's edge*,
  counter-clockwise from where a chain leaves the box to where the next one enters it (land stays
  on the left), never by a straight chord across land or water.  A chain that ends inside the box
  (an extract that cut the way short) is extended to the nearest point of the box's edge first.
* ``man_made=pier|breakwater|groyne|quay`` and ``waterway=dam`` — structures: closed ways are
  filled, open ones drawn as lines ``width`` m wide (their ``width`` tag, else 8 m).
* ``natural=water``, ``waterway=dock|riverbank`` areas — water, carved out of the land (inland
  water the ship cannot reach stays unreachable: the planner starts at sea).

GeoJSON (a FeatureCollection in WGS84 lon/lat): ``Polygon``/``MultiPolygon`` features are land,
or water with ``"kind": "water"`` in their properties; ``LineString``/``MultiLineString`` features
are structures ``width_m`` wide (default 8 m) — or, with ``"kind": "coastline"``, coastline (land on
the left) assembled as above.

Projection: a local equirectangular (plate carrée) tangent frame at the box's centre (φ0, λ0) on
the WGS84 ellipsoid, north = M(φ0)(φ − φ0), east = N(φ0) cos φ0 (λ − λ0), with M and N the
meridional and prime-vertical radii of curvature.  Its error against the exact local geometry is
of second order in the distance from the centre: the east scale drifts as cos φ / cos φ0, so a
point (Δn, Δe) from the centre is misplaced by ≈ |Δe|·|Δn|·tan φ0 / M plus O(d²/R) in north; the
importer reports this bound for the box (1.1 m at the corners of the shipped 5.6 × 3.7 km Kiel map at
54.4° N, a fifth of its 5 m pixel).

Rasterisation: OpenCV ``fillPoly``/``polylines`` with 1/16-pixel fixed-point vertices, water black
(0) and land white (255), written with the map TOML beside it (``berthjax map import``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

import numpy as np

from .chart_sources import Chart, ChartError, read_chart

__all__ = ["ChartError", "Chart", "read_chart", "LocalProjection", "read_chart", "assemble_land", "rasterise", "import_chart",
           "ImportedMap"]

WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
MAX_BOX_M = 50_000.0
MAX_PIXELS = 25_000_000


class LocalProjection:
    """The local equirectangular frame at (lat0, lon0) (deg): see the module docstring."""

    def __init__(self, lat0: float, lon0: float):
        self.lat0, self.lon0 = lat0, lon0
        phi = math.radians(lat0)
        e2 = WGS84_F * (2.0 - WGS84_F)
        w = math.sqrt(1.0 - e2 * math.sin(phi) ** 2)
        self.N = WGS84_A / w
        self.M = WGS84_A * (1.0 - e2) / w**3
        self.kx = self.N * math.cos(phi) * math.pi / 180.0  # m per degree of longitude
        self.ky = self.M * math.pi / 180.0  # m per degree of latitude

    def forward(self, lon, lat):
        """(north, east) in m of WGS84 (lon, lat) in degrees (arrays welcome)."""
        return (np.asarray(lat, float) - self.lat0) * self.ky, (np.asarray(lon, float) - self.lon0) * self.kx

    def error_bound(self, half_north: float, half_east: float) -> float:
        """The second-order misplacement (m) at the corners of a box of these half-extents (m)."""
        return abs(half_east * half_north * math.tan(math.radians(self.lat0)) / self.M)


# ------------------------------------------------------------------------------------------- coastline
def _chains(ways) -> list[list[tuple]]:
    """Join coastline ways that share end nodes into chains (direction kept)."""
    ways = [list(w) for w in ways if len(w) >= 2]
    if any(w[0][0] is None for w in ways):  # GeoJSON: join by identical end coordinates
        ways = [[((round(p[1], 9), round(p[2], 9)), p[1], p[2]) for p in w] for w in ways]
    by_start = {}
    for i, w in enumerate(ways):
        by_start.setdefault(w[0][0], []).append(i)
    used, chains = set(), []
    ends = {w[-1][0] for w in ways}
    order = sorted(range(len(ways)), key=lambda i: ways[i][0][0] in ends)  # chain heads first
    for i in order:
        if i in used:
            continue
        used.add(i)
        chain = list(ways[i])
        while chain[-1][0] != chain[0][0]:
            nxt = [j for j in by_start.get(chain[-1][0], []) if j not in used]
            if not nxt:
                break
            used.add(nxt[0])
            chain += ways[nxt[0]][1:]
        chains.append(chain)
    return chains


def _clip_polyline(pts: np.ndarray, box) -> list[np.ndarray]:
    """Pieces of a polyline inside the box (xmin, ymin, xmax, ymax), cut exactly at its edges."""
    xmin, ymin, xmax, ymax = box
    pieces, cur = [], []
    for a, b in zip(pts[:-1], pts[1:]):
        d = b - a
        t0, t1 = 0.0, 1.0
        ok = True
        for p, q in ((-d[0], a[0] - xmin), (d[0], xmax - a[0]), (-d[1], a[1] - ymin), (d[1], ymax - a[1])):
            if p == 0:
                if q < 0:
                    ok = False
                    break
            else:
                r = q / p
                if p < 0:
                    t0 = max(t0, r)
                else:
                    t1 = min(t1, r)
        if not ok or t0 > t1:
            if cur:
                pieces.append(np.array(cur))
                cur = []
            continue
        pa, pb = a + t0 * d, a + t1 * d
        if not cur:
            cur = [pa]
        elif t0 > 0:  # re-entered
            pieces.append(np.array(cur))
            cur = [pa]
        cur.append(pb)
        if t1 < 1.0:  # leaves the box here
            pieces.append(np.array(cur))
            cur = []
    if cur:
        pieces.append(np.array(cur))
    return [p for p in pieces if len(p) >= 2]


def _perimeter_s(p, box) -> float:
    """Position (m) of a boundary point along the box's edge, counter-clockwise from (xmin, ymin)."""
    xmin, ymin, xmax, ymax = box
    W, H = xmax - xmin, ymax - ymin
    x, y = p
    d = [abs(y - ymin), abs(x - xmax), abs(y - ymax), abs(x - xmin)]
    k = int(np.argmin(d))
    return [x - xmin, W + (y - ymin), W + H + (xmax - x), 2 * W + H + (ymax - y)][k]


def _perimeter_point(s, box):
    xmin, ymin, xmax, ymax = box
    W, H = xmax - xmin, ymax - ymin
    s = s % (2 * (W + H))
    if s < W:
        return np.array([xmin + s, ymin])
    if s < W + H:
        return np.array([xmax, ymin + s - W])
    if s < 2 * W + H:
        return np.array([xmax - (s - W - H), ymax])
    return np.array([xmin, ymax - (s - 2 * W - H)])


def _snap_to_edge(p, box):
    xmin, ymin, xmax, ymax = box
    d = [p[1] - ymin, xmax - p[0], ymax - p[1], p[0] - xmin]
    k = int(np.argmin(d))
    return np.array([[p[0], ymin], [xmax, p[1]], [p[0], ymax], [xmin, p[1]]][k], float)


def assemble_land(chart: Chart, proj: LocalProjection, box) -> tuple[list, list, dict]:
    """Land polygons (arrays of (east, north) m, counter-clockwise) from the coastline, clipped to the
    box (east_min, north_min, east_max, north_max), and the chart's other land polygons; returns
    (land, water, report)."""
    xmin, ymin, xmax, ymax = box
    P = 2 * ((xmax - xmin) + (ymax - ymin))
    tol = 1e-6 * P
    islands, pieces, extended = [], [], 0
    for chain in _chains(chart.coastline):
        lon = np.array([c[1] for c in chain])
        lat = np.array([c[2] for c in chain])
        n, e = proj.forward(lon, lat)
        pts = np.column_stack([e, n])
        if chain[0][0] == chain[-1][0] and len(chain) >= 4:
            islands.append(pts)
            continue
        for piece in _clip_polyline(pts, box):
            for end in (0, -1):
                q = piece[end]
                on_edge = min(q[0] - xmin, xmax - q[0], q[1] - ymin, ymax - q[1]) <= tol
                if not on_edge:
                    snap = _snap_to_edge(q, box)
                    piece = np.vstack([snap, piece]) if end == 0 else np.vstack([piece, snap])
                    extended += 1
            pieces.append(piece)
    land = []
    # close the open pieces along the box's edge, counter-clockwise, exit → next entry
    entries = [_perimeter_s(p[0], box) for p in pieces]
    left = set(range(len(pieces)))
    while left:
        first = min(left)
        ring, i = [], first
        while True:
            left.discard(i)
            ring.append(pieces[i])
            s_exit = _perimeter_s(pieces[i][-1], box)
            # the next entry counter-clockwise from this exit (the first piece's own entry closes the ring)
            cands = [j for j in list(left) + [first]]
            dist = [((entries[j] - s_exit) % P) for j in cands]
            j = cands[int(np.argmin(dist))]
            s_to = entries[j]
            corners = []
            for c in (0.0, xmax - xmin, (xmax - xmin) + (ymax - ymin), 2 * (xmax - xmin) + (ymax - ymin)):
                if 0 < (c - s_exit) % P < (s_to - s_exit) % P:
                    corners.append(((c - s_exit) % P, _perimeter_point(c, box)))
            for _, cp in sorted(corners, key=lambda z: z[0]):
                ring.append(cp[None, :])
            if j == first:
                break
            i = j
        land.append(np.vstack(ring))
    land += islands
    for arr in chart.land:
        n, e = proj.forward(arr[:, 0], arr[:, 1])
        land.append(np.column_stack([e, n]))
    water = []
    for arr in chart.water:
        n, e = proj.forward(arr[:, 0], arr[:, 1])
        water.append(np.column_stack([e, n]))
    report = {"coastline_ways": len(chart.coastline), "coastline_pieces_in_box": len(pieces), "islands": len(islands),
              "chain_ends_extended_to_the_box_edge": extended, "land_polygons": len(land), "water_polygons": len(water),
              "structure_areas": len(chart.structure_areas), "structure_lines": len(chart.structure_lines)}
    return land, water, report


def rasterise(chart: Chart, land, water, proj: LocalProjection, box, resolution: float) -> np.ndarray:
    """The map image (uint8, water 0, land 255; row 0 at the box's north edge)."""
    import cv2

    xmin, ymin, xmax, ymax = box
    W = int(math.ceil((xmax - xmin) / resolution))
    H = int(math.ceil((ymax - ymin) / resolution))
    img = np.zeros((H, W), np.uint8)
    shift = 4
    scale = (1 << shift) / resolution

    def px(pts):
        c = (pts[:, 0] - xmin) * scale
        r = (H * resolution - (pts[:, 1] - ymin)) * scale
        return np.round(np.column_stack([c, r]) - 0.5 * (1 << shift)).astype(np.int32)

    if land:
        cv2.fillPoly(img, [px(p) for p in land], 255, lineType=cv2.LINE_8, shift=shift)
    if water:
        cv2.fillPoly(img, [px(p) for p in water], 0, lineType=cv2.LINE_8, shift=shift)
    for arr in chart.structure_areas:
        n, e = proj.forward(arr[:, 0], arr[:, 1])
        cv2.fillPoly(img, [px(np.column_stack([e, n]))], 255, lineType=cv2.LINE_8, shift=shift)
    for arr, width in chart.structure_lines:
        n, e = proj.forward(arr[:, 0], arr[:, 1])
        cv2.polylines(img, [px(np.column_stack([e, n]))], False, 255, thickness=max(1, int(round(width / resolution))),
                      lineType=cv2.LINE_8, shift=shift)
    return img


@dataclass
class ImportedMap:
    """The imported map: ``image`` (water 0), ``toml`` text, the berth and start poses (m, deg),
    and the import ``report`` (counts, projection, error bound)."""

    image: np.ndarray
    toml: str
    report: dict
    berth: dict | None
    start: dict | None


def _nearest_edge(land, structures, point):
    """The boundary segment (of land polygons and structure lines) nearest to point (east, north)."""
    best = (math.inf, None, None)
    for poly in land + structures:
        a, b = poly[:-1], poly[1:]
        d = b - a
        L2 = np.maximum(np.sum(d * d, axis=1), 1e-12)
        t = np.clip(np.sum((point - a) * d, axis=1) / L2, 0.0, 1.0)
        q = a + t[:, None] * d
        dist = np.hypot(*(q - point).T)
        k = int(np.argmin(dist))
        if dist[k] < best[0]:
            best = (float(dist[k]), q[k], d[k] / math.sqrt(L2[k]))
    return best


def import_chart(path: str, bbox, resolution: float, *, name: str | None = None, image_name: str = "harbour.png",
                 quay=None, berth_offset_m: float = 24.0, berth_heading_deg: float | None = None, start=None,
                 planner: dict | None = None, attribution: str | None = None) -> ImportedMap:
    """Read ``path``, project to the local frame of ``bbox`` = (min_lon, min_lat, max_lon, max_lat),
    assemble, rasterise at ``resolution`` m/px, and place the berth on the quay edge nearest to
    ``quay`` = (lat, lon): ``berth_offset_m`` (the ship's half beam plus a gap) off the edge on
    its water side, heading along the edge (the direction nearest ``berth_heading_deg`` if given).
    ``start`` = (lat, lon, heading_deg[, speed]).  The map's origin is the box's south-west corner."""
    min_lon, min_lat, max_lon, max_lat = (float(v) for v in bbox)
    if not (all(math.isfinite(v) for v in bbox) and -180 <= min_lon < max_lon <= 180 and -85 <= min_lat < max_lat <= 85):
        raise ChartError(f"--bbox {bbox}: give min_lon,min_lat,max_lon,max_lat in degrees, min < max")
    if not (math.isfinite(resolution) and 0.5 <= resolution <= 100.0):
        raise ChartError(f"--resolution {resolution} m is outside [0.5, 100]")
    lat0, lon0 = 0.5 * (min_lat + max_lat), 0.5 * (min_lon + max_lon)
    proj = LocalProjection(lat0, lon0)
    (n0, e0), (n1, e1) = proj.forward(min_lon, min_lat), proj.forward(max_lon, max_lat)
    n0, e0, n1, e1 = float(n0), float(e0), float(n1), float(e1)
    if max(n1 - n0, e1 - e0) > MAX_BOX_M:
        raise ChartError(f"--bbox spans {max(n1 - n0, e1 - e0) / 1000:.1f} km; at most {MAX_BOX_M / 1000:.0f} km")
    if (n1 - n0) * (e1 - e0) / resolution**2 > MAX_PIXELS:
        raise ChartError(f"--resolution {resolution} m gives {(n1 - n0) * (e1 - e0) / resolution ** 2:,.0f} pixels; "
                         f"at most {MAX_PIXELS:,} (a coarser resolution or a smaller box)")
    chart = read_chart(path)
    if not (chart.coastline or chart.land or chart.structure_areas or chart.structure_lines):
        raise ChartError(f"{path}: no coastline, land or structures found")
    box = (e0, n0, e1, n1)
    land, water, report = assemble_land(chart, proj, box)
    img = rasterise(chart, land, water, proj, box, resolution)
    H, W = img.shape
    water_frac = float(np.mean(img == 0))
    if water_frac == 0.0:
        raise ChartError(f"{path}: no water inside the box")

    def local(lat, lon):
        n, e = proj.forward(lon, lat)
        return float(n) - n0, float(e) - e0

    def is_water(n, e):
        r, c = int(H - 1 - math.floor(n / resolution)), int(math.floor(e / resolution))
        return 0 <= r < H and 0 <= c < W and img[r, c] == 0

    berth = None
    if quay is not None:
        qn, qe = local(quay[0], quay[1])
        lines = []
        for arr, _ in chart.structure_lines:
            n, e = proj.forward(arr[:, 0], arr[:, 1])
            lines.append(np.column_stack([e - e0, n - n0]))
        land_local = [p - np.array([e0, n0]) for p in land]
        dist, q, t = _nearest_edge(land_local, lines, np.array([qe, qn]))
        if q is None or dist > 500.0:
            raise ChartError(f"--quay {quay[0]},{quay[1]}: no quay edge within 500 m")
        normal = np.array([t[1], -t[0]])  # right of the edge direction (water, for a coastline)
        cands = []
        for sgn in (1.0, -1.0):
            p = q + sgn * berth_offset_m * normal
            probe = q + sgn * (berth_offset_m + 30.0) * normal
            cands.append((is_water(p[1], p[0]) and is_water(probe[1], probe[0]), sgn, p))
        ok = [c for c in cands if c[0]]
        if not ok:
            raise ChartError(f"--quay {quay[0]},{quay[1]}: neither side of the nearest edge is open water")
        _, _, p = ok[0]
        hdg = math.degrees(math.atan2(t[0], t[1])) % 360.0  # (east, north) direction → compass
        if berth_heading_deg is not None and abs((hdg - berth_heading_deg + 180) % 360 - 180) > 90:
            hdg = (hdg + 180.0) % 360.0
        berth = {"north": round(float(p[1]), 2), "east": round(float(p[0]), 2), "heading_deg": round(hdg, 2)}
    start_pose = None
    if start is not None:
        sn, se = local(start[0], start[1])
        if not is_water(sn, se):
            raise ChartError(f"--start {start[0]},{start[1]}: on land (or outside the box)")
        start_pose = {"north": round(sn, 2), "east": round(se, 2), "heading_deg": float(start[2]) % 360.0,
                      "speed": float(start[3]) if len(start) > 3 else 4.0}
    err = proj.error_bound(0.5 * (n1 - n0), 0.5 * (e1 - e0))
    report.update(source=chart.source, projection=f"local equirectangular at {lat0:.6f} N, {lon0:.6f} E (WGS84)",
                  size_m=[round(n1 - n0, 1), round(e1 - e0, 1)], pixels=[H, W], water_fraction=round(water_frac, 4),
                  projection_error_bound_m=round(err, 3))
    if attribution is not None and ("\n" in attribution or len(attribution) > 300):
        raise ChartError("--attribution must be one line of at most 300 characters")
    lines = [f"# imported by berthjax map import from {chart.source}",
             f"# data: {attribution or 'see the source data licence and attribution'}",
             f"# bbox = [{min_lon}, {min_lat}, {max_lon}, {max_lat}]  (lon/lat, WGS84)",
             f"# {report['projection']}; second-order error at the corners <= {err:.2f} m",
             f'name = {json.dumps(name or os.path.splitext(chart.source)[0])}', f'image = {json.dumps(image_name)}',
             f"resolution = {float(resolution)!r}", 'water = "black"', "origin = [0.0, 0.0]"]
    for table, pose in (("start", start_pose), ("berth", berth)):
        if pose is not None:
            lines += ["", f"[{table}]"] + [f"{k} = {float(v)!r}" for k, v in pose.items()]
    if planner:
        lines += ["", "[planner]"] + [f"{k} = {float(v)!r}" for k, v in planner.items()]
    return ImportedMap(image=img, toml="\n".join(lines) + "\n", report=report, berth=berth, start=start_pose)
