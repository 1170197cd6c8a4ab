"""The global path planner (thesis ch. 4): cost map → A* → prune/smooth/verify → fixed-size path.

Planning is numpy/numba preprocessing; its output (points + mask at a fixed
arc-length spacing) is what the JAX side follows.

Goal: without an explicit goal the planner heads for the berth's *approach
point* P_b^i — ``approach_distance`` (default 100 m) from the final berthing
pose P_b^f, perpendicular to the berth heading, on whichever side is open
water (the farther from land) — because the last 100 m are the DP controller's
sideways step, not path following.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .astar import path_cost, search
from .costmap import build_costmap, distance_to_obstacles
from .maps import HarbourMap, Pose
from .pathproc import curvature, resample, smooth_path

__all__ = ["PlannerOptions", "PlanResult", "PlanError", "plan", "approach_point"]

DEFAULT_BEAM = 37.9  # m, the seed's ship: the default dilation when no ship is given (PlannerOptions.for_map)


class PlanError(ValueError):
    """The requested plan is impossible (pose on land or outside the map, goal unreachable)."""


@dataclass(frozen=True)
class PlannerOptions:
    """Planner settings (thesis's final configuration by default: k = 8, eq. 4.2, turn penalty on).

    Attributes:
        connect: connecting distance k (cells).
        proximity: "none", "inverse" (eq. 4.1) or "exp" (eq. 4.2).
        turn_penalty: r in r·θ² (m per rad²); 0 disables.
        heading_aware: exact search over cell × incoming direction, or (default) the thesis's cell search.
        min_turn_radius: minimum turning radius enforced by the heading-aware search (m), or None.
        safety_margin: obstacle dilation (m); default half the beam + 10 m (the seed's ship's beam, or the
            ship's given to :meth:`for_map`).
        prox_a, prox_b: eq. 4.2 parameters (w = 1 + a·e^(−b·d), b in 1/m).
        prox_n, prox_p: eq. 4.1 parameters (w = 1 + n/(p + d), m).
        approach_distance: distance of P_b^i from P_b^f (m).
        spacing: arc-length spacing of the output path (m); default 2 cells.
    """

    connect: int = 8
    proximity: str = "exp"
    turn_penalty: float = 30.0
    heading_aware: bool = False
    min_turn_radius: float | None = None
    safety_margin: float = DEFAULT_BEAM / 2 + 10.0
    prox_a: float = 4.0
    prox_b: float = 0.05
    prox_n: float = 30.0
    prox_p: float = 5.0
    approach_distance: float = 100.0
    spacing: float | None = None

    @classmethod
    def for_map(cls, m: HarbourMap, ship_beam: float | None = None, **overrides) -> "PlannerOptions":
        """Defaults (the dilation from ``ship_beam``, m, if given), then the map's [planner] table, then
        ``overrides`` (None values ignored)."""
        kw = {} if ship_beam is None else {"safety_margin": ship_beam / 2 + 10.0}
        kw.update(m.planner)
        kw.update({k: v for k, v in overrides.items() if v is not None})
        opts = cls(**kw)
        opts.validate(m.path, extent=math.hypot(*m.shape) * m.resolution)
        return opts

    def validate(self, where: str = "planner", extent: float | None = None) -> None:
        """Raise PlanError naming the first bad option; with the map's ``extent`` (its diagonal, m), the
        distances are bounded by it (a margin wider than the map would ask OpenCV for terabytes)."""
        if not isinstance(self.connect, int) or isinstance(self.connect, bool) or not 1 <= self.connect <= 16:
            raise PlanError(f"{where}: connecting distance must be an integer in 1..16, got {self.connect!r}")
        if self.proximity not in ("none", "inverse", "exp"):
            raise PlanError(f"{where}: proximity must be none, inverse or exp, got {self.proximity!r}")
        for name in ("turn_penalty", "safety_margin", "prox_a", "prox_b", "prox_n", "prox_p", "approach_distance"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise PlanError(f"{where}: {name} must be a finite number >= 0, got {v!r}")
            if name.startswith(("turn_", "prox_")) and v > WEIGHT_MAX:
                raise PlanError(f"{where}: {name} = {v:.6g} is more than {WEIGHT_MAX:.0e} (a weight that large leaves "
                                "nothing for the path length to decide)")
        if not isinstance(self.heading_aware, bool):
            raise PlanError(f"{where}: heading_aware must be true or false, got {self.heading_aware!r}")
        if self.spacing is not None and (isinstance(self.spacing, bool) or not isinstance(self.spacing, (int, float))
                                         or not math.isfinite(self.spacing) or self.spacing <= 0):
            raise PlanError(f"{where}: spacing must be a finite number > 0, got {self.spacing!r}")
        if self.min_turn_radius is not None and not (isinstance(self.min_turn_radius, (int, float)) and self.min_turn_radius > 0):
            raise PlanError(f"{where}: min_turn_radius must be > 0, got {self.min_turn_radius!r}")
        if extent is not None:
            for name in ("safety_margin", "approach_distance", "min_turn_radius", "spacing"):
                v = getattr(self, name)
                if v is not None and v > extent:
                    raise PlanError(f"{where}: {name} = {v:.6g} m is more than the map's {extent:.0f} m extent")
            if self.spacing is not None and self.spacing < 0.5:
                raise PlanError(f"{where}: spacing = {self.spacing:.6g} m is below 0.5 m (the path would need "
                                f"{extent / self.spacing:.3g} points)")


WEIGHT_MAX = 1e9
"""The turn penalty r (m/rad²) and the proximity weights at most: at r = 10⁹ one degree of turn
already costs 300 km of path (the shipped maps use r = 400)."""


@dataclass
class PlanResult:
    path: np.ndarray  # (N, 2) [north, east] m, smoothed and resampled
    mask: np.ndarray
    grid_path: np.ndarray  # (M, 2) [north, east] of the A* cells
    cost: float
    length_m: float
    nodes_expanded: int
    runtime_s: float
    costmap_s: float
    compile_s: float
    min_clearance_m: float
    min_turn_radius_m: float
    smooth_ok: bool
    start: Pose
    goal: tuple[float, float]
    options: PlannerOptions = field(default_factory=PlannerOptions)

    def to_json(self) -> dict:
        n = int(self.mask.sum())
        return {
            "path": self.path[:n].round(3).tolist(),
            "cost": self.cost,
            "length_m": self.length_m,
            "nodes_expanded": self.nodes_expanded,
            "runtime_s": self.runtime_s,
            "compile_s": self.compile_s,
            "costmap_s": self.costmap_s,
            "min_clearance_m": self.min_clearance_m,
            "min_turn_radius_m": self.min_turn_radius_m if math.isfinite(self.min_turn_radius_m) else None,
            "smooth_ok": self.smooth_ok,
            "start": asdict(self.start),
            "goal": list(self.goal),
            "grid_path": self.grid_path.round(3).tolist(),
            "options": asdict(self.options),
        }


def approach_point(m: HarbourMap, berth: Pose, distance: float, free: np.ndarray | None = None) -> tuple[float, float]:
    """P_b^i: ``distance`` from the berth, perpendicular to its heading, on the open-water side."""
    dist = distance_to_obstacles(m.free if free is None else free, m.resolution)
    best, best_d = None, -1.0
    h = math.radians(berth.heading_deg)
    for side in (+1.0, -1.0):  # starboard / port of the berth heading
        n = berth.north + side * distance * math.cos(h + math.pi / 2)
        e = berth.east + side * distance * math.sin(h + math.pi / 2)
        if m.inside(n, e):
            r, c = m.to_cell(n, e)
            if dist[r, c] > best_d:
                best, best_d = (n, e), float(dist[r, c])
    if best is None or best_d <= 0:
        raise PlanError(f"{m.path}: no open water {distance:.6g} m off the berth at ({berth.north:.6g}, {berth.east:.6g})")
    return best


def _check_pose(m: HarbourMap, free: np.ndarray, what: str, north: float, east: float, margin: float) -> tuple[int, int]:
    if not (math.isfinite(north) and math.isfinite(east)):
        raise PlanError(f"{what} ({north}, {east}) is not a finite position")
    if not m.inside(north, east):
        raise PlanError(f"{what} ({north:.6g}, {east:.6g}) is outside the map {m.path}")
    r, c = m.to_cell(north, east)
    if not m.free[r, c]:
        raise PlanError(f"{what} ({north:.6g}, {east:.6g}) is on land in {m.path}")
    if not free[r, c]:
        raise PlanError(f"{what} ({north:.6g}, {east:.6g}) lies within the {margin:.0f} m safety margin of land in {m.path}")
    return int(r), int(c)


def plan(m: HarbourMap, start: Pose | None = None, goal: tuple[float, float] | None = None,
         options: PlannerOptions | None = None, n_max: int | None = None) -> PlanResult:
    """Plan from ``start`` (default: the map's) to ``goal`` (default: the berth's approach point)."""
    opts = options or PlannerOptions.for_map(m)
    opts.validate(m.path)
    start = start or m.start
    if start is None:
        raise PlanError(f"{m.path}: no start pose given and the map has no [start]")
    weights = {"a": opts.prox_a, "b": opts.prox_b} if opts.proximity == "exp" else (
        {"n": opts.prox_n, "p": opts.prox_p} if opts.proximity == "inverse" else {})
    cm = build_costmap(m.free, m.resolution, opts.safety_margin, opts.proximity, **weights)
    if goal is None:
        if m.berth is None:
            raise PlanError(f"{m.path}: no goal given and the map has no [berth]")
        if not m.inside(m.berth.north, m.berth.east):  # as berthjax run would refuse it (berthjax.runner.prepare)
            raise PlanError(f"berth ({m.berth.north:.6g}, {m.berth.east:.6g}) is outside the map {m.path}")
        if not m.is_free(m.berth.north, m.berth.east):
            raise PlanError(f"berth ({m.berth.north:.6g}, {m.berth.east:.6g}) is on land in {m.path}")
        goal = approach_point(m, m.berth, opts.approach_distance, cm.free)
    s_rc = _check_pose(m, cm.free, "start", start.north, start.east, opts.safety_margin)
    g_rc = _check_pose(m, cm.free, "goal", goal[0], goal[1], opts.safety_margin)
    heading = math.radians(start.heading_deg)
    try:
        res = search(cm.free, cm.weight, s_rc, g_rc, k=opts.connect, turn_penalty=opts.turn_penalty,
                     resolution=m.resolution, heading_aware=opts.heading_aware, start_heading=heading,
                     min_turn_radius=opts.min_turn_radius)
    except ValueError as e:
        raise PlanError(str(e)) from None
    if not res.found:
        raise PlanError(f"{m.path}: goal ({goal[0]:.6g}, {goal[1]:.6g}) is unreachable from start "
                        f"({start.north:.6g}, {start.east:.6g}) with a {opts.safety_margin:.0f} m safety margin")
    cost = path_cost(res.cells, cm.weight, opts.connect, opts.turn_penalty, m.resolution, heading)
    centres = res.cells.astype(float) + 0.5
    H = m.shape[0]
    for i, (n_, e_) in ((0, (start.north, start.east)), (-1, goal)):  # exact end points (same cells)
        centres[i] = (H - (n_ - m.origin[0]) / m.resolution, (e_ - m.origin[1]) / m.resolution)
    dense, ok, _ = smooth_path(centres, cm.free)
    north, east = m.to_world(dense[:, 0] - 0.5, dense[:, 1] - 0.5)
    pts = np.column_stack([north, east])
    spacing = opts.spacing or 2.0 * m.resolution
    path, mask = resample(pts, spacing, n_max)
    n = int(mask.sum())
    length = float(np.sum(np.hypot(*np.diff(path[:n], axis=0).T)))
    kappa = curvature(path[:n])
    kmax = float(np.max(np.abs(kappa[1:-1]))) if n > 3 else 0.0
    raw_dist = distance_to_obstacles(m.free, m.resolution)
    r, c = m.to_cell(path[:n, 0], path[:n, 1])
    r = np.clip(r, 0, m.shape[0] - 1)
    c = np.clip(c, 0, m.shape[1] - 1)
    clearance = float(np.min(raw_dist[r, c]) - 0.5 * m.resolution)
    gn, ge = m.to_world(res.cells[:, 0], res.cells[:, 1])
    return PlanResult(path=path, mask=mask, grid_path=np.column_stack([gn, ge]), cost=cost, length_m=length,
                      nodes_expanded=res.expanded, runtime_s=res.runtime_s, costmap_s=cm.seconds, compile_s=res.compile_s,
                      min_clearance_m=clearance, min_turn_radius_m=(1.0 / kmax) if kmax > 0 else math.inf,
                      smooth_ok=ok, start=start, goal=(float(goal[0]), float(goal[1])), options=opts)
