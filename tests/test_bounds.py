"""The physical bounds every user-given number passes (berthjax.bounds), as scenario, map, gains and
Monte-Carlo files meet them: one line naming the file, the key, the value and the bound."""

import os
import re
import shutil

import pytest

from berthjax.bounds import BoundError, bound_of, check
from berthjax.maps import MapError, load_map
from berthjax.scenario_file import MAX_POLYGON_VERTICES, MAX_TRAFFIC, ScenarioError, load_scenario

MAPS = os.path.join(os.path.dirname(__file__), "..", "maps")


@pytest.mark.parametrize("key, value, ok", [
    ("start.north", 1e6, True), ("start.north", 1.0000001e6, False), ("traffic[3].speed", 30.0, True),
    ("traffic[3].speed", 31.0, False), ("environment.current_speed", 5.0, True), ("environment.current_speed", 5.5, False),
    ("montecarlo.current_speed", 6.0, False), ("model.mass", 0.05, False), ("dp.Kp", 4.6e11, True), ("dp.Kp", 1e16, False),
    ("wind_ff", 1.0, True), ("obstacles[0].radius", 2e4, False), ("berth.heading_deg", -720.0, True),
    ("resolution", 0.01, False), ("duration", 1e30, True),  # durations are bounded as step counts (check_duration)
])
def test_bounds_by_key(key, value, ok):
    if ok:
        assert check(key, value) == value
    else:
        with pytest.raises(BoundError, match=re.escape(f"'{key}' = {value:g} is outside its bound")):
            check(key, value)


@pytest.mark.parametrize("value, needle", [(float("nan"), "must be finite"), (1e39, "beyond float32")])
def test_non_finite_and_beyond_float32(value, needle):
    with pytest.raises(BoundError, match=needle):
        check("anything", value)
    assert bound_of("anything") is None


@pytest.mark.parametrize("extra, needle", [
    ("[environment]\ncurrent_speed = 1e6\n", "'environment.current_speed' = 1e+06 is outside its bound (0 … 5"),
    ("[model]\nthrust = 1e30\n", "'model.thrust' = 1e+30 is outside its bound (0.1 … 10"),
    ("[start]\nnorth = 1e30\neast = 0.0\n", "'start.north' = 1e+30 is outside its bound"),
    ("[montecarlo]\nstart_position_std = 1e39\n", "beyond float32"),
    ("[[obstacles]]\nshape = 'polygon'\npoints = [[1000.0, 1000.0], [1100.0, 1100.0], [1000.0, 1100.0], [1100.0, 1000.0]]\n",
     "edges 0 and 2 cross"),
    ("[[obstacles]]\nshape = 'polygon'\npoints = [" + ",".join(f"[{i}.0, {i % 2}.0]" for i in range(MAX_POLYGON_VERTICES + 1)) + "]\n",
     f"has {MAX_POLYGON_VERTICES + 1} vertices, at most {MAX_POLYGON_VERTICES}"),
    ("".join(f"[[traffic]]\nnorth = {i}.0\neast = 0.0\ncourse_deg = 0.0\nspeed = 1.0\n" for i in range(MAX_TRAFFIC + 1)),
     f"at most {MAX_TRAFFIC} [[traffic]] ships, got {MAX_TRAFFIC + 1}"),
    ("".join(f"[[obstacles]]\nnorth = {i}.0\neast = 0.0\nradius = 1.0\n" for i in range(17)), "at most 16 circular obstacles"),
])
def test_scenario_numbers_outside_their_bounds(extra, needle):
    with pytest.raises(ScenarioError) as e:
        load_scenario('map = "port"\nduration = 60.0\n' + extra)
    assert needle in str(e.value) and "\n" not in str(e.value)


@pytest.fixture
def port_copy(tmp_path):
    shutil.copy(os.path.join(MAPS, "port.png"), tmp_path)
    return tmp_path, open(os.path.join(MAPS, "port.toml")).read()


@pytest.mark.parametrize("old, new, needle", [
    ("resolution = 5.0", "resolution = 1e-6", "'resolution' = 1e-06 is outside its bound (0.1 … 1000"),
    ("resolution = 5.0", "resolution = 1e6", "'resolution' = 1e+06 is outside its bound"),
    ("north = 3722.0", "north = 1e39", "beyond float32"),
    ("origin = [0.0, 0.0]", "origin = [1e12, 0.0]", "'origin[0]' = 1e+12 is outside its bound"),
])
def test_map_numbers_outside_their_bounds(port_copy, old, new, needle):
    d, text = port_copy
    (d / "m.toml").write_text(text.replace(old, new))
    with pytest.raises(MapError) as e:
        load_map(str(d / "m.toml"))
    assert needle in str(e.value) and str(d / "m.toml") in str(e.value)


def test_a_huge_map_image_is_refused_from_its_header(port_copy):
    d, text = port_copy
    # a PNG that claims 100,000 x 100,000 pixels (10 GB decoded): refused before OpenCV decodes it
    (d / "big.png").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + (100_000).to_bytes(4, "big") * 2 + b"\x08\x00\x00\x00\x00")
    (d / "m.toml").write_text(text.replace("port.png", "big.png"))
    with pytest.raises(MapError, match="100000 x 100000 pixels, more than 40,000,000"):
        load_map(str(d / "m.toml"))


def test_shipped_files_are_inside_every_bound():
    import glob

    from berthjax.mission import MissionGains
    from berthjax.scenario_file import load_gains, shipped_scenarios
    from berthjax.simulate import Ship

    for path in shipped_scenarios().values():
        load_scenario(path)
    for path in glob.glob(os.path.join(MAPS, "*.toml")):
        load_map(path)
    for path in glob.glob(os.path.join(MAPS, "..", "scenarios", "gains", "*.toml")) + glob.glob(os.path.join(MAPS, "..", "docs", "*.toml")):
        load_gains(path, MissionGains.default(Ship.default()))
