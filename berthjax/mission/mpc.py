"""The gradient MPC in the mission (``MissionGains.avoidance = "gmpc"``): a decision every segment
for every mission of a batch — one jitted, vmapped program (:func:`decide`) — held by the scan in
:attr:`MissionState.mpc` (:func:`berthjax.mission.guidance._mpc_guidance` flies it).

Per decision and mission: the ship's pose and speed, the path segment, the speed set-point of the
mission's profile, the unforeseen obstacles sensed so far (the VPM's local space — range, field of
view, shadowing — remembered once seen, :func:`berthjax.replan.sense`), land and the traffic now
make a :class:`berthjax.gradient_mpc.Problem`; :func:`berthjax.gradient_mpc.plan` (or the sampling
version, :func:`~berthjax.gradient_mpc.sample_plan`) gives the schedule, whose first piece is held
until the next decision.

**Engagement.** The MPC is in command while the nominal schedule (no offset, full speed) is
predicted to bring the hull within reach of a sensed obstacle or a target — its obstacle and
traffic barriers above ``ENGAGE`` (≈ one sample inside d_safe) — and stays in command until they
fall below ``RELEASE`` (a hysteresis: ≈ 60 m clear of obstacles at every sample); otherwise the
mission's LOS and speed profile fly, exactly as with no obstacle, and the SB-MPC takes the
traffic as it does under the VPM.  While the nominal schedule's traffic barrier is above
``RELEASE`` the own ship counts as giving way (a turn to port costs: Rules 14–17, soft so that
land can overrule it, Rule 8(e)).  Land alone does not engage it (the planned path keeps off
land already); land is in the cost whenever it is engaged.

**Pause and stop.** A mission whose MPC, in command for a sensed obstacle and with no target near,
chooses a propulsion factor below ``STOP_FACTOR`` and is slower than
:data:`~berthjax.mission.types.STOP_HOLD_SPEED` over ground or through the water (a ship slowed to
the current's speed would otherwise drift on with it) pauses: DP holds it where it is (the
mission's stop, reason :data:`~berthjax.mission.types.STOP_PAUSE`).  Asked earlier, the mission's
stop would brake it straight on, its heading held — measured worse: the MPC brakes while it turns.  The MPC goes on deciding from the hold —
its prediction turns a ship at rest, as its course law does (the heading standing in for the
course) — and its first choice of way (factor ≥ ``RESUME_FACTOR``) resumes path following from
there.  A pause of ``PAUSE_S`` without one is the mission's stop: it ends ``stopped``, reason
"passage blocked by obstacle k" (k the nearest sensed obstacle).  For traffic the
MPC's slow or stopped schedule is a wait: it lasts while the target is near and the mission goes on
when it has passed.

**Checked routes** (:attr:`MPCOptions.replan_after_s`, :attr:`~MPCOptions.check_handback`,
:attr:`~MPCOptions.plan_first`; off by default, :meth:`MPCOptions.checked` all three; they need
``replan`` given to :func:`run_batch`).  A pause that has lasted ``replan_after_s``, a hand-back
predicted to touch, and an engagement for a sensed obstacle are handed to A* routes checked ahead
in the mission's closed loop (:mod:`berthjax.mission.mpc_routes`).  An obstacle a re-planned route
goes round engages the MPC only as the last resort — within
``MissionParams.vpm_planned_clearance`` of the hull, as it engages the VPM; a newly sensed
obstacle engages it as always.  Without the options nothing is marked, the path stays one shared
leaf, and the loop is the one every gradient-MPC number before them was measured with.

Not differentiable across decisions (each decision is a solve; the scan between them is), and the
whole mission is not tuned through it here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import gradient_mpc as G
from ..environment import current_body
from ..path import project
from ..simulate import PlantState, Ship
from ..vessel import current_ned
from .batch import WORLD_AXES, after_segment, simulate_batch
from .mpc_routes import Pauses, Routes, Stops
from .speed import speed_setpoint, _path_end
from .types import MPCCommand, MissionGains, MissionParams, MissionState, MissionWorld, RUNNING, STOP_HOLD_SPEED, _has_polygons

__all__ = ["MPCOptions", "MPCLog", "problem", "decide", "run_batch", "ENGAGE", "RELEASE", "STOP_FACTOR", "PAUSE_S", "RESUME_FACTOR"]

PAUSE_S = 300.0  # s: a pause without a way on this long is the mission's stop
RESUME_FACTOR = 0.5  # the MPC's propulsion factor that ends a pause
ENGAGE = 0.5  # obstacle barrier of the nominal schedule that puts the MPC in command (b(d_safe) ≈ 0.48)
RELEASE = 0.01  # … below which it hands back (b ≈ 0.01 at d_safe + 20 m)
STOP_FACTOR = 0.1


@dataclass(frozen=True)
class MPCOptions:
    """segment_s: the decision period (s; the scan runs a segment between decisions); method
    "gradient" (:func:`berthjax.gradient_mpc.plan`) or "sample" (:func:`~berthjax.gradient_mpc.sample_plan`);
    params: the MPC's :class:`~berthjax.gradient_mpc.GMPCParams` (None: the default, with the
    mission's LOS lookahead and the overrides of ``MissionGains.gmpc``); replan_after_s: a pause
    that has lasted this long (s) is handed to the A* re-planner (:mod:`berthjax.mission.mpc_routes`,
    "Re-planning a pause"; None, the default: never — the loop every gradient-MPC number in the
    README before this option was measured with); check_handback: every hand-back to the LOS is
    flown ahead first, and one predicted to touch is replaced by a route round what was sensed
    (ibid., "A checked hand-back"); plan_first: when the MPC engages for an obstacle, a route
    round what was sensed first, where one flies clear in the check (ibid., "A route first"); each
    of the three needs ``replan`` given to :func:`run_batch`; route_check: the re-planner's options
    (:class:`berthjax.replan.ReplanOptions`) these routes are planned and checked with — the check's
    horizon, clearance, slowed speed, inflations (None: its defaults); a pause's wait is this
    module's ``PAUSE_S``, and a paused ship neither steps off nor turns on the spot first."""

    segment_s: float = 30.0
    method: str = "gradient"
    params: G.GMPCParams | None = None
    replan_after_s: float | None = None
    check_handback: bool = False
    plan_first: bool = False
    route_check: object | None = None

    @classmethod
    def checked(cls, **kw) -> "MPCOptions":
        """The MPC with checked routes: pauses handed to the re-planner after 60 s, hand-backs
        checked, and a route first where one flies clear (module docstring) — the set validated in
        the README ("The gradient MPC with checked routes"); ``kw`` overrides."""
        return cls(**{"replan_after_s": 60.0, "check_handback": True, "plan_first": True, **kw})

    def __post_init__(self):
        if self.method not in ("gradient", "sample"):
            raise ValueError(f"MPCOptions.method must be 'gradient' or 'sample', got {self.method!r}")
        if not (np.isfinite(self.segment_s) and self.segment_s > 0):
            raise ValueError(f"MPCOptions.segment_s must be a finite number of seconds > 0, got {self.segment_s!r}")
        if self.params is not None:
            G.check_params(self.params)
        for name in ("check_handback", "plan_first"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"MPCOptions.{name} must be True or False, got {getattr(self, name)!r}")
        if self.route_check is not None:
            from ..replan import ReplanOptions

            if not isinstance(self.route_check, ReplanOptions):
                raise ValueError(f"MPCOptions.route_check must be a berthjax.replan.ReplanOptions or None, got {type(self.route_check).__name__}")
        if self.replan_after_s is not None and not (np.isfinite(self.replan_after_s) and self.replan_after_s >= 0):
            raise ValueError(f"MPCOptions.replan_after_s must be a finite number of seconds ≥ 0 or None, got {self.replan_after_s!r}")

    @property
    def routes(self) -> bool:
        """Whether any hand-over to A* routes is on (:mod:`berthjax.mission.mpc_routes`)."""
        return self.replan_after_s is not None or self.check_handback or self.plan_first


@dataclass
class MPCLog:
    """Per mission: decisions taken, decisions with the MPC in command, pauses (held by DP), resumes,
    the stop's reason ("" = none), pauses handed to the re-planner that found a route (counted in
    the resumes too), hand-backs replaced by a route, engagements replaced by a route; the solver's
    wall time over all decisions (s) and the hand-backs checked ahead (all missions)."""

    decisions: np.ndarray
    engaged: np.ndarray
    stops: np.ndarray
    resumes: np.ndarray
    reasons: list
    solve_s: float = 0.0
    replans: np.ndarray | None = None
    handbacks: np.ndarray | None = None
    handback_checks: int = 0
    planned_first: np.ndarray | None = None


def problem(ship: Ship, world: MissionWorld, params: MissionParams, x: PlantState, m: MissionState, known_c, known_p, t,
            delta) -> G.Problem:
    """The decision of one mission (module docstring); ``known_c`` (K,), ``known_p`` (P,) the obstacles sensed so far."""
    from .traffic import _traffic_positions

    eta, nu = x.eta, x.nu
    path = world.path
    idx, _e, _chi_p, _k, s_arc = project(path, eta[0], eta[1], m.idx, 32, back=4)
    s_rem = jnp.maximum(_path_end(path) - s_arc, 0.0)
    u_d, _ = speed_setpoint(params, path, s_arc, s_rem, nu[0])
    chi = eta[2] + jnp.arctan2(nu[1], jnp.maximum(nu[0], 0.0) + 1e-3)
    U = jnp.sqrt(nu[0] ** 2 + nu[1] ** 2 + 1e-12)
    if world.traffic is not None:
        tg = _traffic_positions(world.traffic, t)
        tg_pos, tg_vel, tg_mask = tg.position, tg.velocity(), tg.mask
    else:
        tg_pos, tg_vel, tg_mask = jnp.zeros((0, 2), eta.dtype), jnp.zeros((0, 2), eta.dtype), jnp.zeros((0,), bool)
    speeds = jnp.asarray(params.turn_speeds[1:], eta.dtype)
    rates = speeds / jnp.asarray(params.turn_radii[1:], eta.dtype) / params.turn_margin
    polys = world.polygons.replace(mask=world.polygons.mask & known_p) if _has_polygons(world) else None
    return G.Problem(p0=eta[:2], chi0=chi, U0=U, U_d=u_d, path=path, idx=idx, land=world.land,
                     circles=world.circles.replace(mask=world.circles.mask & known_c), polygons=polys, tg_pos=tg_pos, tg_vel=tg_vel,
                     tg_mask=tg_mask, turn_speeds=speeds, turn_rates=rates, L=ship.vessel.L, B=ship.vessel.B,
                     last_offset=m.mpc.offset, beta0=chi - eta[2],
                     v_current=jnp.stack(current_ned(world.env)))


@partial(jax.jit, static_argnames=("method",))
def decide(ship: Ship, world: MissionWorld, params: MissionParams, p: G.GMPCParams, x: PlantState, m: MissionState, warm, known_c,
           known_p, t, method: str = "gradient"):
    """One decision for a batch (leading axis N on x, m, warm (N, n_knots, 2), known masks and the
    world's per-mission leaves of :data:`~berthjax.mission.batch.WORLD_AXES`, and of ``p`` those of
    shape (N,), :func:`berthjax.gradient_mpc.batch_axes`): (MPCCommand (N,),
    next warm starts, the chosen schedules' J (N,), the nominal schedule's obstacle and traffic barriers (N,), (N,))."""

    def one(p, w, xx, mm, th0, kc, kp):
        pr = problem(ship, w, params, xx, mm, kc, kp, t, p.delta)
        nominal = G.nominal_theta(p)
        # engagement: an obstacle a re-planned route goes round (checked ahead with the LOS flying it)
        # counts only as the last resort, within vpm_planned_clearance of the hull, as for the VPM
        kc_e = kc & ~(mm.planned_c & (mm.hull_d_c >= params.vpm_planned_clearance))
        kp_e = kp & ~(mm.planned_p & (mm.hull_d_p >= params.vpm_planned_clearance)) if kp.size else kp
        pr_e = pr.replace(circles=w.circles.replace(mask=w.circles.mask & kc_e),
                          polygons=None if pr.polygons is None else w.polygons.replace(mask=w.polygons.mask & kp_e))
        nom = G.cost_parts(p, pr_e, nominal)
        b_nom = nom["obstacles"] + nom["traffic"]
        pr = pr.replace(give_way=nom["traffic"] > RELEASE)
        th, J, _ = G.plan(p, pr, th0) if method == "gradient" else G.sample_plan(p, pr)
        engaged = mm.status == RUNNING
        engaged = engaged & ((b_nom > ENGAGE) | (mm.mpc.active & (b_nom > RELEASE)))
        delta, P = G.schedule(p, th)
        cmd = MPCCommand(jnp.where(engaged, delta[0], 0.0), jnp.where(engaged, P[0], 1.0), engaged)
        return cmd, jnp.where(engaged, G.shift(th), nominal), J, nom["obstacles"], nom["traffic"]

    axes = WORLD_AXES if world.traffic is None else WORLD_AXES.replace(traffic=None)
    if world.path.points.ndim == 3:  # one path per mission (re-planned pauses)
        axes = axes.replace(path=0)
    return jax.vmap(one, in_axes=(G.batch_axes(p), axes, 0, 0, 0, 0, 0))(p, world, x, m, warm, known_c, known_p)


def _slow(world: MissionWorld, x: PlantState):
    """(N,) the smaller of each ship's speed over ground and through the water (m/s), as the
    mission's stop hands over to DP (:mod:`berthjax.mission.step`)."""
    eta, nu = (np.asarray(v, float) for v in jax.device_get((x.eta, x.nu)))
    u_c, v_c = current_body(jax.tree_util.tree_map(np.asarray, jax.device_get(world.env)), eta[:, 2])
    return np.minimum(np.hypot(nu[:, 0], nu[:, 1]), np.hypot(nu[:, 0] - u_c, nu[:, 1] - v_c))


def _last_resort(params: MissionParams, mh, has_p: bool) -> np.ndarray:
    """(N,) whether a mission is within ``vpm_planned_clearance`` of an obstacle a re-planned route
    goes round (host-side mission state ``mh``): the MPC's last resort, never handed to a route."""
    lim = float(np.asarray(params.vpm_planned_clearance))
    near = np.any(np.asarray(mh.planned_c) & (np.asarray(mh.hull_d_c) < lim), axis=1)
    if has_p:
        near |= np.any(np.asarray(mh.planned_p) & (np.asarray(mh.hull_d_p) < lim), axis=1)
    return near


def run_batch(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x0, m0, n_total: int, dt: float,
              options: MPCOptions | None = None, record: bool = False, progress: Callable[[float, float], None] | None = None,
              ideal: bool = False, block: int | None = None, mesh=None, on_segment: Callable | None = None, replan=None):
    """Run a batch of missions (world from :func:`berthjax.runner.batch_world`) with the gradient MPC
    (module docstring) to termination or ``n_total`` steps: a decision before every segment, then
    the segment's scan.  ``gains.avoidance`` must be "gmpc" and ``m0`` made with those gains.
    ``ideal``, ``block``, ``mesh`` as :func:`berthjax.mission.simulate_batch`; ``on_segment(steps_done,
    x, m)`` after every segment; ``replan`` (harbour map, goal (north, east) m, planner options):
    what :attr:`MPCOptions.replan_after_s` plans with (required when that is set).

    Returns ((x, m, rep) final, records (list per segment, or None), MPCLog)."""
    import time

    from ..replan import sense

    options = options or MPCOptions()
    if gains.avoidance != "gmpc":
        raise ValueError(f"run_batch: gains.avoidance must be 'gmpc', got {gains.avoidance!r}")
    if m0.mpc is None:
        raise ValueError("run_batch: the initial mission state has no MPC command (make it with gains.avoidance = 'gmpc')")
    p = options.params or G.with_overrides(G.GMPCParams.default(float(ship.vessel.L), float(gains.los.delta)), gains.gmpc)
    n = int(jax.tree_util.tree_leaves(x0)[0].shape[0])
    G_ = params.guidance_every
    seg = max(1, int(round(options.segment_s / dt)))
    seg = -(-seg // G_) * G_
    has_p = _has_polygons(world)
    K = world.circles.mask.shape[-1]
    P = world.polygons.mask.shape[-1] if has_p else 0
    known_c, known_p = np.zeros((n, K), bool), np.zeros((n, P), bool)
    warm = jnp.broadcast_to(G.nominal_theta(p), (n, p.n_knots, 2))
    log = MPCLog(np.zeros(n, int), np.zeros(n, int), np.zeros(n, int), np.zeros(n, int), [""] * n, replans=np.zeros(n, int),
                 handbacks=np.zeros(n, int), planned_first=np.zeros(n, int))
    pauses = Pauses(log)
    if options.routes and replan is None:
        raise ValueError("run_batch: MPCOptions.replan_after_s, check_handback and plan_first need replan=(harbour, goal, planner options)")
    routes = None  # without them the loop is unchanged: the path stays one shared leaf
    if options.routes:
        routes = Routes(ship, gains, params, replan, options, world, n, seg, dt, ideal, block, mesh)
        world = routes.world(world)
    c = jax.device_get(world.circles)
    prev_act = np.zeros(n, bool)
    axes = (None, WORLD_AXES.replace(path=0) if routes is not None else WORLD_AXES, None, None)
    x, m, rep = x0, m0, None
    recs = [] if record else None
    done = 0
    while True:
        mh = jax.device_get(m)
        running = (np.asarray(mh.status) == RUNNING) & (np.asarray(mh.k) < np.asarray(mh.k_stop))
        if done >= n_total or not running.any():
            break
        eta = np.asarray(jax.device_get(x.eta))
        vc, vp = sense(gains.vpm, eta, world.circles, world.polygons if has_p else None)
        known_c |= vc
        if has_p:
            known_p |= vp
        t0 = time.perf_counter()
        cmd, warm, _J, b_obs, b_tr = decide(ship, world, params, p, x, m, warm, jnp.asarray(known_c), jnp.asarray(known_p),
                                            jnp.float32(done * dt), method=options.method)
        cmd = jax.device_get(cmd)
        log.solve_s += time.perf_counter() - t0
        act = np.asarray(cmd.active) & running
        log.decisions += running
        log.engaged += act
        b_obs, b_tr = np.asarray(b_obs), np.asarray(b_tr)
        # a pause: in command for an obstacle, choosing (almost) no way, and slow already (the MPC has
        # braked it, steering; the mission's stop would brake it straight on) — DP holds it where it
        # is; the MPC's next choice of way (factor ≥ RESUME_FACTOR) resumes it, and a pause of
        # PAUSE_S without one is the mission's stop (it ends ``stopped``)
        factor = np.asarray(cmd.factor)
        st = Stops.of(mh)
        halt = (act & (factor < STOP_FACTOR) & (_slow(world, x) < STOP_HOLD_SPEED) & ~st.stop
                & (b_obs > RELEASE) & (b_tr <= RELEASE))  # for a static obstacle, not for traffic
        for i in np.flatnonzero(halt):
            pauses.begin(st, i, known_c, c, eta, done)
        due: list = []  # pauses long enough to hand to the re-planner's stop-and-go
        for i in [j for j in pauses.began if running[j] and not halt[j]]:
            if act[i] and factor[i] >= RESUME_FACTOR:  # a way on: path following again from here
                pauses.resume(st, i)
            elif (done - pauses.began[i]) * dt >= PAUSE_S:
                pauses.end(st, i)
            elif options.replan_after_s is not None and (done - pauses.began[i]) * dt >= options.replan_after_s:
                due.append(i)
        if routes is not None:
            free = running & ~st.stop & ~np.isin(np.arange(n), list(pauses.began))
            # hand-backs, and engagements for an obstacle no route went round yet (the last resort,
            # within vpm_planned_clearance of one that a route did, is the MPC's: the route is flying
            # less clear than its check said), not for traffic
            back = np.flatnonzero(prev_act & ~act & free).tolist() if options.check_handback else []
            first = (np.flatnonzero(act & ~prev_act & free & ~_last_resort(params, mh, has_p) & (b_obs > ENGAGE)
                                    & (b_tr <= RELEASE)).tolist() if options.plan_first else [])
            m, rerouted, kinds, checks = routes.hand_over(x, m, rep, world, cmd, st, pauses, due, back, first, known_c, known_p, eta, done)
            log.replans[kinds["replans"]] += 1
            log.handbacks[kinds["handbacks"]] += 1
            log.planned_first[kinds["planned_first"]] += 1
            log.handback_checks += checks
            if rerouted:
                world = routes.world(world)
                m, warm, cmd = routes.mark(m, warm, cmd, rerouted, known_c, known_p, G.nominal_theta(p))
            m = routes.lift(x, m, rep, world, cmd, st.stop, known_c, known_p, eta, done)
        prev_act = np.asarray(cmd.active) & running
        m = st.into(m.replace(mpc=jax.tree_util.tree_map(jnp.asarray, cmd)))
        steps = min(seg, n_total - done)
        steps = -(-steps // G_) * G_
        kw = {} if block is None else {"block": block}
        (x, m, rep), rec = simulate_batch(ship, world, gains, params, x, m, rep, n_steps=steps, dt=jnp.float32(dt), record=record,
                                          ideal=ideal, mesh=mesh, axes=axes, **kw)
        done += steps
        after_segment(done, x, m, rec, recs=recs, on_segment=on_segment, progress=progress, n_total=n_total, dt=dt)
    return (x, m, rep), recs, log
