"""Reading charts: OpenStreetMap ``.osm`` XML (stdlib ``iterparse``), ``.osm.pbf`` (optional
pyosmium) and GeoJSON (WGS84) into a :class:`Chart` of coastline ways, land/water polygons and
structures — which OSM tags count as which is documented in :mod:`berthjax.charts`."""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ChartError", "Chart", "read_chart", "read_osm_xml", "read_osm_pbf", "read_geojson", "STRUCTURES", "DEFAULT_WIDTH_M"]

STRUCTURES = ("pier", "breakwater", "groyne", "quay")
DEFAULT_WIDTH_M = 8.0


class ChartError(ValueError):
    """A chart that cannot be imported (one line: the file, what is wrong)."""


@dataclass
class Chart:
    """Chart features in WGS84: ``coastline`` a list of ways, each a list of (node id, lon, lat)
    (ids join ways into chains; None for GeoJSON); ``land`` and ``water`` polygons and ``structures``
    ((lon, lat) arrays, width in m for the lines); ``source`` a label."""

    coastline: list = field(default_factory=list)
    land: list = field(default_factory=list)
    water: list = field(default_factory=list)
    structure_areas: list = field(default_factory=list)
    structure_lines: list = field(default_factory=list)  # (points, width_m)
    source: str = "chart"


def _osm_classify(tags: dict):
    if tags.get("natural") == "coastline":
        return "coastline"
    if tags.get("man_made") in STRUCTURES or tags.get("waterway") == "dam":
        return "structure"
    if tags.get("natural") == "water" or tags.get("waterway") in ("dock", "riverbank") or tags.get("water") == "dock":
        return "water"
    return None


def _width(tags: dict) -> float:
    try:
        w = float(str(tags.get("width", "")).split()[0])
        return w if 0.5 <= w <= 200.0 else DEFAULT_WIDTH_M
    except (ValueError, IndexError):
        return DEFAULT_WIDTH_M


def _ways_to_chart(nodes: dict, ways, source: str) -> Chart:
    ch = Chart(source=source)
    for wid, refs, tags in ways:
        kind = _osm_classify(tags)
        if kind is None:
            continue
        pts = [(r, *nodes[r]) for r in refs if r in nodes]  # nodes outside an extract are missing
        if len(pts) < 2:
            continue
        closed = refs[0] == refs[-1] and len(pts) == len(refs)
        arr = np.array([(p[1], p[2]) for p in pts])
        if kind == "coastline":
            ch.coastline.append(pts)
        elif kind == "structure":
            (ch.structure_areas.append(arr) if closed and len(pts) >= 4 else ch.structure_lines.append((arr, _width(tags))))
        elif closed and len(pts) >= 4:
            ch.water.append(arr)
    return ch


def read_osm_xml(path: str) -> Chart:
    """Nodes and tagged ways of an OSM XML file (streamed with ``iterparse``)."""
    nodes, ways = {}, []
    try:
        for _, el in ET.iterparse(path, events=("end",)):
            if el.tag == "node":
                nodes[int(el.get("id"))] = (float(el.get("lon")), float(el.get("lat")))
                el.clear()
            elif el.tag == "way":
                refs = [int(nd.get("ref")) for nd in el.iter("nd")]
                tags = {t.get("k"): t.get("v") for t in el.iter("tag")}
                if _osm_classify(tags):
                    ways.append((int(el.get("id")), refs, tags))
                el.clear()
    except ET.ParseError as e:
        raise ChartError(f"{path}: not valid OSM XML ({e})") from None
    except (TypeError, ValueError) as e:
        raise ChartError(f"{path}: a node or way lacks a valid id, lat or lon ({e})") from None
    return _ways_to_chart(nodes, ways, os.path.basename(path))


def read_osm_pbf(path: str) -> Chart:
    """An ``.osm.pbf`` file, read with pyosmium (optional: ``pip install osmium``)."""
    try:
        import osmium
    except ImportError:
        raise ChartError(f"{path}: reading .osm.pbf needs pyosmium (pip install osmium), or convert it to .osm XML") from None
    nodes, ways = {}, []

    class _H(osmium.SimpleHandler):
        def node(self, n):
            if n.location.valid():
                nodes[n.id] = (n.location.lon, n.location.lat)

        def way(self, w):
            tags = {t.k: t.v for t in w.tags}
            if _osm_classify(tags):
                ways.append((w.id, [n.ref for n in w.nodes], tags))

    try:
        _H().apply_file(path)
    except RuntimeError as e:
        raise ChartError(f"{path}: not a readable .osm.pbf ({e})") from None
    return _ways_to_chart(nodes, ways, os.path.basename(path))


def read_geojson(path: str) -> Chart:
    """A GeoJSON FeatureCollection in WGS84 (see the module docstring for the feature kinds)."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ChartError(f"{path}: not valid GeoJSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection" or not isinstance(doc.get("features"), list):
        raise ChartError(f"{path}: a GeoJSON FeatureCollection is expected")
    ch = Chart(source=os.path.basename(path))
    for i, feat in enumerate(doc["features"]):
        geom = (feat or {}).get("geometry") or {}
        props = (feat or {}).get("properties") or {}
        kind = props.get("kind")
        gtype, coords = geom.get("type"), geom.get("coordinates")
        try:
            if gtype in ("Polygon", "MultiPolygon"):
                polys = [coords] if gtype == "Polygon" else coords
                for poly in polys:
                    ring = np.asarray(poly[0], float)[:, :2]
                    (ch.water if kind == "water" else ch.land).append(ring)
                    for hole in poly[1:]:  # a hole in land is water, in water land
                        (ch.land if kind == "water" else ch.water).append(np.asarray(hole, float)[:, :2])
            elif gtype in ("LineString", "MultiLineString"):
                lines = [coords] if gtype == "LineString" else coords
                for line in lines:
                    arr = np.asarray(line, float)[:, :2]
                    if kind == "coastline":
                        ch.coastline.append([(None, float(a), float(b)) for a, b in arr])
                    else:
                        ch.structure_lines.append((arr, float(props.get("width_m", DEFAULT_WIDTH_M))))
        except (TypeError, ValueError, IndexError):
            raise ChartError(f"{path}: feature {i} has malformed coordinates") from None
    return ch


def read_chart(path: str) -> Chart:
    """Read ``.osm``, ``.osm.pbf`` or ``.geojson``/``.json`` by its name."""
    if not os.path.isfile(path):
        raise ChartError(f"chart file not found: {path}")
    low = path.lower()
    if low.endswith(".osm.pbf") or low.endswith(".pbf"):
        return read_osm_pbf(path)
    if low.endswith(".osm") or low.endswith(".xml"):
        return read_osm_xml(path)
    if low.endswith((".geojson", ".json")):
        return read_geojson(path)
    raise ChartError(f"{path}: unknown chart format (give .osm, .osm.pbf or .geojson)")
