"""Unforeseen-obstacle fields: random ones for evaluating harbour avoidance, the map with a field
burnt in, and whether a field leaves the ship a passage (numpy; no JAX).

A field is what a harbour may hold that no chart shows — moored barges, dredgers, a capsized
hull — as circles (north, east, radius; m) and polygons (vertices [north, east], m).  The planner
never sees a field; the mission senses it through the VPM's local space (sensor range, field of
view, shadowing) and :mod:`berthjax.replan` re-plans round what it has sensed, or stops.

Random fields (:func:`draw_field`) are drawn the way the robustness studies draw them: 1–3
obstacles of radius 20–80 m (polygons: 3–6 vertices on an ellipse of that major semi-axis),
centred within ±``offset`` m of a random point on the middle 80 % of the planned route, clear of
land by their radius + 60 m, and at least 400 m + radius from the start and from P_b^i (so that
a field never covers either end).  Every number comes from the generator handed in, so a field
replays from its seed.

A field is **passable** (:func:`passable`) when the planner — the mission's own planner
options, so the same safety margin B/2 + 10 m — still finds a route from the start to P_b^i on
the map with the field burnt in as land: then a ship that knew the field could pass, and a
``stopped`` outcome is a missed passage; otherwise ``stopped`` is the right answer.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .costmap import distance_to_obstacles
from .maps import HarbourMap, Pose
from .planner import PlannerOptions, PlanError, plan

__all__ = ["ObstacleField", "draw_field", "burn_in", "passable", "FIELD_RADII_M", "FIELD_OFFSET_M", "FIELD_KEEPOUT_M"]

FIELD_RADII_M = (20.0, 80.0)
FIELD_OFFSET_M = 120.0
FIELD_KEEPOUT_M = 400.0
LAND_GAP_M = 60.0


@dataclass(frozen=True)
class ObstacleField:
    """circles: ((north, east, radius), …) m; polygons: (((north, east), …), …) m, each convex and
    counter-clockwise or clockwise (either)."""

    circles: tuple = ()
    polygons: tuple = ()

    def __len__(self) -> int:
        return len(self.circles) + len(self.polygons)

    def to_json(self) -> dict:
        return {"circles": [list(c) for c in self.circles], "polygons": [[list(v) for v in p] for p in self.polygons]}


def _route_arc(route: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])


def draw_field(rng: np.random.Generator, harbour: HarbourMap, route: np.ndarray, start_ne, goal_ne, n_obstacles=(1, 3),
               polygon_fraction: float = 0.0, radii=FIELD_RADII_M, offset: float = FIELD_OFFSET_M,
               keepout: float = FIELD_KEEPOUT_M, land_distance: np.ndarray | None = None, tries: int = 200) -> ObstacleField:
    """One random field near ``route`` (M, 2) (module docstring); ``polygon_fraction`` of the
    obstacles are polygons.  ``land_distance``: the harbour's distance-to-land grid (m), computed
    when None (pass it when drawing many).  Raises ValueError when no field fits after ``tries``
    attempts per obstacle (a route with no water beside it)."""
    route = np.asarray(route, float)
    s = _route_arc(route)
    dist = distance_to_obstacles(harbour.free, harbour.resolution) if land_distance is None else land_distance
    k = int(rng.integers(n_obstacles[0], n_obstacles[1] + 1))
    circles, polys = [], []
    ends = np.array([start_ne, goal_ne], float)
    for _ in range(k):
        for _ in range(tries):
            sq = rng.uniform(0.1, 0.9) * s[-1]
            i = min(int(np.searchsorted(s, sq)), len(route) - 1)
            c = route[i] + rng.uniform(-offset, offset, 2)
            r = float(rng.uniform(*radii))
            is_poly = rng.random() < polygon_fraction
            if not harbour.inside(c[0], c[1]):
                continue
            row, col = harbour.to_cell(c[0], c[1])
            if dist[int(np.clip(row, 0, dist.shape[0] - 1)), int(np.clip(col, 0, dist.shape[1] - 1))] < r + LAND_GAP_M:
                continue
            if np.min(np.hypot(*(ends - c).T)) < keepout + r:
                continue
            if is_poly:
                # 3–6 vertices on an ellipse (semi-axes r and 0.5–1 r, rotated): convex by construction
                nv = int(rng.integers(3, 7))
                ang = np.sort(rng.uniform(0.0, 2 * math.pi, nv))
                ang[1:] = np.maximum(ang[1:], ang[:-1] + 0.3)  # no two vertices closer than 0.3 rad
                ang = ang[ang < ang[0] + 2 * math.pi - 0.3]
                if len(ang) < 3:
                    ang = ang[0] + np.array([0.0, 2.0 * math.pi / 3, 4.0 * math.pi / 3])
                b, rot = r * rng.uniform(0.5, 1.0), rng.uniform(0.0, math.pi)
                xn, xe = r * np.cos(ang), b * np.sin(ang)
                vn, ve = c[0] + xn * math.cos(rot) - xe * math.sin(rot), c[1] + xn * math.sin(rot) + xe * math.cos(rot)
                polys.append(tuple((float(a_), float(b_)) for a_, b_ in zip(vn, ve)))
            else:
                circles.append((float(c[0]), float(c[1]), r))
            break
        else:
            raise ValueError(f"no room for an obstacle within {offset:.0f} m of the route in {harbour.path}")
    return ObstacleField(tuple(circles), tuple(polys))


def burn_in(harbour: HarbourMap, fld: ObstacleField, inflate: float = 0.0) -> HarbourMap:
    """The map with the field's obstacles (each grown by ``inflate`` m) as land: a cell is land when
    its centre lies inside an obstacle."""
    free = harbour.free.copy()
    H, W = free.shape
    res = harbour.resolution
    n0, e0 = harbour.origin
    rows = np.arange(H)
    cols = np.arange(W)
    north = n0 + (H - rows - 0.5) * res  # cell centres (row 0 is the north edge)
    east = e0 + (cols + 0.5) * res
    for (cn, ce, r) in fld.circles:
        R = r + inflate
        rs = np.flatnonzero(np.abs(north - cn) <= R)
        cs = np.flatnonzero(np.abs(east - ce) <= R)
        if rs.size and cs.size:
            dn = north[rs][:, None] - cn
            de = east[cs][None, :] - ce
            free[np.ix_(rs, cs)] &= (dn * dn + de * de) > R * R
    for poly in fld.polygons:
        v = np.asarray(poly, float)
        cen = v.mean(axis=0)
        R = float(np.max(np.hypot(*(v - cen).T))) + inflate
        rs = np.flatnonzero(np.abs(north - cen[0]) <= R)
        cs = np.flatnonzero(np.abs(east - cen[1]) <= R)
        if not (rs.size and cs.size):
            continue
        qn, qe = np.meshgrid(north[rs], east[cs], indexing="ij")
        inside = _inside_convex(v, qn, qe, inflate)
        free[np.ix_(rs, cs)] &= ~inside
    return dataclasses.replace(harbour, free=free)


def _inside_convex(v: np.ndarray, qn: np.ndarray, qe: np.ndarray, grow: float) -> np.ndarray:
    """Points inside the convex polygon ``v`` grown outwards by ``grow`` m (its edges pushed out:
    the corners are cut square, a slight overestimate of the rounded Minkowski sum)."""
    cen = v.mean(axis=0)
    inside = np.ones(qn.shape, bool)
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        en, ee = b - a
        Ln = math.hypot(en, ee)
        if Ln < 1e-9:
            continue
        nn, ne = ee / Ln, -en / Ln
        if (cen[0] - a[0]) * nn + (cen[1] - a[1]) * ne > 0:  # make it the outward normal
            nn, ne = -nn, -ne
        inside &= (qn - a[0]) * nn + (qe - a[1]) * ne <= grow
    return inside


def passable(harbour: HarbourMap, fld: ObstacleField, start: Pose, goal, options: PlannerOptions | None = None) -> bool:
    """Whether the planner (``options``: the mission's) still finds a route from ``start`` to
    ``goal`` (north, east) with the field burnt in (module docstring)."""
    try:
        plan(burn_in(harbour, fld), start, goal, options)
    except PlanError:
        return False
    return True
