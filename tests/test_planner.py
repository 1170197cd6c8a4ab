"""Planner: optimality against brute-force Dijkstra, line checks, symmetry, maps and errors."""

import heapq
import json
import math
import os

import cv2
import numpy as np
import pytest

from berthjax import astar
from berthjax.cli import main
from berthjax.maps import MapError, Pose, load_map
from berthjax.planner import PlanError, PlannerOptions, plan


def _dijkstra(free, weight, start, goal, k, r, res, heading_aware, start_heading):
    """Brute force over the same graph: every state, no heuristic."""
    tab = astar.direction_tables(k)
    D = len(tab.dirs)
    H, W = free.shape
    sd = tab.nearest(start_heading) if start_heading is not None else None
    dist = {}
    pq = [(0.0, start, sd)]
    while pq:
        g, cell, din = heapq.heappop(pq)
        key = (cell, din) if heading_aware else cell
        if key in dist:
            continue
        dist[key] = g
        if cell == goal:
            return g
        rr, cc = cell
        for d in range(D):
            nr, nc = rr + tab.dirs[d, 0], cc + tab.dirs[d, 1]
            if not (0 <= nr < H and 0 <= nc < W):
                continue
            offs = tab.cells[d, : tab.ncell[d]]
            ok = all(0 <= rr + a < H and 0 <= cc + b < W and free[rr + a, cc + b] for a, b in offs)
            if not ok:
                continue
            wmax = max([weight[rr, cc]] + [weight[rr + a, cc + b] for a, b in offs])
            tc = r * tab.theta[din, d] ** 2 if din is not None else 0.0
            heapq.heappush(pq, (g + tab.length[d] * res * wmax + tc, (nr, nc), d))
    return math.inf


def _random_grid(seed, shape=(14, 16), p=0.25):
    rng = np.random.default_rng(seed)
    free = rng.random(shape) > p
    free[0, 0] = free[-1, -1] = True
    weight = 1.0 + 3.0 * rng.random(shape)
    return free, weight


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("k", [1, 2, 3])
def test_cell_search_is_optimal(seed, k):
    free, weight = _random_grid(seed)
    res = astar.search(free, weight, (0, 0), (13, 15), k=k, turn_penalty=0.0, resolution=2.0, heading_aware=False)
    ref = _dijkstra(free, weight, (0, 0), (13, 15), k, 0.0, 2.0, False, None)
    if math.isinf(ref):
        assert not res.found
    else:
        assert res.cost == pytest.approx(ref, rel=1e-9)
        assert astar.path_cost(res.cells, weight, k, 0.0, 2.0) == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("k", [1, 2])
def test_heading_aware_search_is_optimal_with_turn_penalty(seed, k):
    free, weight = _random_grid(seed, (10, 12))
    r, hdg = 7.0, 0.5
    res = astar.search(free, weight, (0, 0), (9, 11), k=k, turn_penalty=r, resolution=1.0, heading_aware=True, start_heading=hdg)
    ref = _dijkstra(free, weight, (0, 0), (9, 11), k, r, 1.0, True, hdg)
    if math.isinf(ref):
        assert not res.found
        return
    assert res.cost == pytest.approx(ref, rel=1e-9)
    assert astar.path_cost(res.cells, weight, k, r, 1.0, hdg) == pytest.approx(ref, rel=1e-9)
    # the thesis's parent-pointer search is never better for the same cost, and is sometimes worse
    thesis = astar.search(free, weight, (0, 0), (9, 11), k=k, turn_penalty=r, resolution=1.0, heading_aware=False, start_heading=hdg)
    assert astar.path_cost(thesis.cells, weight, k, r, 1.0, hdg) >= ref - 1e-9


def test_thesis_search_can_be_suboptimal():
    """On the shipped Rijeka map, the exact search finds a cheaper path for the same cost."""
    m = load_map("rijeka")
    a = plan(m, options=PlannerOptions.for_map(m, heading_aware=False, connect=2))
    b = plan(m, options=PlannerOptions.for_map(m, heading_aware=True, connect=2))
    assert b.cost < a.cost


@pytest.mark.parametrize("k", [1, 4, 8])
def test_no_edge_crosses_an_occupied_cell(k):
    free, weight = _random_grid(11, (40, 50), p=0.15)
    res = astar.search(free, np.ones_like(weight), (0, 0), (39, 49), k=k, heading_aware=False)
    assert res.found
    for (r0, c0), (r1, c1) in zip(res.cells[:-1], res.cells[1:]):
        for t in np.linspace(0.0, 1.0, 400):
            y, x = r0 + 0.5 + t * (r1 - r0), c0 + 0.5 + t * (c1 - c0)
            for yy in {math.floor(y - 1e-7), math.floor(y + 1e-7)}:
                for xx in {math.floor(x - 1e-7), math.floor(x + 1e-7)}:
                    assert free[yy, xx], f"edge {(r0, c0)}->{(r1, c1)} touches occupied cell {(yy, xx)}"


def test_neighbourhoods():
    assert len(astar.neighbour_directions(1)) == 8
    assert len(astar.neighbour_directions(2)) == 16
    assert len(astar.neighbour_directions(8)) == 176
    # a diagonal edge touches both side cells (no corner cutting)
    assert {tuple(c) for c in astar.edge_cells(1, 1)} == {(0, 1), (1, 0), (1, 1)}


def test_mirrored_map_gives_equal_cost():
    m = load_map("rijeka")
    mm = m.mirrored()
    opts = PlannerOptions.for_map(m, turn_penalty=0.0)
    a = plan(m, options=opts)
    b = plan(mm, start=mm.start, options=opts)
    assert a.cost == pytest.approx(b.cost, rel=1e-9)


def test_plan_outputs_are_consistent():
    m = load_map("port")
    res = plan(m, n_max=4000)
    n = int(res.mask.sum())
    assert res.path.shape == (4000, 2) and 10 < n < 4000
    assert res.smooth_ok and res.min_clearance_m > 0
    assert np.allclose(res.path[0], [m.start.north, m.start.east], atol=1e-6)
    assert np.hypot(*(res.path[n - 1] - np.array(res.goal))) < 1e-6
    step = np.hypot(*np.diff(res.path[:n], axis=0).T)
    assert np.all(step[:-1] <= 2 * m.resolution * (1 + 1e-9)) and np.all(step[:-1] > 0.95 * 2 * m.resolution)  # chords of a fixed arc length
    # every smoothed point is in the dilated free space
    from berthjax.costmap import dilate

    free = dilate(m.free, res.options.safety_margin, m.resolution)
    r, c = m.to_cell(res.path[:n, 0], res.path[:n, 1])
    assert free[r, c].all()


def _write_map(tmp_path, body, img=None):
    if img is None:
        img = np.zeros((40, 60), np.uint8)
        img[:, 28:32] = 255
        img[5:10, 28:32] = 0
    cv2.imwrite(str(tmp_path / "m.png"), img)
    (tmp_path / "m.toml").write_text(body)
    return str(tmp_path / "m.toml")


BASE = 'image = "m.png"\nresolution = 2.0\nwater = "black"\n'


@pytest.mark.parametrize(
    "body, needle",
    [
        (BASE + "colour = 3\n", "unknown key 'colour'"),
        ('resolution = 2.0\n', "missing key 'image'"),
        (BASE.replace("2.0", '"two"'), "'resolution' must be a number"),
        (BASE.replace("m.png", "nope.png"), "image file not found"),
        (BASE + "[start]\nnorth = 1.0\neast = 1.0\nbogus = 2\n", "unknown key 'start.bogus'"),
        (BASE + "water = 'blue'\n", "not valid TOML"),
        ("image = [\n", "not valid TOML"),
    ],
)
def test_bad_map_files(tmp_path, body, needle):
    with pytest.raises(MapError, match=needle.replace("(", r"\(")):
        load_map(_write_map(tmp_path, body))


def test_bad_planner_table(tmp_path):
    for line, needle in (('heading_aware = "yes"', "heading_aware"), ('connect = "eight"', "connecting distance"),
                         ("safety_margin = -3.0", "safety_margin")):
        m = load_map(_write_map(tmp_path, BASE + "[planner]\n" + line + "\n"))
        with pytest.raises(PlanError, match=needle):
            PlannerOptions.for_map(m)


def test_corrupt_image_and_no_water(tmp_path):
    p = _write_map(tmp_path, BASE)
    (tmp_path / "m.png").write_bytes(b"not a png")
    with pytest.raises(MapError, match="corrupt"):
        load_map(p)
    p = _write_map(tmp_path, BASE, img=np.full((10, 10), 255, np.uint8))
    with pytest.raises(MapError, match="no navigable water"):
        load_map(p)


def test_plan_errors(tmp_path):
    m = load_map(_write_map(tmp_path, BASE))
    opts = PlannerOptions(safety_margin=0.0, turn_penalty=0.0)
    with pytest.raises(PlanError, match="on land"):
        plan(m, Pose(40.0, 60.0), (40.0, 10.0), opts)
    with pytest.raises(PlanError, match="outside the map"):
        plan(m, Pose(40.0, 500.0), (40.0, 10.0), opts)
    # wall with a gap: reachable; closing the gap makes it unreachable
    assert plan(m, Pose(40.0, 10.0), (40.0, 110.0), opts).length_m > 100
    img = np.zeros((40, 60), np.uint8)
    img[:, 28:32] = 255
    m2 = load_map(_write_map(tmp_path, BASE, img))
    with pytest.raises(PlanError, match="unreachable"):
        plan(m2, Pose(40.0, 10.0), (40.0, 110.0), opts)


def test_cli_plan(tmp_path):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    assert main(["plan", "rijeka", "--connect", "4", "--out", str(out), "--plot", str(png)]) == 0
    res = json.loads(out.read_text())
    for key in ("path", "cost", "length_m", "nodes_expanded", "runtime_s", "costmap_s", "min_clearance_m"):
        assert key in res
    assert res["options"]["connect"] == 4
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["plan", "no-such-map"], "no shipped map"),
        (["plan", "rijeka", "--start", "340,100"], "on land"),
        (["plan", "rijeka", "--start", "abc"], "--start expects"),
        (["plan", "rijeka", "--goal", "1e9,5"], "outside the map"),
        (["plan", "rijeka", "--connect", "0"], "--connect"),
    ],
)
def test_cli_plan_errors(tmp_path, cli, argv, needle):
    rc, _, err = cli([*argv, "--out", tmp_path / "p.json"], tmp_path)
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], err
    assert not os.path.exists(tmp_path / "p.json")


@pytest.mark.parametrize("argv, needle", [
    (["--margin", "1e9"], "more than the map's"),
    (["--start", "1e300,5"], "(1e+300, 5) is outside the map"),
])
def test_cli_plan_bounds_before_any_allocation(tmp_path, cli, argv, needle):
    rc, _, err = cli(["plan", "rijeka", *argv, "--out", tmp_path / "p.json"], tmp_path)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0] and not (tmp_path / "p.json").exists()
