"""Host side of a mission: scenario → plan (numpy A*) → world pytree → segmented scan → metrics.

:func:`prepare` does everything that happens once before the scan (loading
the map, planning to P_b^i, building the land field and the padded obstacle
arrays); :func:`run_mission` then advances :func:`berthjax.mission.simulate_mission`
in fixed-length segments (one compiled function), stops as soon as the
mission has terminated, and turns the final state and the record into the
``result.json`` metrics.  Segments only change when the host looks: the
trajectory is identical to a single scan over the whole duration.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import mission as M
from .environment import Environment
from .land import hull_perimeter_body, land_field, open_water
from .maps import HarbourMap, Pose, load_map
from .metrics import result_metrics  # result.json's metrics (re-exported: runner.result_metrics)
from .path import make_path
from .planner import PlannerOptions, PlanError, approach_point, plan
from .scenario_file import MAX_CIRCLES, MAX_POLYGONS, MissionSpec, ScenarioError  # the file's bounds are the mission's slots
from .simulate import PlantState, Ship
from .thrusters import ThrusterState
from .mission import traffic_clearance  # the hull-to-hull clearance the mission's collision check uses
from .traffic import Targets
from .uncertainty import Gusts, ModelError
from .geometry import Circles, Polygons

__all__ = ["Prepared", "prepare", "run_mission", "replans", "has_unforeseen_obstacles", "mission_values", "stack_values", "apply_values", "result_metrics", "expand", "batch_world", "MAX_CIRCLES", "MAX_POLYGONS"]

DEFAULT_GUST_PHASES_DEG = [round((137.50776405 * k) % 360.0, 6) for k in range(8)]
"""Gust phases when a scenario gives ``gust_std`` but no phases (golden-angle spread: no common peak)."""


@dataclass
class Prepared:
    """Everything the scan needs, plus what the figures need (map, plan)."""

    spec: MissionSpec
    ship: Ship
    world: M.MissionWorld
    gains: M.MissionGains
    params: M.MissionParams
    x0: PlantState
    m0: M.MissionState
    harbour: HarbourMap | None
    plan_points: np.ndarray
    berth_initial: np.ndarray
    berth_final: np.ndarray
    quay_side: float  # +1: the quay lies to starboard of the berth heading, −1 to port
    berth_gap: float  # hull clearance to land (or obstacles) at P_b^f (m): the fender gap
    plan_seconds: float
    start_pose: Pose | None = None  # the nominal start (before [start_offset]) the plan begins at


def _pose_from(spec_pose: dict | None, default: Pose | None, what: str, where: str, speed: bool) -> Pose:
    if spec_pose is None:
        if default is None:
            raise ScenarioError(f"{where}: no [{what}] given and the map has none")
        return default
    base = default or Pose(0.0, 0.0, 0.0, 0.0)
    return Pose(spec_pose.get("north", base.north), spec_pose.get("east", base.east),
                spec_pose.get("heading_deg", base.heading_deg), spec_pose.get("speed", base.speed if speed else 0.0))


def _obstacles(spec: MissionSpec) -> dict:
    if len(spec.circles) > MAX_CIRCLES:
        raise ScenarioError(f"{spec.path}: at most {MAX_CIRCLES} circular obstacles, got {len(spec.circles)}")
    if len(spec.polygons) > MAX_POLYGONS:
        raise ScenarioError(f"{spec.path}: at most {MAX_POLYGONS} polygon obstacles, got {len(spec.polygons)}")
    K = MAX_CIRCLES
    cen = np.zeros((K, 2), np.float32)
    rad = np.ones(K, np.float32)
    mask = np.zeros(K, bool)
    for i, (n, e, r) in enumerate(spec.circles):
        cen[i], rad[i], mask[i] = (n, e), r, True
    cen[len(spec.circles):] = 1e7  # far away, masked out
    # the layout of geometry.Polygons.from_lists, built in numpy (this runs once per Monte-Carlo sample)
    # no polygon slots at all when the scenario has none: the mission step then traces no polygon
    # geometry (a static shape; every sample of a Monte-Carlo study shares its scenario's count)
    # (a Monte-Carlo table drawing random polygons has slots whether or not a sample drew one)
    n_poly = MAX_POLYGONS if (spec.polygons or spec.montecarlo.get("random_polygons", 0) > 0) else 0
    V = max([8] + [len(p) for p in spec.polygons])
    verts = np.zeros((n_poly, V, 2), np.float32)
    vm = np.zeros((n_poly, V), bool)
    for i, poly in enumerate(spec.polygons):
        a = np.asarray(poly, np.float32)
        verts[i, : len(a)] = a
        verts[i, len(a):] = a[-1]
        vm[i, : len(a)] = True
    pmask = np.arange(n_poly) < len(spec.polygons)
    return {"circle_centres": cen, "circle_radii": rad, "circle_mask": mask, "poly_vertices": verts, "poly_vertex_mask": vm,
            "poly_mask": pmask}


def mission_values(spec: MissionSpec, start: Pose) -> dict[str, np.ndarray]:
    """The per-mission numbers of a scenario — weather, gusts, model error, obstacles, initial
    state — as float32/bool numpy arrays, converted exactly as the world and the initial state
    hold them.  :func:`prepare` and the Monte-Carlo sampler both go through here, which is what
    makes a sample written out as a scenario file replay bit for bit."""
    where = spec.path
    env = spec.environment  # typed tables, validated when they were made (berthjax.scenario_tables)
    phases = env.get("gust_phases_deg", DEFAULT_GUST_PHASES_DEG)
    off = spec.start_offset
    speed0 = (start.speed if spec.start_phase == "transit" else 0.0) + off.get("speed", 0.0)
    if speed0 < 0:
        raise ScenarioError(f"{where}: start speed + start_offset.speed is negative ({speed0:.2f} m/s)")
    f = np.float32
    vals = {
        "current_speed": f(float(env.get("current_speed", 0.0))),
        "current_towards": f(math.radians(env.get("current_towards_deg", 0.0))),
        "wind_speed": f(float(env.get("wind_speed", 0.0))),
        "wind_towards": f(math.radians(env.get("wind_from_deg", 0.0)) + math.pi),
        "gust_std": f(float(env.get("gust_std", 0.0))),
        "gust_phase": np.array([math.radians(p) for p in phases], np.float32),
        "model": np.array(spec.model.factors(), np.float32),
        "eta0": np.array([start.north + off.get("north", 0.0), start.east + off.get("east", 0.0),
                          math.radians(start.heading_deg + off.get("heading_deg", 0.0))], np.float32),
        "u0": f(speed0),
    }
    vals.update(_obstacles(spec))
    return vals


def stack_values(values: list[dict]) -> dict[str, np.ndarray]:
    """A batch (leading axis) of :func:`mission_values` dicts."""
    return {k: np.stack([v[k] for v in values]) for k in values[0]}


def apply_values(world: M.MissionWorld, vals: dict) -> tuple[M.MissionWorld, PlantState]:
    """The world with its per-mission leaves set from ``vals`` (one mission, or a stacked batch with
    the berth poses broadcast along), and the initial plant state."""
    a = {k: jnp.asarray(v) for k, v in vals.items()}
    env = Environment(a["current_speed"], a["current_towards"], a["wind_speed"], a["wind_towards"])
    mdl = ModelError(*(a["model"][..., i] for i in range(4)))
    eta = a["eta0"]
    world = world.replace(env=env, gusts=Gusts(a["gust_std"], a["gust_phase"]), model=mdl,
                          circles=Circles(a["circle_centres"], a["circle_radii"], a["circle_mask"]),
                          polygons=Polygons(a["poly_vertices"], a["poly_vertex_mask"], a["poly_mask"]))
    z = jnp.zeros_like(a["u0"])
    nu = jnp.stack([a["u0"], z, z], axis=-1)
    thr = ThrusterState.zero(jnp.float32)
    if eta.ndim == 2:
        n = eta.shape[0]
        thr = jax.tree_util.tree_map(lambda t: jnp.broadcast_to(t, (n,) + t.shape), thr)
        world = world.replace(berth_initial=jnp.broadcast_to(world.berth_initial[-3:], (n, 3)),
                              berth_final=jnp.broadcast_to(world.berth_final[-3:], (n, 3)))
    return world, PlantState(eta, nu, thr)


MAX_OPEN_WATER_M = 100_000.0
"""The longest open-water mission leg (m): the straight path is sampled every 10 m."""


def prepare(spec: MissionSpec, ship: Ship | None = None, gains: M.MissionGains | None = None,
            params: M.MissionParams | None = None, harbour: HarbourMap | None = None) -> Prepared:
    """Load the map (or use ``harbour``), plan, and build the world.  Raises ScenarioError / MapError /
    PlanError with one line."""
    ship = spec.build_ship() if ship is None else ship
    gains = M.MissionGains.default(ship) if gains is None else gains
    if spec.avoidance != "harbour":  # the scenario's avoidance method (MissionGains.avoidance)
        gains = gains.replace(avoidance=spec.avoidance)
    params = spec.mission.apply(M.MissionParams.for_ship(ship)) if params is None else params
    if harbour is None:
        harbour = load_map(spec.map) if spec.map is not None else None
    where = spec.path
    start = _pose_from(spec.start, harbour.start if harbour else None, "start", where, speed=True)
    berth = _pose_from(spec.berth, harbour.berth if harbour else None, "berth", where, speed=False)
    vals = mission_values(spec, start)
    L, B = float(ship.vessel.L), float(ship.vessel.B)
    psi_b = math.radians(berth.heading_deg)
    t0 = time.perf_counter()
    if harbour is not None:
        for what, pose in (("start", start), ("berth", berth)):
            if not harbour.inside(pose.north, pose.east):
                raise ScenarioError(f"{where}: {what} ({pose.north:.6g}, {pose.east:.6g}) is outside the map {harbour.path}")
            if not harbour.is_free(pose.north, pose.east):
                raise ScenarioError(f"{where}: {what} ({pose.north:.6g}, {pose.east:.6g}) is on land in {harbour.path}")
        land = land_field(harbour.free, harbour.resolution, harbour.origin)
        try:
            opts = spec.planner.options(harbour, float(ship.vessel.B))
        except TypeError as e:
            raise ScenarioError(f"{where}: [planner]: {e}") from None
        try:
            goal = approach_point(harbour, berth, opts.approach_distance)
        except PlanError as e:
            raise ScenarioError(f"{where}: berth: {e}") from None
        if spec.start_phase == "transit":
            res = plan(harbour, start, goal, opts)
            n = int(res.mask.sum())
            pts = res.path[:n]
        else:
            pts = np.array([[start.north, start.east], [berth.north, berth.east]])
    else:
        land = open_water()
        d = float(spec.planner.get("approach_distance", PlannerOptions().approach_distance))
        # open water: P_b^i on the side of the berth facing the start
        side = 1.0 if (-(start.north - berth.north) * math.sin(psi_b) + (start.east - berth.east) * math.cos(psi_b)) >= 0 else -1.0
        goal = (berth.north + side * d * math.cos(psi_b + math.pi / 2), berth.east + side * d * math.sin(psi_b + math.pi / 2))
        if spec.start_phase == "transit":
            length = math.hypot(goal[0] - start.north, goal[1] - start.east)
            if length > MAX_OPEN_WATER_M:
                raise ScenarioError(f"{where}: the start is {length:.3g} m from the berth's approach point; open-water "
                                    f"missions plan at most {MAX_OPEN_WATER_M / 1000:.0f} km (10 m spacing)")
            k = max(2, int(length / 10.0) + 1)
            pts = np.column_stack([np.linspace(start.north, goal[0], k), np.linspace(start.east, goal[1], k)])
        else:
            pts = np.array([[start.north, start.east], [berth.north, berth.east]])
    plan_s = time.perf_counter() - t0
    if len(pts) < 2 or float(np.hypot(*(pts[-1] - pts[0]))) < 1e-6:
        pts = np.array([pts[0], pts[0] + 10.0 * np.array([math.cos(psi_b), math.sin(psi_b)])])
    # padded to a power of two (≥ 256 points): missions of similar length share one compiled program
    n_pts = max(256, 1 << (len(pts) - 1).bit_length())
    path = make_path(pts, sigma_m=max(50.0, 2.0 * (harbour.resolution if harbour else 10.0)), n_max=n_pts)
    b_f = np.array([berth.north, berth.east, psi_b], np.float32)
    b_i = np.array([goal[0], goal[1], psi_b], np.float32)
    # the quay is on the side of P_b^f away from P_b^i
    rel = b_f[:2] - b_i[:2]
    quay_side = 1.0 if (-rel[0] * math.sin(psi_b) + rel[1] * math.cos(psi_b)) >= 0 else -1.0
    world = M.MissionWorld(path=path, circles=None, polygons=None, land=land, berth_initial=jnp.asarray(b_i),
                           berth_final=jnp.asarray(b_f), env=None, perimeter=jnp.asarray(hull_perimeter_body(L, B)),
                           model=None, gusts=None, traffic=Targets.from_lists(spec.traffic) if spec.traffic else None)
    world, x0 = apply_values(world, vals)
    phase = M.TRANSIT if spec.start_phase == "transit" else M.BERTH
    m0 = _init_jit(ship, world, gains, x0, phase, int(round(spec.duration / spec.dt)))
    gap = float(_clearance_jit(ship, world, world.berth_final))
    if gap < 0:
        what, land = _contact(ship, world, world.berth_final, spec)
        raise ScenarioError(f"{where}: the hull at the berth ({berth.north:.6g}, {berth.east:.6g}, {berth.heading_deg:.0f}°) "
                            f"overlaps {what}; move {'the berth seaward' if land else 'the obstacle'}")
    c0 = float(_clearance_jit(ship, world, x0.eta))
    if c0 < 0:
        raise ScenarioError(f"{where}: the ship's hull at the start ({start.north:.6g}, {start.east:.6g}) overlaps "
                            f"{_contact(ship, world, x0.eta, spec)[0]}")
    if world.traffic is not None:
        c_tr = float(_traffic_clearance_jit(ship, world, x0.eta, jnp.float32(0.0)))
        if c_tr < 0:
            raise ScenarioError(f"{where}: a [[traffic]] ship's hull overlaps the own ship's at the start")
    return Prepared(spec, ship, world, gains, params, x0, m0, harbour, np.asarray(pts, float), b_i, b_f, quay_side, gap, plan_s, start)


_clearance_jit = jax.jit(M.clearance)
_parts_jit = jax.jit(M.clearance_parts)
_traffic_clearance_jit = jax.jit(traffic_clearance)


def _contact(ship: Ship, world: M.MissionWorld, eta, spec: MissionSpec) -> tuple[str, bool]:
    """(what a hull at η overlaps and by how much, whether it is land): 'land by 3.2 m',
    'the circular obstacle at (3722, 3300) by 40 m'."""
    c_land, c_circ, c_poly = (np.asarray(a, float) for a in _parts_jit(ship, world, eta))
    worst = [("land", float(c_land))]
    worst += [(f"the circular obstacle at ({n:.6g}, {e:.6g})", float(c_circ[i])) for i, (n, e, _) in enumerate(spec.circles)]
    worst += [(f"the polygon obstacle at ({np.mean([p[0] for p in pts]):.6g}, {np.mean([p[1] for p in pts]):.6g})", float(c_poly[i]))
              for i, pts in enumerate(spec.polygons) if i < c_poly.size]
    what, c = min(worst, key=lambda wc: wc[1])
    return f"{what} by {-c:.1f} m", what == "land"
_init_jit = jax.jit(M.mission_init, static_argnums=(4, 5))


def expand(tree, n: int = 1):
    """A batch of ``n`` copies (leading axis) of a pytree."""
    return jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + jnp.shape(a)), tree)


def batch_world(worlds: list) -> M.MissionWorld:
    """Stack the per-mission leaves of worlds that share path, land and hull (``mission.WORLD_AXES``)."""
    w0 = worlds[0]
    st = lambda *a: jnp.stack(a)  # noqa: E731
    return w0.replace(circles=jax.tree_util.tree_map(st, *[w.circles for w in worlds]),
                      polygons=jax.tree_util.tree_map(st, *[w.polygons for w in worlds]),
                      berth_initial=jnp.stack([w.berth_initial for w in worlds]),
                      berth_final=jnp.stack([w.berth_final for w in worlds]),
                      env=jax.tree_util.tree_map(lambda *a: jnp.stack([jnp.asarray(x, jnp.float32) for x in a]),
                                                 *[w.env for w in worlds]),
                      model=jax.tree_util.tree_map(st, *[w.model for w in worlds]),
                      gusts=jax.tree_util.tree_map(st, *[w.gusts for w in worlds]))


def _concat(records):
    return jax.tree_util.tree_map(lambda *a: np.concatenate(a, axis=0), *records)


def has_unforeseen_obstacles(prep: Prepared) -> bool:
    """Whether the prepared mission's world holds obstacles the planner did not know about."""
    w = prep.world
    return bool(np.any(np.asarray(w.circles.mask))) or (w.polygons is not None and bool(np.any(np.asarray(w.polygons.mask))))


def replans(prep: Prepared) -> bool:
    """Whether :func:`run_mission` re-plans by default (:mod:`berthjax.replan`): a harbour mission in
    transit with unforeseen obstacles or other ships."""
    return prep.harbour is not None and prep.spec.start_phase == "transit" and (
        has_unforeseen_obstacles(prep) or prep.world.traffic is not None)


def run_mission(prep: Prepared, ideal: bool | None = None, segment_s: float = 100.0, record: bool = True,
                progress: Callable[[float, float, str], None] | None = None, replan: bool | None = None,
                mpc_options=None) -> dict:
    """Run the prepared mission to termination or ``duration``; returns metrics + ``trajectory``.

    ``replan`` (default :func:`replans`): re-plan round sensed obstacles between segments and stop
    where no passage is left (:mod:`berthjax.replan`); False flies the mission's VPM alone.  A
    mission whose avoidance is ``"gmpc"`` flies the gradient MPC (:mod:`berthjax.mission.mpc`,
    a decision every 30 s) with ``mpc_options`` (:class:`~berthjax.mission.mpc.MPCOptions`;
    default: no re-planning; :meth:`~berthjax.mission.mpc.MPCOptions.checked`: with checked routes,
    which needs the harbour map)."""
    spec = prep.spec
    ideal = (not spec.thrust_allocation) if ideal is None else ideal
    dt = float(spec.dt)
    n_total = int(round(spec.duration / dt))
    if prep.gains.avoidance == "gmpc":  # the gradient MPC decides between segments (berthjax.mission.mpc); no re-planning
        return _run_mpc(prep, ideal, record, progress, n_total, dt, mpc_options)
    if mpc_options is not None:
        raise ValueError(f"{prep.spec.path}: MPC options apply to a mission whose avoidance is 'gmpc', not {prep.gains.avoidance!r}")
    if replan is None:
        replan = replans(prep)
    if replan:
        return _run_replanning(prep, ideal, record, progress, n_total, dt)
    seg = max(1, int(round(segment_s / dt)))  # fixed, not min(n_total, ·): one compiled segment for every duration
    G = prep.params.guidance_every
    seg = -(-seg // G) * G  # whole guidance periods (steps past the end are frozen: k_stop)
    # one mission = a batch of one, through the same blocked program as any batch (bit-identical)
    world1 = batch_world([prep.world])
    x0 = expand(prep.x0)
    m0 = M.init_batch(prep.ship, world1, prep.gains, x0, n_total, int(prep.m0.phase), block=spec.block)
    carry = (x0, m0, None)
    guidance = M.needs_guidance(m0)  # a mission that starts in DP never computes path following
    recs = []
    t_wall = time.perf_counter()
    done_steps = 0
    while done_steps < n_total:
        (x, m, rep), rec = M.simulate_batch(prep.ship, world1, prep.gains, prep.params, carry[0], carry[1], carry[2],
                                            n_steps=seg, dt=jnp.float32(dt), ideal=ideal, record=record, block=spec.block,
                                            guidance=guidance)
        carry = (x, m, rep)
        if record:
            recs.append(jax.device_get(jax.tree_util.tree_map(lambda a: a[0], rec)))
        done_steps += seg
        status = int(m.status[0])
        if progress is not None:
            progress(min(done_steps, n_total) * dt, n_total * dt, M.PHASES[int(m.phase[0])])
        if status != M.RUNNING:
            break
    wall = time.perf_counter() - t_wall
    x, m = jax.device_get(jax.tree_util.tree_map(lambda a: a[0], (carry[0], carry[1])))
    traj = None
    if record:
        r = _concat(recs)
        keep = min(len(r.t), n_total)
        if int(m.status) != M.RUNNING:
            keep = min(keep, int(round(float(m.t_end) / dt)))
        r = jax.tree_util.tree_map(lambda a: a[:keep], r)
        traj = r
    out = result_metrics(prep, m, x, n_total * dt)
    out["replans"] = 0
    out["wall_time_s"] = wall
    out["thrust_allocation"] = not ideal
    out["trajectory"] = traj
    return out


def _first_mission_track(recs, m, n_total: int, dt: float):
    """The per-segment records of a batch of one joined into the mission's track, cut where it ended."""
    r = _concat([jax.tree_util.tree_map(lambda a: a[0], rec) for rec in recs])
    keep = min(len(r.t), n_total)
    if int(m.status) != M.RUNNING:
        keep = min(keep, int(round(float(m.t_end) / dt)))
    return jax.tree_util.tree_map(lambda a: a[:keep], r)


def _run_mpc(prep: Prepared, ideal: bool, record: bool, progress, n_total: int, dt: float, options=None) -> dict:
    """:func:`run_mission` through :func:`berthjax.mission.mpc.run_batch` (a batch of one)."""
    from .mission.mpc import run_batch

    spec = prep.spec
    replan = None
    if options is not None and (options.replan_after_s is not None or options.check_handback or options.plan_first):
        if prep.harbour is None:
            raise ValueError(f"{spec.path}: the gradient MPC's checked routes need a harbour map")
        replan = (prep.harbour, (float(prep.berth_initial[0]), float(prep.berth_initial[1])),
                  spec.planner.options(prep.harbour, float(prep.ship.vessel.B)))
    world1 = batch_world([prep.world])
    x0 = expand(prep.x0)
    m0 = M.init_batch(prep.ship, world1, prep.gains, x0, n_total, int(prep.m0.phase), block=spec.block)
    prog = None
    if progress is not None:
        prog = lambda t, total: progress(t, total, "")  # noqa: E731
    t_wall = time.perf_counter()
    (x, m, _), recs, log = run_batch(prep.ship, world1, prep.gains, prep.params, x0, m0, n_total, dt, options, record=record,
                                     progress=prog, ideal=ideal, block=spec.block, replan=replan)
    wall = time.perf_counter() - t_wall
    x, m = jax.device_get(jax.tree_util.tree_map(lambda a: a[0], (x, m)))
    traj = _first_mission_track(recs, m, n_total, dt) if record else None
    out = result_metrics(prep, m, x, n_total * dt)
    out["replans"] = 0
    out["mpc_decisions"] = int(log.decisions[0])
    out["mpc_engaged_decisions"] = int(log.engaged[0])
    out["mpc_solve_s"] = log.solve_s
    if replan is not None:  # the routes A* gave it: pauses re-planned, hand-backs and engagements replaced
        out["mpc_replans"] = int(log.replans[0])
        out["mpc_handback_routes"] = int(log.handbacks[0])
        out["mpc_planned_first"] = int(log.planned_first[0])
    out["wall_time_s"] = wall
    out["thrust_allocation"] = not ideal
    out["trajectory"] = traj
    return out


def _run_replanning(prep: Prepared, ideal: bool, record: bool, progress, n_total: int, dt: float) -> dict:
    """:func:`run_mission` through :func:`berthjax.replan.run_batch` (a batch of one)."""
    from .replan import run_batch

    if prep.harbour is None:
        raise ValueError(f"{prep.spec.path}: re-planning needs a harbour map")
    spec = prep.spec
    opts = spec.planner.options(prep.harbour, float(prep.ship.vessel.B))
    world1 = batch_world([prep.world])
    x0 = expand(prep.x0)
    m0 = M.init_batch(prep.ship, world1, prep.gains, x0, n_total, int(prep.m0.phase), block=spec.block)
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    prog = None
    if progress is not None:
        prog = lambda t, total: progress(t, total, "")  # noqa: E731
    t_wall = time.perf_counter()
    (x, m, _), recs, log = run_batch(prep.ship, world1, prep.gains, prep.params, x0, m0, n_total, dt, prep.harbour, goal, opts,
                                     ideal=ideal, record=record, block=spec.block, progress=prog)
    wall = time.perf_counter() - t_wall
    x, m = jax.device_get(jax.tree_util.tree_map(lambda a: a[0], (x, m)))
    traj = _first_mission_track(recs, m, n_total, dt) if record else None
    out = result_metrics(prep, m, x, n_total * dt)
    out["replans"] = int(log.replans[0])
    out["replan_s"] = log.plan_s
    out["wall_time_s"] = wall
    out["thrust_allocation"] = not ideal
    out["trajectory"] = traj
    out["route"] = log.routes[0]
    return out
