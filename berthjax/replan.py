"""Re-planning round sensed obstacles between scan segments, and the stop when no passage is left
(host side: numpy A*, one decision per mission per segment).

The mission's scan (:mod:`berthjax.mission`) knows the planned route and what its VPM senses
step by step; the VPM alone — a reactive potential field — cannot get a 294 m ship at harbour
speed round obstacles it meets late or in clusters (the thesis's Fig. 8.15 collisions; R ≈ 1500 m
at 4 m/s), nor can it decide that no way is left.  Between segments of the scan (every
``segment_s`` s) this module looks at what each mission's sensor has seen — the VPM's local
space (:func:`berthjax.vpm.local_space`: sensor range 1500 m, field of view ±45°, shadowing),
at the segment's end; what was seen once is remembered — and for every mission that has newly
sensed an obstacle in the way of its route (boundary within B/2 + the planner's margin +
``corridor_m`` of the route ahead) runs the global planner again (thesis ch. 4,
:func:`berthjax.planner.plan`, the mission's own options) from where the ship is, on the map with
every obstacle sensed so far burnt in as land (:func:`berthjax.obstacle_fields.burn_in`), each
grown by the first of ``inflations`` that still leaves a route.  The new route begins with
``lead_time_s`` of the ship's present heading (it cannot turn at once) and becomes the
mission's path (the path becomes a per-mission leaf of the batch; the projection restarts on it).

A route the planner finds is not yet one the ship can fly: A* knows the ship's beam, not its
turning circle at speed (R ≈ 1500 m at 4 m/s) nor its stopping distance.  So each new route is
checked ahead, ``horizon_s`` s in **the mission's own closed loop** — the same compiled step, on
the controllers' nominal model (no model error, no gusts), in a world that holds only the
obstacles sensed so far, with the targets' constant-velocity tracks — in this order: flown at
speed; flown with the speed capped at ``slow_speed`` (the cap goes once the obstacle is astern
and the check flies the rest at speed safely);
or a stop-and-go: brake with the heading held and the sway speed damped, hold with DP, plan again from standstill and go on
slowed (where that route is not safe slowed: one planned farther off the land by the first of
``resume_land_margin_m``'s margins that leaves a route, slowed, then at speed; then the first at speed).  The first that keeps the hull ``safe_clearance`` off land, obstacles and traffic is
taken (none: the one that keeps it farthest).  A ship that drifts more than ``drift_m`` off its
re-planned route near a known obstacle is decided on again, and so is one whose route, checked
again every ``recheck_every_s`` as it goes on (a receding horizon: the first check saw only
``horizon_s`` ahead), is now predicted to come closer than ``safe_clearance`` to anything.
Each check flies only the missions it checks (:func:`berthjax.lookahead.check_rows`; a mission's
rollout is bit-identical alone or in a batch), so its cost grows with the missions decided on,
not with the batch.

A paused ship turns on the spot before it goes where ``turn_on_spot_deg`` asks for it (off by
default): held by DP and with no safe way on from its heading, it turns onto its new route's
course about the hold point — the DP's heading set-point moved there, the turn itself checked
ahead like the rest ("turn", the hull swept round the hold point against everything sensed) — and
plans and is checked again from there.  A master of a fully actuated ship does this in a tight
spot; a ship that only ever leaves from its heading at the stop must get round a bend under way.
A paused ship held closer than ``safe_clearance`` to something (it braked short of an obstacle it
saw late, or the wind set it on) and with no safe way on first steps off from it (``step_off_m``,
on by default): the DP's position set-point moves that far straight away from the nearest thing,
the heading kept, the move checked ahead the same way; then it plans and is checked again from
there — every route from a hold 19 m off an obstacle, with the current setting the ship on it,
touches it as the ship gathers way.

When no inflation leaves a route at all, the mission is asked to stop
(:attr:`MissionState.stop`): it brakes, DP takes over below 0.3 m/s to hold it where it is, and
it ends ``stopped`` with the reason "passage blocked by obstacle k" (k 1-based: the newly sensed
obstacle nearest the route); a stop-and-go that finds no safe route within ``wait_s`` ends
``stopped`` too ("no safe way past obstacle k").

This is a discrete decision on the host, not differentiable; every segment's scan in between is,
as before.  :func:`berthjax.runner.replans` says which missions fly it by default (harbour
missions in transit with unforeseen obstacles or other ships); the others run the plain
segmented scan.  The parts: :mod:`berthjax.reroute` (routes round what was sensed) and
:mod:`berthjax.lookahead` (the predictive check).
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
from .lookahead import host, rollout
from .maps import HarbourMap
from .mission.types import STOP_HOLD_RADIUS
from .planner import PlannerOptions
from .reroute import (replan_route, route_distance, route_path, route_shape, sensed_field,
                      stack_paths)
from ._xp import wrap_angle
from .stop_and_go import lift_caps, resume as _resume, route_course
from .geometry import Circles, Polygons
from .vpm import VPMParams, local_space

__all__ = ["ReplanOptions", "ReplanLog", "run_batch", "sense", "replan_route", "route_course", "stop_reason_text"]


@dataclass(frozen=True)
class ReplanOptions:
    """inflations (m): each sensed obstacle is grown by these, in turn, until the planner finds a
    route (the last should be 0: then a route exists whenever the field leaves one for the
    planner's own margin); lead_time_s: the new route starts with this many seconds of the
    present heading at the present speed; corridor_m: an obstacle is in the way when its boundary
    comes within B/2 + planner margin + corridor_m of the route ahead; segment_s: how often the
    host looks (s); horizon_s, safe_clearance (m), slow_speed (m/s): the predictive check of a new
    route (module docstring); resume_speed (m/s), wait_s (s): a paused ship plans again once held
    below this speed, and stops for good when no safe route turned up within this time; drift_m,
    drift_range_m, drift_every_s: a ship more than drift_m off its re-planned route with a known
    obstacle within drift_range_m is decided on again (at most once per drift_every_s);
    lift_every_s: a slowed ship's cap goes once the obstacle it was slowed for is astern and the
    check flies the route from there at speed safely (the route was checked slowed; another
    obstacle may lie ahead), tried at most once per lift_every_s; recheck_every_s: a ship on a
    re-planned route has it checked again this often as it goes on (the check looks only horizon_s
    ahead), and is decided on again where the check now predicts contact; resume_land_margin_m (m,
    a number or a tuple tried in turn, like ``inflations``): a paused ship whose new route is not
    safe to fly slowed from the hold tries one planned this much farther off the land — the first
    of these margins that leaves a route (a ship paused in a narrow passage may leave room for
    40 m more and not 60) — slowed, then at speed, then its first route at speed;
    turn_on_spot_deg (deg, None = off, the default): a paused ship held by DP whose new route is not
    yet safe to fly from the hold, and whose route leaves more than this many degrees off its
    heading, first turns on the spot onto the route's course — the DP's heading set-point moves
    there (the reference model takes it round smoothly), where the check predicts that the turn
    itself, the hull swept round the hold point, keeps clear — then plans and is checked again from
    its new heading (once per pause; its wait_s starts again when the turn ends, or after wait_s
    when it does not end); turn_tolerance_deg: the turn has ended within this many degrees of its
    set-point, with the yaw rate below 0.002 rad/s; step_off_m (m, None = off): a paused ship held by
    DP closer than ``safe_clearance`` to something, with no safe way on, first steps off from the
    nearest thing this far — its DP position set-point moved straight away from it, the heading
    kept (a fully actuated ship sways or backs clear), where the check predicts the move itself
    safe — then plans and is checked again from there (once per pause; the move has ended within
    ``berthjax.mission.types.STOP_HOLD_RADIUS`` of its set-point and below ``resume_speed``, or after wait_s)."""

    inflations: tuple = (50.0, 30.0, 0.0)
    lead_time_s: float = 40.0
    corridor_m: float = 60.0
    segment_s: float = 30.0
    horizon_s: float = 420.0
    safe_clearance: float = 20.0
    slow_speed: float = 1.5
    resume_speed: float = 0.1
    wait_s: float = 900.0
    drift_m: float = 50.0
    drift_range_m: float = 800.0
    drift_every_s: float = 60.0
    lift_every_s: float = 60.0
    recheck_every_s: float = 240.0
    resume_land_margin_m: float | tuple = (60.0, 40.0, 20.0)
    traffic_cpa: float | None = None
    traffic_every_s: float = 120.0
    turn_on_spot_deg: float | None = None
    turn_tolerance_deg: float = 5.0
    step_off_m: float | None = 60.0

    def __post_init__(self):
        for name in ("segment_s", "horizon_s", "drift_every_s", "lift_every_s", "recheck_every_s", "traffic_every_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ReplanOptions.{name} must be a finite number of seconds > 0, got {v!r}")
        v = self.resume_land_margin_m
        vs = tuple(v) if isinstance(v, (tuple, list)) else (v,)
        if not vs or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0 for x in vs):
            raise ValueError(f"ReplanOptions.resume_land_margin_m must be a finite number of metres ≥ 0 or a non-empty tuple of them, "
                             f"got {v!r}")
        object.__setattr__(self, "resume_land_margin_m", tuple(float(x) for x in vs))
        v = self.step_off_m
        if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"ReplanOptions.step_off_m must be None or a finite number of metres > 0, got {v!r}")
        for name, lo, hi in (("turn_on_spot_deg", 0.0, 180.0), ("turn_tolerance_deg", 0.0, 90.0)):
            v = getattr(self, name)
            if v is None and name == "turn_on_spot_deg":
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo < v <= hi):
                raise ValueError(f"ReplanOptions.{name} must be a number of degrees in ({lo:g}, {hi:g}], got {v!r}")


@dataclass
class ReplanLog:
    """Per mission: the number of re-plans, the stop reason ('' = none), the route flown last
    ((M, 2) m), the seconds spent planning (all missions), and the number of stops asked for
    (stop-and-go pauses and final stops, each counted once when it began)."""

    replans: np.ndarray
    reasons: list
    routes: list
    plan_s: float = 0.0
    stops: np.ndarray | None = None


@jax.jit
def _sense_batch(vpm: VPMParams, eta, circles: Circles, polygons: Polygons | None):
    def one(e, c, p):
        vc = local_space(vpm, e[:2], e[2], c)
        vp = local_space(vpm, e[:2], e[2], p) if p is not None else jnp.zeros((0,), bool)
        return vc, vp

    if polygons is None or polygons.mask.shape[-1] == 0:
        return jax.vmap(lambda e, c: one(e, c, None))(eta, circles)
    return jax.vmap(one)(eta, circles, polygons)


def sense(vpm: VPMParams, eta, circles: Circles, polygons: Polygons | None):
    """((N, K), (N, P)) numpy masks of the obstacles each mission's sensor sees from pose η (N, 3):
    the VPM's local space (range, field of view about the heading, shadowing)."""
    vc, vp = _sense_batch(vpm, jnp.asarray(eta), circles, polygons)
    return np.asarray(vc), np.asarray(vp)


def run_batch(ship, world: M.MissionWorld, gains: M.MissionGains, params: M.MissionParams, x0, m0, n_total: int, dt: float,
              harbour: HarbourMap, goal, planner: PlannerOptions, options: ReplanOptions | None = None, ideal: bool = False,
              record: bool = False, block: int = M.BLOCK, progress: Callable[[float, float], None] | None = None, mesh=None,
              on_segment: Callable | None = None):
    """Run a batch of missions (world from :func:`berthjax.runner.batch_world`: one path, per-mission
    obstacles) to termination or ``n_total`` steps, re-planning round sensed obstacles and
    stopping where none is left (module docstring).

    ``mesh``: spread the blocks over devices (:func:`berthjax.mission.simulate_batch`);
    ``on_segment(steps_done, x, m)``: called after every segment (tracks, progress).

    Returns ((x, m, rep) final, records (a list of per-segment records, or None), ReplanLog)."""
    if gains.avoidance == "gmpc":
        raise ValueError("replan.run_batch: avoidance 'gmpc' decides between segments itself; fly it with berthjax.mission.mpc.run_batch")
    options = options or ReplanOptions()
    n = int(jax.tree_util.tree_leaves(x0)[0].shape[0])
    G = params.guidance_every
    seg = max(1, int(round(options.segment_s / dt)))
    seg = -(-seg // G) * G
    path0 = world.path
    n_pts, sigma, spacing = route_shape(path0, harbour)
    paths = [path0] * n
    world = world.replace(path=jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + a.shape), path0))
    axes = (None, M.WORLD_AXES.replace(path=0), None, None)
    c = jax.device_get(world.circles)
    has_p = world.polygons is not None and world.polygons.mask.shape[-1] > 0
    p = jax.device_get(world.polygons) if has_p else None
    K = c.mask.shape[-1]
    P = p.mask.shape[-1] if has_p else 0
    known_c = np.zeros((n, K), bool)
    known_p = np.zeros((n, P), bool)
    # polygons by their bounding circles for the "in the way" test
    if has_p:
        p_cen = np.array([[np.mean(v[vm], axis=0) if vm.any() else np.zeros(2) for v, vm in zip(vs, vms)]
                          for vs, vms in zip(p.vertices, p.vmask)])
        p_rad = np.array([[np.max(np.hypot(*(v[vm] - cc).T)) if vm.any() else 0.0 for v, vm, cc in zip(vs, vms, ccs)]
                          for vs, vms, ccs in zip(p.vertices, p.vmask, p_cen)])
    replans = np.zeros(n, int)
    stops = np.zeros(n, int)
    was_stopping = np.zeros(n, bool)
    slowed: dict = {}  # mission → the obstacle it was slowed for
    paused: dict = {}  # mission → (the obstacle it stopped for, steps done when it stopped)
    turning: dict = {}  # paused mission turning on the spot or stepping off → (its DP set-point (3,), steps done when it began, moved)
    turned: set = set()  # paused missions that have turned (or found the turn unsafe) in this pause
    stepped: set = set()  # … and that have stepped off (or found the move unsafe)
    last_look = np.full(n, -10**9)  # steps done at each mission's last decision
    last_tlook = np.full(n, -10**9)  # … and at its last traffic decision
    last_check = np.full(n, -10**9)  # … and when its route was last checked again (receding horizon)
    last_lift = np.full(n, -10**9)  # … and when its speed cap was last checked for lifting
    slowed_t: set = set()  # missions slowed for traffic
    recheck: set = set()  # missions with no route that carried on: plan again at the next look
    reasons = [""] * n
    routes = [np.asarray(path0.points)[: int(path0.n_valid)]] * n
    plan_s = 0.0
    half_b = 0.5 * float(ship.vessel.B)
    way = half_b + planner.safety_margin + options.corridor_m
    x, m, rep = x0, m0, None
    recs = [] if record else None
    done = 0
    first = True
    while True:  # look (sense, re-plan) before every segment, the first included; then scan the segment
        if not first:
            (x, m, rep), rec = M.simulate_batch(ship, world, gains, params, x, m, rep, n_steps=seg, dt=jnp.float32(dt), ideal=ideal,
                                                record=record, axes=axes, block=block, mesh=mesh)
            done += seg
            M.after_segment(done, x, m, rec, recs=recs, on_segment=on_segment, progress=progress, n_total=n_total, dt=dt)
        first = False
        mh = jax.tree_util.tree_map(host, m)
        stopping = np.asarray(mh.stop, bool)
        stops += stopping & ~was_stopping
        was_stopping = stopping
        running = (mh.status == M.RUNNING) & (mh.k < mh.k_stop)
        if done >= n_total or not running.any():
            break
        eta = host(x.eta)
        nu = host(x.nu)
        u = nu[:, 0]
        vc, vp = sense(gains.vpm, eta, world.circles, world.polygons if has_p else None)
        new_c, new_p = vc & ~known_c, (vp & ~known_p) if has_p else known_p
        known_c |= vc
        if has_p:
            known_p |= vp
        m, lifted = lift_caps(ship, world, gains, params, x, m, rep, slowed, last_lift, eta, c, p, K, p_cen if has_p else None, known_c,
                              known_p, has_p, options, seg, dt, ideal, axes, block, mesh, done)
        if lifted:
            mh = mh.replace(u_cap=host(m.u_cap))
        speed = np.hypot(nu[:, 0], nu[:, 1])
        r_now = nu[:, 2]
        for i in [i for i in turning if i not in paused or not running[i]]:
            del turning[i]
        for i, (target, t0, moved) in list(turning.items()):  # a turn on the spot (a step off) has ended: there and steady, or out of time
            err = abs(float(wrap_angle(float(eta[i, 2]) - target[2])))
            there = err <= math.radians(options.turn_tolerance_deg) and abs(float(r_now[i])) < 0.002
            if moved:
                there = there and math.hypot(*(eta[i, :2] - target[:2])) <= STOP_HOLD_RADIUS and speed[i] < options.resume_speed
            if there or (done - t0) * dt >= options.wait_s:
                del turning[i]
                paused[i] = (paused[i][0], done)  # the wait for a safe route starts again from the new pose
        held = [i for i in paused if running[i] and mh.dp_on[i] and speed[i] < options.resume_speed and i not in turning]
        if held:
            m = _resume(ship, world, gains, params, x, m, rep, held, paused, slowed, paths, routes, replans, reasons, known_c, known_p,
                        c, p, has_p, K, harbour, planner, goal, eta, options, seg, dt, ideal, axes, block, mesh, n_pts, sigma, spacing, done,
                        turning, turned, stop_reason_text, stepped, p_cen if has_p else None)
            world = world.replace(path=stack_paths(paths))
            mh = jax.tree_util.tree_map(host, m)
        if world.traffic is not None:
            m = _traffic_check(ship, world, gains, params, x, m, rep, mh, running, done, last_tlook, slowed_t, paused, known_c, known_p,
                               has_p, options, seg, dt, ideal, axes, block, mesh)
            mh = jax.tree_util.tree_map(host, m)
        # a ship well off its re-planned route near a known obstacle is decided on again (a route that
        # flew clear in the check can still be lost to weather the check did not see coming)
        drift = np.zeros(n, bool)
        for i in np.flatnonzero(running & ~mh.dp_on & ~mh.stop & (replans > 0)):
            if (done - last_look[i]) * dt < options.drift_every_s:
                continue
            pts_i = np.asarray(paths[i].points)[int(mh.idx[i]): int(paths[i].n_valid)]
            off = float(np.min(np.hypot(pts_i[:, 0] - eta[i, 0], pts_i[:, 1] - eta[i, 1]))) if len(pts_i) else 0.0
            kc = known_c[i] & c.mask[i]
            near = np.hypot(c.centres[i][:, 0] - eta[i, 0], c.centres[i][:, 1] - eta[i, 1]) - c.radii[i]
            if off > options.drift_m and np.any(kc & (near < options.drift_range_m)):
                drift[i] = True
        for i in list(recheck):
            recheck.discard(i)
            drift[i] = True
        # receding horizon: the check of a route looked horizon_s ahead, so a ship flying a re-planned
        # route is checked again every recheck_every_s as it goes on; one predicted to touch land, an
        # obstacle or traffic is decided on again, with every known obstacle counted as in its way
        forced: set = set()
        due = [i for i in np.flatnonzero(running & ~mh.dp_on & ~mh.stop & (replans > 0) & ~drift)
               if (done - max(last_look[i], last_check[i])) * dt >= options.recheck_every_s]
        if due:
            last_check[due] = done
            sc = rollout(ship, world, gains, params, x, m, rep, due, {i: (None, -1) for i in due}, "keep", known_c, known_p, has_p,
                         options, seg, dt, ideal, axes, block, mesh, new_path=False)
            forced = {i for i in due if sc[i] < 0.0}
            for i in forced:
                drift[i] = True
        act = running & ~mh.dp_on & ~mh.stop & (new_c.any(axis=1) | new_p.any(axis=1) | drift)
        if not act.any():
            continue
        stop, reason, obst, idx, e_int = (np.array(mh.stop), np.array(mh.stop_reason), np.array(mh.stop_obstacle),
                                          np.array(mh.idx), np.array(mh.e_int))
        planned_c, planned_p = np.array(mh.planned_c), np.array(mh.planned_p)
        u_cap = np.array(mh.u_cap)
        t0 = time.perf_counter()
        decided: dict = {}  # mission → (new path or None, index of the obstacle in the way nearest the route)
        for i in np.flatnonzero(act):
            pts_i = np.asarray(paths[i].points)
            nv = int(paths[i].n_valid)
            d_c = route_distance(pts_i, nv, int(idx[i]), c.centres[i], c.radii[i])
            fresh_c, fresh_p = (known_c[i], known_p[i]) if drift[i] else (new_c[i], new_p[i])
            if drift[i]:  # off the route: every known obstacle near the ship counts
                d_c = np.minimum(d_c, np.hypot(c.centres[i][:, 0] - eta[i, 0], c.centres[i][:, 1] - eta[i, 1]) - c.radii[i] - options.drift_range_m + way)
            in_way_c = fresh_c & c.mask[i] & ((d_c <= way) | (i in forced))
            in_way_p = np.zeros(P, bool)
            d_p = np.zeros(P)
            if has_p:
                d_p = route_distance(pts_i, nv, int(idx[i]), p_cen[i], p_rad[i])
                in_way_p = fresh_p & p.mask[i] & ((d_p <= way) | (i in forced))
            last_look[i] = done
            if not (in_way_c.any() or in_way_p.any()):
                continue
            cand = np.concatenate([np.where(in_way_c, d_c, np.inf), np.where(in_way_p, d_p, np.inf)])
            fld = sensed_field(c.centres[i], c.radii[i], known_c[i] & c.mask[i],
                         p.vertices[i] if has_p else [], p.vmask[i] if has_p else [], known_p[i] & p.mask[i] if has_p else [])
            route = replan_route(harbour, planner, fld, eta[i], float(u[i]), goal, options)
            decided[i] = (None if route is None else route_path(route, n_pts, sigma, spacing), int(np.argmin(cand)))
        plan_s += time.perf_counter() - t0
        if not decided:
            continue
        # the ship's own limits: each new route is flown ahead in the mission's own closed loop on the
        # nominal model, against what has been sensed; at speed, slowed, or a stop — the first that
        # keeps the hull ``safe_clearance`` off everything (else the one that keeps it farthest)
        with_route = [i for i, (pth, _) in decided.items() if pth is not None]
        choice: dict = {}
        best: dict = {}
        pending = list(with_route)
        for mode in ("route", "slow", "stop"):
            if not pending:
                break
            clr = rollout(ship, world, gains, params, x, m, rep, pending, decided, mode, known_c, known_p, has_p, options, seg, dt,
                           ideal, axes, block, mesh)
            for i in pending:
                if i not in best or clr[i] > best[i][1]:
                    best[i] = (mode, clr[i])
            choice.update({i: mode for i in pending if clr[i] >= 0.0})
            pending = [i for i in pending if i not in choice]
        choice.update({i: best[i][0] for i in pending})
        # no route at all: stop — unless the stop is predicted to end on the obstacle and carrying
        # on (the VPM steering) is predicted to do better; then carry on and plan again next look
        blocked = [i for i, (pth, _) in decided.items() if pth is None]
        if blocked:
            sc_stop = rollout(ship, world, gains, params, x, m, rep, blocked, decided, "stop", known_c, known_p, has_p, options, seg, dt,
                               ideal, axes, block, mesh, new_path=False)
            unsafe = [i for i in blocked if sc_stop[i] < 0.0]
            if unsafe:
                sc_keep = rollout(ship, world, gains, params, x, m, rep, unsafe, decided, "keep", known_c, known_p, has_p, options, seg,
                                   dt, ideal, axes, block, mesh, new_path=False)
                for i in unsafe:
                    if sc_keep[i] > sc_stop[i]:
                        choice[i] = "keep"
                        recheck.add(i)
        for i, (pth, k) in decided.items():
            mode = choice.get(i, "blocked")
            if mode in ("route", "slow"):
                paths[i] = pth
                routes[i] = np.asarray(pth.points)[: int(pth.n_valid)]
                idx[i], e_int[i] = 0, 0.0
                planned_c[i] = known_c[i] & c.mask[i]
                if has_p:
                    planned_p[i] = known_p[i] & p.mask[i]
                replans[i] += 1
                if mode == "slow":
                    u_cap[i] = options.slow_speed
                    slowed[i] = k
            elif mode == "keep":
                pass
            elif mode == "blocked":  # no route at all: the mission ends here, stopped
                stop[i], reason[i], obst[i] = True, M.STOP_BLOCKED, k
                reasons[i] = stop_reason_text(M.STOP_BLOCKED, k, K)
            else:  # a route, but not one to fly at this speed: stop, hold, and go on from standstill
                stop[i], reason[i], obst[i] = True, M.STOP_PAUSE, k
                paused[i] = (k, done)
        world = world.replace(path=stack_paths(paths))
        m = m.replace(stop=jnp.asarray(stop), stop_reason=jnp.asarray(reason, jnp.int32), stop_obstacle=jnp.asarray(obst, jnp.int32),
                      idx=jnp.asarray(idx, jnp.int32), e_int=jnp.asarray(e_int, m.e_int.dtype), planned_c=jnp.asarray(planned_c),
                      planned_p=jnp.asarray(planned_p), u_cap=jnp.asarray(u_cap, m.u_cap.dtype))
    return (x, m, rep), recs, ReplanLog(replans, reasons, routes, plan_s, stops)


def _traffic_check(ship, world, gains, params, x, m, rep, mh, running, done, last_tlook, slowed_t, paused, known_c, known_p, has_p,
                   options, seg, dt, ideal, axes, block, mesh):
    """Traffic (Rule 8(e), slacken speed or stop to avoid a collision or allow more time): a mission
    engaged with a target is flown ahead as it is; if the check does not keep one ship length hull
    to hull (and the clearance to everything else), slowed; else it stops and waits (stop-and-go,
    :func:`_resume`).  A slowed mission gets its speed back once no target is engaged."""
    eng = np.any(np.asarray(mh.traffic.engaged), axis=-1)
    cap = np.array(mh.u_cap)
    free = [i for i in slowed_t if not eng[i]]
    for i in free:
        cap[i] = np.inf
        slowed_t.discard(i)
    due = running & ~mh.dp_on & ~mh.stop & eng & ((done - last_tlook) * dt >= options.traffic_every_s)
    ids = [int(i) for i in np.flatnonzero(due)]
    stop, reason, obst = np.array(mh.stop), np.array(mh.stop_reason), np.array(mh.stop_obstacle)
    if ids:
        last_tlook[ids] = done
        dec = {i: (None, -1) for i in ids}
        pending = [i for i in ids if i not in slowed_t]
        if pending:
            sc = rollout(ship, world, gains, params, x, m, rep, pending, dec, "keep", known_c, known_p, has_p, options, seg, dt, ideal,
                          axes, block, mesh, new_path=False)
            pending = [i for i in pending if sc[i] < 0.0]
        pending += [i for i in ids if i in slowed_t]
        if pending:
            sc = rollout(ship, world, gains, params, x, m, rep, pending, dec, "slow", known_c, known_p, has_p, options, seg, dt, ideal,
                          axes, block, mesh, new_path=False)
            for i in pending:
                if sc[i] >= 0.0:
                    cap[i] = options.slow_speed
                    slowed_t.add(i)
                else:  # stop and wait for the traffic to clear
                    stop[i], reason[i], obst[i] = True, M.STOP_PAUSE, -1
                    paused[i] = (-1, done)
                    slowed_t.discard(i)
    return m.replace(u_cap=jnp.asarray(cap, m.u_cap.dtype), stop=jnp.asarray(stop), stop_reason=jnp.asarray(reason, jnp.int32),
                     stop_obstacle=jnp.asarray(obst, jnp.int32))


def stop_reason_text(reason: int, obstacle: int, n_circles: int) -> str:
    """The one-line reason of a stop (:data:`berthjax.mission.STOP_REASONS`): obstacles numbered from
    1, circles first, then polygons as P1, P2, …"""
    if reason == M.STOP_TRAFFIC:
        return M.STOP_REASONS[reason].format(k=f"{ReplanOptions().wait_s:.0f}")
    k = obstacle + 1 if obstacle < n_circles else f"P{obstacle - n_circles + 1}"
    return M.STOP_REASONS[reason].format(k=k)


