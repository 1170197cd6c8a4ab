"""Routes round sensed obstacles (host side, numpy): the field of what a mission has sensed, the
global planner again from where the ship is (with a lead-in on its present heading and a cascade of
obstacle inflations), the route as a fixed-size :class:`~berthjax.path.Path`, per-mission paths
stacked into a batch, and where obstacles lie relative to a route or a ship.  Used by
:mod:`berthjax.replan`."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .costmap import distance_to_obstacles
from .maps import HarbourMap, Pose
from .obstacle_fields import ObstacleField, burn_in
from .path import Path, make_path
from .pathproc import resample
from .planner import PlannerOptions, PlanError, plan

__all__ = ["replan_route", "sensed_field", "route_path", "route_shape", "stack_paths", "route_distance", "obstacle_centre", "is_astern"]


def sensed_field(c_cen, c_rad, c_known, p_verts, p_vmask, p_known) -> ObstacleField:
    circles = tuple((float(c[0]), float(c[1]), float(r)) for c, r, k in zip(c_cen, c_rad, c_known) if k)
    polys = tuple(tuple((float(v[0]), float(v[1])) for v, vm in zip(vs, vms) if vm) for vs, vms, k in zip(p_verts, p_vmask, p_known) if k)
    return ObstacleField(circles, polys)


def _straight_free(dist: np.ndarray, harbour: HarbourMap, p, direction, length: float, margin: float, step: float) -> float:
    """How far (m, ≤ length) the line from p along ``direction`` stays more than ``margin`` from land
    in the distance grid ``dist``."""
    d = 0.0
    while d < length:
        q = p + (d + step) * direction
        if not harbour.inside(q[0], q[1]):
            break
        r, c = harbour.to_cell(q[0], q[1])
        r = int(np.clip(r, 0, dist.shape[0] - 1))
        c = int(np.clip(c, 0, dist.shape[1] - 1))
        if dist[r, c] <= margin:
            break
        d += step
    return d


def replan_route(harbour: HarbourMap, opts: PlannerOptions, fld: ObstacleField, eta, u: float, goal, options):
    """The route (M, 2) from pose η round the field to ``goal``, with the first inflation that leaves
    one, or None."""
    p = np.asarray(eta[:2], float)
    dirn = np.array([math.cos(float(eta[2])), math.sin(float(eta[2]))])
    step = harbour.resolution
    # the inflations in turn; last, the planner's margin cut to half the beam + one cell — a ship
    # already closer to an obstacle than the planner's margin (sensed late, shadowed) starts
    # inside the dilated map and would otherwise find no route out
    tight = dataclasses.replace(opts, safety_margin=max(opts.safety_margin - 10.0 + step, step))
    tries = [(infl, opts) for infl in options.inflations] + [(0.0, tight)]
    for infl, opts in tries:
        hm = burn_in(harbour, fld, infl)
        dist = distance_to_obstacles(hm.free, hm.resolution)
        lead = _straight_free(dist, hm, p, dirn, max(u, 0.0) * options.lead_time_s, opts.safety_margin + step, step)
        for d in (lead, 0.0) if lead > 0 else (0.0,):
            q = p + d * dirn
            try:
                res = plan(hm, Pose(float(q[0]), float(q[1]), math.degrees(float(eta[2])), 0.0), goal, opts)
            except PlanError:
                continue
            route = res.path[: int(res.mask.sum())]
            if d > 0:
                k = max(1, int(d / step))
                lead_pts = p + np.linspace(0.0, d, k + 1)[:-1, None] * dirn
                route = np.concatenate([lead_pts, route])
            return route
    return None


def route_shape(path0: Path, harbour: HarbourMap) -> tuple[int, float, float]:
    """What :func:`route_path` needs to make a re-planned route a path like the mission's first one
    ``path0``: (its array size, the smoothing σ in m — 50 m or two map cells —, its sample spacing in m)."""
    n_pts = int(path0.points.shape[0])
    spacing = float(np.median(np.diff(np.asarray(path0.s)[: int(path0.n_valid)])))
    return n_pts, max(50.0, 2.0 * harbour.resolution), spacing


def route_path(route: np.ndarray, n_pts: int, sigma_m: float, spacing: float) -> Path:
    pts, mask = resample(route, spacing)
    pts = pts[: int(mask.sum())]
    if len(pts) > n_pts:  # a longer detour than the first plan: coarser samples, same array size
        total = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        pts, mask = resample(pts, total / (n_pts - 1) * 1.0001)
        pts = pts[: int(mask.sum())]
    return make_path(pts, sigma_m=sigma_m, n_max=n_pts)


def route_distance(points: np.ndarray, n_valid: int, idx: int, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(K,) distance (m) from each obstacle's boundary to the route ahead of segment ``idx``."""
    q = points[max(idx, 0): max(n_valid, idx + 1)]
    d = np.hypot(q[None, :, 0] - centres[:, None, 0], q[None, :, 1] - centres[:, None, 1])
    return d.min(axis=1) - radii


def stack_paths(paths: list) -> Path:
    tables = all(pth.s_base is not None for pth in paths)
    if not tables:
        paths = [pth.replace(s_base=None, s_inv_h=None, s_window=0) for pth in paths]
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *paths)


def obstacle_centre(k: int, c, p, i: int, K: int, p_cen):
    return c.centres[i][k] if k < K else p_cen[i][k - K]


def is_astern(eta, centre, margin: float) -> bool:
    """Whether ``centre`` lies more than ``margin`` m astern of the pose η (abaft the beam)."""
    d = np.asarray(centre, float) - np.asarray(eta[:2], float)
    return float(d[0] * math.cos(float(eta[2])) + d[1] * math.sin(float(eta[2]))) < -margin
