"""Chart import: OpenStreetMap / GeoJSON → harbour map (berthjax.charts, `berthjax map import`)."""

import json
import math
import pathlib
import shlex

import numpy as np
import pytest

from berthjax.charts import LocalProjection, import_chart
from berthjax.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _shipped_command():
    text = (ROOT / "maps" / "data" / "ATTRIBUTION.md").read_text()
    cmd = text.split("Regenerate the shipped map (bit for bit):")[1].strip().replace("\\\n", " ")
    return shlex.split(cmd)[1:]  # drop "berthjax"


def test_the_shipped_real_map_reimports_bit_for_bit(tmp_path):
    """`berthjax map import` on the shipped OpenStreetMap data reproduces maps/kiel.png and
    maps/kiel.toml exactly (the command is the one in maps/data/ATTRIBUTION.md)."""
    argv = _shipped_command()
    out = tmp_path / "kiel.toml"
    argv[argv.index("--out") + 1] = str(out)
    argv = [a if a != "maps/data/kiel.osm" else str(ROOT / a) for a in argv]
    assert main(argv + ["-q"]) == 0
    assert (tmp_path / "kiel.png").read_bytes() == (ROOT / "maps" / "kiel.png").read_bytes()
    assert out.read_text() == (ROOT / "maps" / "kiel.toml").read_text()


def _geojson(tmp_path, features):
    p = tmp_path / "c.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return str(p)


def _coast(coords):
    return {"type": "Feature", "properties": {"kind": "coastline"}, "geometry": {"type": "LineString", "coordinates": coords}}


BOX = (10.0, 54.0, 10.02, 54.01)  # ~1.3 km × 1.1 km


def _land_fraction_west_of(img, col):
    return float(np.mean(img[:, :col] == 255)), float(np.mean(img[:, col:] == 255))


def test_coastline_closes_along_the_box_with_land_on_the_left(tmp_path):
    """A coastline running north through the box has land to its west (OSM: land on the left);
    reversed, land to its east; its ends beyond the box are cut at the edge, and a chain that stops
    short of the edge is extended to it."""
    north = [[10.006, 53.99], [10.006, 54.02]]
    m = import_chart(_geojson(tmp_path, [_coast(north)]), BOX, 10.0)
    col = int(round(0.3 * m.image.shape[1]))
    west, east = _land_fraction_west_of(m.image, col)
    assert west > 0.95 and east < 0.05
    m2 = import_chart(_geojson(tmp_path, [_coast(north[::-1])]), BOX, 10.0)
    west, east = _land_fraction_west_of(m2.image, col)
    assert west < 0.05 and east > 0.95
    short = [[10.006, 54.001], [10.006, 54.009]]  # ends ~110 m inside the box at both ends
    m3 = import_chart(_geojson(tmp_path, [_coast(short)]), BOX, 10.0)
    assert m3.report["chain_ends_extended_to_the_box_edge"] == 2
    assert np.array_equal(m3.image, m.image)


def test_a_bay_is_not_closed_by_a_chord(tmp_path):
    """A coastline entering and leaving through the south edge around a bay (land outside the U):
    closing by a straight chord would fill the bay; closing along the box keeps it water."""
    bay = [[10.004, 53.99], [10.004, 54.006], [10.016, 54.006], [10.016, 53.99]]  # up, across, down: land on the left = outside
    m = import_chart(_geojson(tmp_path, [_coast(bay)]), BOX, 10.0)
    H, W = m.image.shape
    assert m.image[int(0.8 * H), int(0.5 * W)] == 0  # inside the bay: water
    assert m.image[int(0.1 * H), int(0.5 * W)] == 255  # north of it: land
    assert m.image[int(0.8 * H), int(0.05 * W)] == 255  # west of it: land


def test_islands_structures_and_water_areas(tmp_path):
    island = [[10.008, 54.004], [10.012, 54.004], [10.012, 54.006], [10.008, 54.006], [10.008, 54.004]]  # counter-clockwise
    pier = {"type": "Feature", "properties": {"width_m": 20}, "geometry": {"type": "LineString",
                                                                           "coordinates": [[10.002, 54.002], [10.004, 54.002]]}}
    m = import_chart(_geojson(tmp_path, [_coast(island), pier]), BOX, 5.0)
    assert m.report["islands"] == 1
    H, W = m.image.shape
    assert m.image[H // 2, W // 2] == 255  # the island's centre is land
    assert m.image[5, 5] == 0  # open water elsewhere
    assert 0.01 < float(np.mean(m.image == 255)) < 0.2


def test_projection_scale_and_error_bound():
    p = LocalProjection(54.36, 10.17)
    n, e = p.forward(10.17, 55.36)
    assert float(n) == pytest.approx(111_370, rel=2e-3)  # 1° of latitude at 54.4° N
    n, e = p.forward(11.17, 54.36)
    assert float(e) == pytest.approx(111_320 * math.cos(math.radians(54.36)), rel=3e-3)
    assert 1.0 < p.error_bound(1836.0, 2828.0) < 1.3


def test_pbf_reads_like_the_xml(tmp_path):
    """.osm.pbf (through the optional pyosmium) gives the same map as the same data in XML."""
    osmium = pytest.importorskip("osmium")
    pbf = tmp_path / "kiel.osm.pbf"
    with osmium.SimpleWriter(str(pbf)) as w:
        class Copy(osmium.SimpleHandler):
            def node(self, n):
                w.add_node(n)

            def way(self, way):
                w.add_way(way)

        Copy().apply_file(str(ROOT / "maps" / "data" / "kiel.osm"))
    a = import_chart(str(ROOT / "maps" / "data" / "kiel.osm"), (10.124, 54.344, 10.211, 54.377), 10.0)
    b = import_chart(str(pbf), (10.124, 54.344, 10.211, 54.377), 10.0)
    assert np.array_equal(a.image, b.image)


@pytest.mark.parametrize("argv, needle", [
    (["map", "import", "/no/such.osm", "--bbox", "10,54,10.1,54.1", "--resolution", "5", "--out", "{tmp}/m.toml"], "not found"),
    (["map", "import", "{osm}", "--bbox", "10,54,9,54.1", "--resolution", "5", "--out", "{tmp}/m.toml"], "--bbox"),
    (["map", "import", "{osm}", "--bbox", "10,54,10.1", "--resolution", "5", "--out", "{tmp}/m.toml"], "--bbox"),
    (["map", "import", "{osm}", "--bbox", "10.124,54.344,10.211,54.377", "--resolution", "0.01", "--out", "{tmp}/m.toml"],
     "--resolution"),
    (["map", "import", "{osm}", "--bbox", "0,0,5,5", "--resolution", "5", "--out", "{tmp}/m.toml"], "km"),
    (["map", "import", "{bad}", "--bbox", "10,54,10.1,54.1", "--resolution", "5", "--out", "{tmp}/m.toml"], "not valid OSM XML"),
    (["map", "import", "{osm}", "--bbox", "10.124,54.344,10.211,54.377", "--resolution", "10", "--out", "{tmp}/m.png"], ".toml"),
    (["map", "import", "{osm}", "--bbox", "10.124,54.344,10.211,54.377", "--resolution", "10", "--out", "{tmp}/m.toml",
      "--start", "54.3600,10.2000,0"], "on land"),
    (["map", "import", "{osm}", "--bbox", "10.124,54.344,10.211,54.377", "--resolution", "10", "--out", "{tmp}/m.toml",
      "--quay", "54.3700,10.2090"], "quay"),
    (["map"], "subcommand"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    bad = tmp_path / "bad.osm"
    bad.write_text("<osm><node id='1' lat='54' lon='10'></osm>")
    argv = [a.format(tmp=tmp_path, osm=ROOT / "maps" / "data" / "kiel.osm", bad=bad) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "m.toml").exists() and not (tmp_path / "m.png").exists()


@pytest.mark.slow
def test_the_real_harbour_mission_berths_with_ta(tmp_path):
    """scenarios/kiel.toml: the seed's ship, thrust allocation on, berths at the mole without touching."""
    out = tmp_path / "r.json"
    assert main(["run", "kiel", "--out", str(out), "-q"]) == 0
    r = json.loads(out.read_text())
    assert r["status"] == "berthed" and r["thrust_allocation"] is True
    assert r["min_clearance_m"] > 2.0 and r["berth_position_error_m"] < 0.5
