"""Whole harbour missions on random unforeseen-obstacle fields: the harness of the robustness study
(``experiments/mission_obstacles.py``) and of the harbour-avoidance tuner (:mod:`berthjax.tuning.harbour`).

A :class:`FieldSet` is one shipped harbour mission (optionally mirrored east–west: a layout nothing was
tuned on) in one weather, with ``n`` fields drawn by :func:`berthjax.obstacle_fields.draw_field` from
``numpy.random.default_rng([seed, Σ ord(name), mirrored])`` — the study's draw, so a field set with
the study's seed holds the study's fields — each judged passable by the planner
(:func:`berthjax.obstacle_fields.passable`).  :func:`fly_gmpc` flies any selection of its fields as
one batch through :func:`berthjax.mission.mpc.run_batch` — the loop ``berthjax run`` flies for a
scenario with ``avoidance = "gmpc"`` — each mission with its own overrides of the MPC's cost
(``MissionGains.gmpc``), and measures per mission what the harbour-avoidance issue asks: the outcome,
the hull's smallest clearance to the unforeseen obstacles (:func:`obstacle_clearance`) and to land
in transit (:func:`land_clearance`), the detour from the original plan (:func:`detours`) and the
time to berth.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import mission as M
from .costmap import distance_to_obstacles
from .environment import Environment
from .geometry import Circles, Polygons, hull_circle_clearance, hull_polygon_clearance
from .maps import HarbourMap, load_map
from .obstacle_fields import ObstacleField, draw_field, passable
from .runner import Prepared, batch_world, expand, prepare
from .scenario_file import load_scenario, shipped_scenarios

__all__ = ["WEATHER", "FieldSet", "field_set", "field_world", "obstacle_clearance", "land_clearance", "detours", "fly_gmpc",
           "DETOUR_NEAR_BERTH_M"]

WEATHER = {"calm": Environment.calm(), "weather": Environment.from_degrees(0.3, 45.0, 10.0, 200.0)}
DETOUR_NEAR_BERTH_M = 300.0  # the detour is measured until the track comes this close to P_b^i (m)


def field_world(world: M.MissionWorld, fld: ObstacleField, env: Environment) -> M.MissionWorld:
    """The world with the field's circles and polygons in its obstacle slots (circles K, polygons P)."""
    c = world.circles
    K = c.radii.shape[0]
    cen = np.full((K, 2), 1e7, np.float32)
    rad = np.ones(K, np.float32)
    msk = np.zeros(K, bool)
    for j, (n_, e_, r_) in enumerate(fld.circles):
        cen[j], rad[j], msk[j] = (n_, e_), r_, True
    w = world.replace(circles=Circles(jnp.asarray(cen), jnp.asarray(rad), jnp.asarray(msk)), env=env)
    if world.polygons is not None and world.polygons.mask.shape[-1] > 0:
        P, V = world.polygons.vmask.shape
        verts = np.zeros((P, V, 2), np.float32)
        vm = np.zeros((P, V), bool)
        pm = np.zeros(P, bool)
        for j, poly in enumerate(fld.polygons):
            a = np.asarray(poly, np.float32)
            verts[j, : len(a)], verts[j, len(a):], vm[j, : len(a)], pm[j] = a, a[-1], True, True
        w = w.replace(polygons=Polygons(jnp.asarray(verts), jnp.asarray(vm), jnp.asarray(pm)))
    return w


def obstacle_clearance(prep: Prepared, worlds: list, records: list, stride: int = 10) -> np.ndarray:
    """(N,) the smallest hull clearance (m; L × B rectangle, negative = overlap) to each mission's
    unforeseen obstacles over its record (every ``stride``-th step)."""
    L, B = prep.ship.vessel.L, prep.ship.vessel.B
    eta = np.concatenate([np.asarray(r.x.eta) for r in records], axis=1)  # (N, T, 3)
    out = []
    for i, w in enumerate(worlds):
        e = jnp.asarray(eta[i, ::stride])
        d = jax.vmap(lambda q: jnp.min(jnp.where(w.circles.mask, hull_circle_clearance(q, L, B, w.circles.centres, w.circles.radii),
                                                 jnp.inf)))(e)
        if w.polygons is not None and w.polygons.mask.shape[-1] > 0:
            dp = jax.vmap(lambda q: jnp.min(jnp.where(w.polygons.mask, hull_polygon_clearance(q, L, B, w.polygons), jnp.inf)))(e)
            d = jnp.minimum(d, dp)
        out.append(float(jnp.min(d)))
    return np.array(out)


def land_clearance(prep: Prepared, records: list, stride: int = 10) -> np.ndarray:
    """(N,) the smallest hull clearance (m; the hull outline against the map's signed-distance field,
    :func:`berthjax.mission.clearance_parts`) to land of each mission while in TRANSIT, every
    ``stride``-th step — the approach and berthing phases end at the quay, so they are left out, as
    in ``experiments/transit_clearance.py``; +inf for a mission that never was in transit."""
    eta = np.concatenate([np.asarray(r.x.eta) for r in records], axis=1)[:, ::stride]  # (N, T, 3)
    phase = np.concatenate([np.asarray(r.phase) for r in records], axis=1)[:, ::stride]
    land = np.asarray(_land_clearances(prep.ship, prep.world, jnp.asarray(eta)))
    return np.where(phase == M.TRANSIT, land, np.inf).min(axis=1)


@jax.jit
def _land_clearances(ship, world, eta):
    return jax.vmap(jax.vmap(lambda e: M.clearance_parts(ship, world, e)[0]))(eta)


def detours(prep: Prepared, records: list, stride: int = 10) -> np.ndarray:
    """(N,) the largest distance (m) of each mission's track from the original plan before it comes
    within :data:`DETOUR_NEAR_BERTH_M` of P_b^i (the detour round the unforeseen obstacles)."""
    eta = np.concatenate([np.asarray(r.x.eta) for r in records], axis=1)[:, ::stride, :2]
    pts = prep.plan_points
    bi = prep.berth_initial[:2]
    out = []
    for tr in eta:
        far = np.hypot(tr[:, 0] - bi[0], tr[:, 1] - bi[1]) > DETOUR_NEAR_BERTH_M
        q = tr[far] if far.any() else tr[:1]
        d = np.min(np.hypot(q[:, None, 0] - pts[None, :, 0], q[:, None, 1] - pts[None, :, 1]), axis=1)
        out.append(float(d.max()))
    return np.array(out)


@dataclass
class FieldSet:
    """A shipped mission (``name``; ``mirrored``) in one weather with its drawn ``fields`` and
    whether each is ``passable``; ``prep`` the prepared mission (``avoidance = "gmpc"``)."""

    name: str
    mirrored: bool
    weather: str
    seed: int
    prep: Prepared
    harbour: HarbourMap
    fields: list
    passable: np.ndarray
    n_total: int
    dt: float

    @property
    def label(self) -> str:
        return f"{self.name}{' (mirrored)' if self.mirrored else ''} / {self.weather} / seed {self.seed}"


def field_set(name: str, n: int, seed: int, mirror: bool = False, weather: str = "weather", polygons: float = 0.0,
              obstacles=(1, 3), radii=(20.0, 80.0)) -> FieldSet:
    """``n`` fields on the shipped mission ``name`` (:func:`berthjax.scenario_file.shipped_scenarios`)
    drawn as the robustness study draws them (module docstring), with its gains set to fly the
    gradient MPC.  ValueError (one line) for an unknown mission or weather."""
    names = shipped_scenarios()
    if name not in names:
        raise ValueError(f"unknown shipped mission {name!r} (shipped: {', '.join(sorted(names))})")
    if weather not in WEATHER:
        raise ValueError(f"unknown weather {weather!r} (one of {', '.join(WEATHER)})")
    spec = load_scenario(names[name])
    spec.circles = []
    spec.avoidance = "gmpc"
    if polygons > 0:
        spec.montecarlo = dict(spec.montecarlo, random_polygons=polygons)
    harbour = load_map(spec.map)
    if mirror:
        harbour = harbour.mirrored()
    prep = prepare(spec, harbour=harbour)
    opts = spec.planner.options(harbour, float(prep.ship.vessel.B))
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    rng = np.random.default_rng([seed, sum(map(ord, name)), int(mirror)])
    dist = distance_to_obstacles(harbour.free, harbour.resolution)
    fields = [draw_field(rng, harbour, prep.plan_points, prep.plan_points[0], goal, n_obstacles=tuple(obstacles),
                         polygon_fraction=polygons, radii=tuple(radii), land_distance=dist) for _ in range(n)]
    ok = np.array([passable(harbour, f, prep.start_pose, goal, opts) for f in fields], bool)
    return FieldSet(name, bool(mirror), weather, int(seed), prep, harbour, fields, ok, int(round(spec.duration / spec.dt)),
                    float(spec.dt))


def fly_gmpc(fs: FieldSet, index, overrides: dict | None = None) -> dict:
    """Fly the fields ``fs.fields[i]`` for i in ``index`` (repeats allowed) as one batch with the
    gradient MPC; ``overrides``: ``MissionGains.gmpc`` for the batch — each value a number or an
    array with one entry per mission.  Returns per-mission numpy arrays: ``status`` (outcome
    strings), ``berthed``, ``passable``, ``clearance_m`` (:func:`obstacle_clearance`),
    ``land_clearance_m`` (:func:`land_clearance`), ``detour_m`` (:func:`detours`), ``t_end_s`` (when
    the mission ended; the duration if it did not) and ``wall_s`` (the batch's)."""
    import time

    from .mission.mpc import run_batch

    index = [int(i) for i in index]
    prep = fs.prep
    worlds = [field_world(prep.world, fs.fields[i], WEATHER[fs.weather]) for i in index]
    wb = batch_world(worlds)
    n = len(worlds)
    gains = prep.gains.replace(gmpc=None if not overrides else {k: jnp.asarray(v, jnp.float32) for k, v in overrides.items()})
    x0 = expand(prep.x0, n)
    m0 = M.init_batch(prep.ship, wb, gains, x0, fs.n_total, int(prep.m0.phase), block=prep.spec.block)
    t0 = time.perf_counter()
    (x, m, _), recs, _log = run_batch(prep.ship, wb, gains, prep.params, x0, m0, fs.n_total, fs.dt, record=True,
                                      block=prep.spec.block)
    wall = time.perf_counter() - t0
    m = jax.device_get(m)
    status = np.array([M.outcome(v) for v in np.asarray(m.status)])
    t_end = np.asarray(m.t_end, float)
    t_end = np.where(t_end < 0, fs.n_total * fs.dt, t_end)
    return {"status": status, "berthed": status == "berthed", "passable": fs.passable[index],
            "clearance_m": obstacle_clearance(prep, worlds, recs), "land_clearance_m": land_clearance(prep, recs),
            "detour_m": detours(prep, recs), "t_end_s": t_end, "wall_s": wall}
