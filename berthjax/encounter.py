"""Encounters with moving traffic: the avoidance loop against constant-velocity target ships.

The own ship's controller is :func:`traffic_avoidance`, a controller of the :mod:`berthjax.control`
protocol; the encounter runs it through the one closed loop and scores it.  Each step the targets
move on at constant course and speed; for each, the CPA with the own ship
(:func:`berthjax.traffic.cpa`) and the COLREGS encounter (:func:`berthjax.colregs.classify`) are
computed, and the targets the own ship must give way to (Rules 13–15, or as stand-on ship past
Rule 17's emergency point, :func:`berthjax.colregs.give_way`) are acted on — a stand-on ship keeps
course and speed.  Two methods: the SB-MPC (default; :mod:`berthjax.sbmpc`) chooses a course
offset and a speed factor every 5 s (the controller's tick) and the path follower flies them;
the VPM method turns those targets into projected obstacle areas
(:func:`berthjax.traffic.poa_polygons`) in the thesis's avoidance loop
(:func:`berthjax.avoidance.avoidance_control`), each with the rotor direction the rules ask for
(a starboard alteration).

Recorded per step: own η, the targets' positions, the hull-to-hull clearance to each target
(the own L × B rectangle against each target's L × B rectangle), the encounter codes and
whether the own ship is acting on each.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from . import trig
from ._xp import safe_atan2, wrap_angle
from .avoidance import AvoidanceState, avoidance_control, avoidance_init
from .batching import in_blocks
from .control import Controller, Observation
from .colregs import (CROSSING_GIVE_WAY, CROSSING_STAND_ON, ENCOUNTERS, HEAD_ON, OVERTAKEN, OVERTAKING, SAFE, ColregsParams, classify,
                      give_way, rotor_preference)
from .environment import Environment
from .geometry import Circles, hull_polygon_clearance
from .guidance import LOSParams
from .low_level import LowLevelGains, low_level_tau
from .path import make_path, project, straight_path
from .path_following import los_command
from .pytree import pytree_dataclass
from .sbmpc import SBMPCParams, select_behaviour
from .simulate import PlantState, Ship, closed_loop
from .traffic import Targets, cpa, poa_polygons, propagate
from .vpm import VPMParams

__all__ = ["encounter", "encounter_batch", "EncounterStats", "traffic_vpm", "traffic_avoidance", "TrafficAvoidanceParams",
           "TrafficAvoidanceState", "EncounterMemory", "head_on", "crossing", "ENCOUNTER_CASES", "POA_HORIZON_S", "POA_MARGIN_M"]

POA_HORIZON_S = 600.0  # the POA sweeps the target forward to the CPA, at most 10 minutes
POA_MARGIN_M = 100.0  # and widens its hull rectangle by this on every side
METHODS = ("sbmpc", "vpm")
PAST_AND_CLEAR_M = 1000.0  # m centre to centre, opening: a target is past and clear (Rule 8(d))
BACK_ON_TRACK_M = 100.0  # m cross-track: a manoeuvre ends when the ship is back on its path
COURSE_GAIN = 0.01  # 1/s: course error → yaw-rate command while the SB-MPC acts (15° saturates ω_max)
MIN_SLOWDOWN = 0.25  # and a speed reduction by this fraction (Rule 8(b): course and/or speed)
MIN_ALTERATION_DEG = 5.0  # a heading change this large counts as an action (Rule 8: "large enough to be readily apparent")


def traffic_vpm() -> VPMParams:
    """The VPM for traffic: Table 8.2 with the course test (50 m), a 3 km local space (closing
    speeds of 8 m/s leave a 1.5 km one only ~3 minutes, less than this ship needs to turn away),
    a stronger rotor and a weaker waypoint pull (A_r 4000 m, A_w0 0.1 m/s²) — picked by hand on the
    built-in encounters (head-on, crossings at ±45° and ±90°, overtaking: all pass, none of
    Table 8.2's values does)."""
    f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return VPMParams.thesis(pass_margin=50.0).replace(sensor_range=f(3000.0), A_r=f(4000.0), A_w0=f(0.1))


@pytree_dataclass
class EncounterStats:
    """Running metrics of an encounter rollout, updated every step inside the scan (so a batch of
    thousands needs no recorded trajectories).  Per target (M,): ``min_clear`` (m, hull to hull),
    ``first_code`` (the first encounter code other than SAFE, −1 while none), ``first_side`` (the
    sign of the target's relative bearing then, + = starboard), ``acted`` (the own
    ship has acted on it), ``pre_act_dev`` (deg, max |heading deviation| before it first acted),
    and the own ship's running maxima frozen at the target's closest approach: ``stbd_at_cpa``,
    ``port_at_cpa`` (deg, largest starboard / port heading deviation from the path's course up to
    the CPA), ``pre_at_cpa``, ``t_at_cpa`` (s) and ``u_at_cpa`` (m/s, lowest surge speed up to the
    CPA).  Scalars: the running ``stbd`` / ``port`` maxima (deg), ``u_min`` (m/s), ``e_max`` (m,
    largest |cross-track error|), ``active_steps`` (steps with the avoidance acting), ``finite``."""

    min_clear: jnp.ndarray
    first_code: jnp.ndarray
    first_side: jnp.ndarray
    acted: jnp.ndarray
    pre_act_dev: jnp.ndarray
    stbd_at_cpa: jnp.ndarray
    port_at_cpa: jnp.ndarray
    pre_at_cpa: jnp.ndarray
    t_at_cpa: jnp.ndarray
    u_at_cpa: jnp.ndarray
    stbd: jnp.ndarray
    port: jnp.ndarray
    u_min: jnp.ndarray
    passed: jnp.ndarray
    e_max: jnp.ndarray
    active_steps: jnp.ndarray
    finite: jnp.ndarray

    @classmethod
    def init(cls, m: int) -> "EncounterStats":
        z = jnp.zeros(m, jnp.float32)
        return cls(jnp.full(m, jnp.inf, jnp.float32), jnp.full(m, -1, jnp.int32), jnp.zeros(m, jnp.float32), jnp.zeros(m, bool), z, z, z, z, z, z,
                   jnp.float32(0.0), jnp.float32(0.0), jnp.float32(jnp.inf), jnp.zeros(m, bool), jnp.float32(0.0), jnp.int32(0),
                   jnp.asarray(True))


def _update_stats(s: EncounterStats, t, clear, code, beta, act, other, past, dev_deg, u, e, active, finite) -> EncounterStats:
    """One step of the running metrics (``dev_deg``: heading deviation from the path's course, + = starboard;
    ``other`` (M,): the own ship is manoeuvring for another target — a stand-on ship's duty to keep
    course gives way to its duty to keep out of the way of a third ship, so those steps do not count
    against it, nor do those of its return to the planned track afterwards; ``past`` (M,): the target
    is past and clear — from then on the action is no longer judged, the ship may return to its track)."""
    stbd = jnp.maximum(s.stbd, dev_deg)
    port = jnp.maximum(s.port, -dev_deg)
    pre = jnp.where(s.acted | act | other, s.pre_act_dev, jnp.maximum(s.pre_act_dev, jnp.abs(dev_deg)))
    u_min = jnp.minimum(s.u_min, u)
    mem = _remember(EncounterMemory(s.first_code, s.acted, s.passed), code, act, past)
    passed = mem.passed
    closer = (clear < s.min_clear) & ~passed  # the action is judged up to the CPA or until past and clear
    return EncounterStats(
        min_clear=jnp.minimum(s.min_clear, clear),
        first_code=mem.first_code,
        first_side=jnp.where((s.first_code < 0) & (code != SAFE), jnp.sign(beta), s.first_side),
        acted=mem.acted, pre_act_dev=pre,
        stbd_at_cpa=jnp.where(closer, stbd, s.stbd_at_cpa), port_at_cpa=jnp.where(closer, port, s.port_at_cpa),
        pre_at_cpa=jnp.where(closer, pre, s.pre_at_cpa), t_at_cpa=jnp.where(closer, t, s.t_at_cpa),
        u_at_cpa=jnp.where(closer, u_min, s.u_at_cpa), stbd=stbd, port=port, u_min=u_min, passed=passed, e_max=jnp.maximum(s.e_max, jnp.abs(e)), active_steps=s.active_steps + active.astype(jnp.int32),
        finite=s.finite & finite)


@pytree_dataclass
class EncounterMemory:
    """What the traffic controller remembers of each target (M,): ``first_code``, the first
    encounter code other than SAFE (−1 while none); ``acted``, whether it has acted on it;
    ``passed``, whether it has been past and clear (Rule 8(d)) since it was first seen.  The
    SB-MPC's decisions depend on them (a stand-on ship keeps its role after the geometry changes;
    the return to the path after a manoeuvre)."""

    first_code: jnp.ndarray
    acted: jnp.ndarray
    passed: jnp.ndarray


def _remember(mem: EncounterMemory, code, act, past) -> EncounterMemory:
    """One step of :class:`EncounterMemory` from this step's codes, give-way flags and past-and-clear flags."""
    seen = (mem.first_code >= 0) | (code != SAFE)
    return EncounterMemory(jnp.where((mem.first_code < 0) & (code != SAFE), code, mem.first_code), mem.acted | act,
                           mem.passed | (seen & past))


@pytree_dataclass
class TrafficAvoidanceParams:
    """The traffic controller's gains: LOS and low level (Table 8.1), the VPM (:func:`traffic_vpm`),
    COLREGS classification and the SB-MPC."""

    los: LOSParams
    low_level: LowLevelGains
    vpm: VPMParams
    colregs: ColregsParams
    sbmpc: SBMPCParams


@pytree_dataclass
class TrafficAvoidanceState:
    """The path follower's state (:class:`~berthjax.avoidance.AvoidanceState`), the targets as the
    controller tracks them (constant course and speed, propagated each step), the SB-MPC's current
    :class:`Behaviour` and the :class:`EncounterMemory`."""

    law: AvoidanceState
    targets: Targets
    behaviour: "Behaviour"
    memory: EncounterMemory


def _kinematics(cp: ColregsParams, x: PlantState, tg: Targets):
    """Own course over ground χ (rad) and speed U (m/s); per target the CPA (time s, distance m,
    range now m), the COLREGS encounter code and the relative bearing β from χ (rad, + = starboard)."""
    psi = x.eta[2]
    v_own = jnp.stack([trig.cos(psi) * x.nu[0] - trig.sin(psi) * x.nu[1], trig.sin(psi) * x.nu[0] + trig.cos(psi) * x.nu[1]])
    chi = safe_atan2(v_own[1], v_own[0])
    U = jnp.sqrt(jnp.sum(v_own**2) + 1e-12)
    t_cpa, d_cpa, rng = cpa(tg, x.eta[:2], v_own)
    code = classify(cp, x.eta[:2], chi, U, tg.position, tg.course, tg.speed, t_cpa, d_cpa)
    rel = tg.position - x.eta[:2]
    beta = wrap_angle(safe_atan2(rel[:, 1], rel[:, 0]) - chi)
    return chi, U, t_cpa, d_cpa, rng, code, beta


def traffic_avoidance(path, u_d, targets: Targets, ship: Ship, dt, method: str = "sbmpc", decide_every: int = 50,
                      poa_horizon=POA_HORIZON_S, poa_margin=POA_MARGIN_M) -> Controller:
    """Path following among constant-velocity ``targets`` as a controller of :mod:`berthjax.control`.

    ``method`` ``"sbmpc"``: multi-rate — its ``tick`` (every ``decide_every`` steps) lets the SB-MPC
    (:func:`berthjax.sbmpc.select_behaviour`) choose a course offset and propulsion factor against
    the targets it must act on (port alterations barred where the rules forbid them), and its
    ``step`` follows the path under that behaviour (course law and speed factor while engaged, LOS
    otherwise; a target stays engaged until past and clear).  ``"vpm"``: every step, the targets
    to give way to become projected obstacle areas (:func:`berthjax.traffic.poa_polygons`) with the
    rules' rotor direction in the thesis's VPM loop.  Params :class:`TrafficAvoidanceParams`; state
    :class:`TrafficAvoidanceState`; info: cross-track ``e`` (m), ``active``, and per target the
    ``code``, bearing ``beta``, give-way ``act``, ``past``, ``busy`` (acting on it), ``t_cpa`` and
    the tracked ``targets`` before this step's propagation."""
    if method not in METHODS:
        raise ValueError(f"unknown traffic avoidance method {method!r}; expected one of {', '.join(METHODS)}")
    none = Circles(jnp.zeros((1, 2)), jnp.ones(1), jnp.zeros(1, bool))
    half_b = 0.5 * ship.vessel.B
    m = targets.mask.shape[0]

    def init(p: TrafficAvoidanceParams, x0):
        law = avoidance_init(ship, p.low_level, u_d)
        beh = Behaviour(jnp.float32(0.0), jnp.float32(1.0), jnp.zeros(m, bool), jnp.asarray(False))
        return TrafficAvoidanceState(law, targets, beh, EncounterMemory(jnp.full(m, -1, jnp.int32), jnp.zeros(m, bool), jnp.zeros(m, bool)))

    def step(p: TrafficAvoidanceParams, s: TrafficAvoidanceState, obs: Observation):
        x, tg, beh = obs.x, s.targets, s.behaviour
        chi, U, t_cpa, d_cpa, rng, code, beta = _kinematics(p.colregs, x, tg)
        act = give_way(p.colregs, code, t_cpa, d_cpa) & tg.mask
        past = (t_cpa <= 0.0) & (rng > PAST_AND_CLEAR_M)
        if method == "vpm":
            poa = poa_polygons(tg, t_cpa, poa_horizon, poa_margin)
            poa = poa.replace(mask=poa.mask & act)
            prefer = rotor_preference(p.colregs, code, t_cpa, d_cpa)
            tau, law, e, active, _ = avoidance_control(path, p.los, p.low_level, p.vpm, none, poa, x, s.law, obs.report, u_d, dt, half_b,
                                                       prefer)
            busy = act
        else:
            # a target the own ship acted on stays engaged until it is past and clear (range opening beyond d_safe)
            beh = beh.replace(engaged=(beh.engaged | act) & ~past & tg.mask)
            tau, law, e, active = _sbmpc_control(path, p.los, p.low_level, p.vpm, x, s.law, obs.report, u_d, dt, chi, beh)
            busy = beh.engaged
        info = {"e": e, "active": active, "code": code, "beta": beta, "act": act, "past": past, "busy": busy, "t_cpa": t_cpa, "targets": tg}
        return tau, TrafficAvoidanceState(law, propagate(tg, dt), beh, _remember(s.memory, code, act, past)), info

    def tick(p: TrafficAvoidanceParams, s: TrafficAvoidanceState, obs: Observation):  # the SB-MPC re-selects its behaviour
        x, tg, beh, mem = obs.x, s.targets, s.behaviour, s.memory
        chi, U, _, _, _, code, beta = _kinematics(p.colregs, x, tg)
        _, e, chi_p, _, _ = project(path, x.eta[0], x.eta[1], s.law.idx, 32)
        engaged = jnp.any(beh.engaged)
        returning = jnp.any(mem.acted) & ~engaged & (jnp.abs(e) > BACK_ON_TRACK_M)
        chi_ref = jnp.where(returning, chi_p + trig.atan(-e / p.los.delta), chi_p)
        off, fac, _ = select_behaviour(p.sbmpc, x.eta[:2], chi, U, chi_ref, u_d, tg.position, tg.velocity(), tg.mask,
                                       _port_barred(code, mem, beh, beta), beh.offset, beh.factor, chi_p)
        on = engaged | returning
        return s.replace(behaviour=beh.replace(offset=jnp.where(on, off, 0.0), factor=jnp.where(on, fac, 1.0), returning=returning))

    if method == "vpm":
        return Controller(init, step)
    return Controller(init, step, tick, decide_every)


@partial(jax.jit, static_argnames=("n_steps", "ideal", "record", "method", "decide_every"))
def _rollout(ship: Ship, path, los, ll, vpm, cp, sb: SBMPCParams, targets: Targets, x0: PlantState, u_d, n_steps: int, dt,
             ideal: bool, poa_horizon, poa_margin, record: bool = True, method: str = "sbmpc", decide_every: int = 50):
    """The encounter: :func:`traffic_avoidance` through :func:`berthjax.simulate.closed_loop`
    (multi-rate for the SB-MPC: its tick at the start of each decision period of ``decide_every``
    steps), the hull-to-hull clearances and COLREGS judgement of :class:`EncounterStats` updated
    around it every step.  Returns the final :class:`EncounterStats` (and, with ``record``, the
    trajectory)."""
    L, B = ship.vessel.L, ship.vessel.B
    chi_path = path.course[0]
    ctrl = traffic_avoidance(path, u_d, targets, ship, dt, method, decide_every, poa_horizon, poa_margin)
    params = TrafficAvoidanceParams(los, ll, vpm, cp, sb)

    def law(t, x, c, rep):
        cs, st, time = c
        tau, cs, i = ctrl.step(params, cs, Observation(t, x, rep))
        tg, e, active, busy = i["targets"], i["e"], i["active"], i["busy"]
        hulls = poa_polygons(tg, jnp.zeros_like(i["t_cpa"]), 0.0, 0.0)
        clear = jnp.where(tg.mask, hull_polygon_clearance(x.eta, L, B, hulls), jnp.inf)
        dev = jnp.degrees(wrap_angle(x.eta[2] - chi_path))
        finite = jnp.all(jnp.isfinite(x.eta)) & jnp.all(jnp.isfinite(x.nu))
        returning = jnp.any(st.acted) & ~jnp.any(busy) & (jnp.abs(e) > BACK_ON_TRACK_M)  # back to the path after a manoeuvre
        other = ((jnp.sum(busy) - busy.astype(jnp.int32)) > 0) | returning  # manoeuvring for another target
        st = _update_stats(st, time + dt, clear, i["code"], i["beta"], i["act"], other, i["past"], dev, x.nu[0], e, active, finite)
        beh = cs.behaviour
        out = (time + dt, tg.position, clear, i["code"], i["act"], e, active, beh.offset, beh.factor) if record else ()
        return tau, (cs, st, time + dt), out

    tick = None if ctrl.tick is None else (lambda t, x, c, rep: (ctrl.tick(params, c[0], Observation(t, x, rep)),) + c[1:])
    c0 = (ctrl.init(params, x0), EncounterStats.init(targets.mask.shape[0]), jnp.float32(0.0))
    n_periods = -(-n_steps // decide_every)
    res = closed_loop(ship, x0, law, c0, n_periods * decide_every, Environment.calm(), dt, ideal, record=record,
                      every=ctrl.every, tick=tick)
    if not record:
        return res.state[1]
    _, xs, _, outs = res.trajectory
    return res.state[1], (outs[0], xs) + tuple(outs[1:])


def _port_barred(code, st: EncounterMemory, beh, beta):
    """(M,) bool: targets for which a course to port of the planned one would break the rules
    while they are near — a give-way ship alters to starboard (Rules 14, 15; 13 by convention), and
    a stand-on ship that has to act does not turn to port for a ship on its own port side (17(c));
    for a ship overtaking it from its starboard side a port alteration is allowed."""
    stand = (code == OVERTAKEN) | (code == CROSSING_STAND_ON) | (
        (code == SAFE) & ((st.first_code == OVERTAKEN) | (st.first_code == CROSSING_STAND_ON)))
    near = (code != SAFE) | beh.engaged | ((st.first_code >= 0) & ~st.passed)
    return near & ~(stand & (beta > 0.0))


@pytree_dataclass
class Behaviour:
    """The SB-MPC's current behaviour: course offset χ_ca (rad), propulsion factor P, which targets
    it is engaged with (M,) bool, and whether it is steering the ship back to its path after a
    manoeuvre (offsets are then from the LOS course, else from the path's course)."""

    offset: jnp.ndarray
    factor: jnp.ndarray
    engaged: jnp.ndarray
    returning: jnp.ndarray


def _sbmpc_control(path, los, ll, vpm, x, av, rep, u_d, dt, chi, beh):
    """Path following, with the SB-MPC's behaviour while it is engaged with a target: the course
    χ_p + χ_ca (path course plus the offset), tracked by a saturated course-error yaw-rate command,
    and the speed set-point P·u_d; plain LOS path following (5.1–5.3) otherwise — which brings the
    ship back to the path once every target is past and clear; the return itself is the SB-MPC's
    too (offsets from the LOS course), so that it does not cut across a target just passed."""
    lc = los_command(los, path, x.eta, x.nu, av.idx, 32)
    idx, e, chi_p, r_los = lc.idx, lc.e, lc.chi_p, lc.r_d
    engaged = jnp.any(beh.engaged)
    on = engaged | (beh.returning & (jnp.abs(e) > BACK_ON_TRACK_M))
    chi_ref = jnp.where(engaged, chi_p, chi_p + trig.atan(-e / los.delta))
    r_course = COURSE_GAIN * wrap_angle(chi_ref + beh.offset - chi)
    r_d = jnp.clip(jnp.where(on, r_course, r_los), -vpm.omega_max, vpm.omega_max)
    tau, integ = low_level_tau(ll, x.nu, r_d, jnp.where(on, beh.factor, 1.0) * u_d, av.integ, rep.scale < 1.0, dt)
    return tau, AvoidanceState(idx, integ, r_d), e, on


def _summarise(st, specs: list[dict], dt: float, duration: float, ideal: bool, speed: float, method: str) -> dict:
    """The result metrics of one encounter from its final :class:`EncounterStats` (numpy leaves)."""
    finite = bool(st.finite)
    encs = []
    m = len(specs)
    for j in range(m):
        code = int(st.first_code[j])
        code = SAFE if code < 0 else code
        stbd, port, pre = float(st.stbd_at_cpa[j]), float(st.port_at_cpa[j]), float(st.pre_at_cpa[j])
        slowed = float(st.u_at_cpa[j]) <= (1.0 - MIN_SLOWDOWN) * speed
        if code in (OVERTAKING, HEAD_ON, CROSSING_GIVE_WAY):
            # give way (Rules 8, 16): a clear alteration to starboard, or (not head-on, Rule 14) a clear
            # reduction of speed; never to port (14, 15)
            turned = stbd >= MIN_ALTERATION_DEG
            ok = (turned or (slowed and code != HEAD_ON)) and port < MIN_ALTERATION_DEG
            parts = ([f"altered {stbd:.0f} deg to starboard"] if turned else []) + \
                ([f"slowed to {float(st.u_at_cpa[j]):.1f} m/s"] if slowed else [])
            if port >= MIN_ALTERATION_DEG:
                parts.append(f"{port:.0f} deg to port")
            action = ", ".join(parts) if parts else "no clear action"
        elif code in (OVERTAKEN, CROSSING_STAND_ON):  # stand on (17): keep course until acting is required, then not to port
            port_side = float(st.first_side[j]) < 0.0  # 17(c): no turn to port for a ship on the own port side
            ok = pre < MIN_ALTERATION_DEG and (port < MIN_ALTERATION_DEG or not port_side)
            action = "kept course" if pre < MIN_ALTERATION_DEG else f"deviated {pre:.0f} deg before Rule 17"
            if bool(st.acted[j]):
                turns = ([f"{stbd:.0f} deg to starboard"] if stbd >= MIN_ALTERATION_DEG else []) + \
                    ([f"{port:.0f} deg to port"] if port >= MIN_ALTERATION_DEG else [])
                action += ", then Rule 17: " + (", ".join(turns) if turns else "no turn") + (
                    f", slowed to {float(st.u_at_cpa[j]):.1f} m/s" if slowed else "")
        else:
            ok, action = True, "none required"
        encs.append({"target": j, "rule": ENCOUNTERS[code], "cpa_m": float(st.min_clear[j]),
                     "t_cpa_s": float(st.t_at_cpa[j]), "own_action": action, "compliant": bool(ok)})
    min_cpa = float(np.min(st.min_clear[:m])) if finite and m else None
    return {
        "status": "diverged" if not finite else ("collided" if min_cpa is not None and min_cpa <= 0.0 else "passed"),
        "collided": bool(min_cpa is not None and min_cpa <= 0.0) if finite else None,
        "min_cpa_m": min_cpa,
        "encounters": encs,
        "compliant": all(e["compliant"] for e in encs),
        "cross_track_max_m": float(st.e_max) if finite else None,
        "vpm_active_s": float(st.active_steps) * dt,
        "duration_s": float(duration),
        "thrust_allocation": not ideal,
        "traffic_method": method,
    }


def _defaults(ship, vpm, colregs, sbmpc, method: str):
    """The default ship, traffic VPM, COLREGS and SB-MPC parameters where None; checks ``method``."""
    if method not in METHODS:
        raise ValueError(f"unknown traffic avoidance method {method!r}; expected one of {', '.join(METHODS)}")
    ship = Ship.default() if ship is None else ship
    vpm = traffic_vpm() if vpm is None else vpm
    cp = ColregsParams.default(float(ship.vessel.L)) if colregs is None else colregs
    sb = SBMPCParams.default(float(ship.vessel.L), float(vpm.omega_max)) if sbmpc is None else sbmpc
    return ship, vpm, cp, sb


def _own_start(start, speed: float, length: float):
    """The own ship's straight path (``length`` m along its heading) and initial state at the start
    pose (north, east (m), heading (deg)) at ``speed`` m/s."""
    n0, e0, hdg = (float(v) for v in start)
    path = make_path(straight_path((n0, e0), hdg, length))
    return path, PlantState.initial(n0, e0, math.radians(hdg), speed)


def encounter(targets: list[dict], duration: float = 2400.0, ideal: bool = False, ship: Ship | None = None, speed: float = 4.0,
              dt: float = 0.1, vpm: VPMParams | None = None, colregs: ColregsParams | None = None, length: float = 16000.0,
              poa_horizon: float = POA_HORIZON_S, poa_margin: float = POA_MARGIN_M, method: str = "sbmpc",
              sbmpc: SBMPCParams | None = None, start: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict:
    """The own ship from the origin due north along a straight path at ``speed`` m/s, meeting
    ``targets`` (dicts: north, east (m), course_deg, speed (m/s), length, beam (m)); ``start``
    (north, east (m), heading (deg)) moves the own ship's start and turns its path.  Returns the
    result metrics (``min_cpa_m`` hull to hull, ``encounters`` with rule, action and ``compliant``,
    ``collided``, ``cross_track_max_m``) and a ``trajectory`` for plotting."""
    ship, vpm, cp, sb = _defaults(ship, vpm, colregs, sbmpc, method)
    tg = Targets.from_lists(targets)
    path, x0 = _own_start(start, speed, length)
    n = int(round(duration / dt))
    st, (t, xs, pos, clears, codes, acts, es, actives, offs, facs) = jax.device_get(
        _rollout(ship, path, LOSParams.thesis(ship), LowLevelGains.thesis(ship), vpm, cp, sb, tg, x0, jnp.float32(speed), n,
                 jnp.float32(dt), ideal, jnp.float32(poa_horizon), jnp.float32(poa_margin), record=True, method=method))
    res = _summarise(st, targets, dt, duration, ideal, speed, method)
    m = len(targets)
    res["trajectory"] = {"t": np.asarray(t), "eta": np.asarray(xs.eta, float), "targets": np.asarray(pos)[:, :m],
                         "target_course": np.radians([s["course_deg"] for s in targets]),
                         "target_size": np.array([[s["length"], s["beam"]] for s in targets]),
                         "clearance": np.asarray(clears, float)[:, :m], "codes": np.asarray(codes)[:, :m],
                         "acting": np.asarray(acts)[:, :m], "vpm_active": np.asarray(actives),
                         "course_offset_deg": np.degrees(np.asarray(offs)), "speed_factor": np.asarray(facs)}
    return res


@partial(jax.jit, static_argnames=("n_steps", "ideal", "method", "block", "mesh"))
def _batch(args, targets: Targets, consts, n_steps: int, tail, ideal: bool, method: str, block: int, mesh=None):
    """:func:`_rollout` without recording over a leading axis of ``targets``, in blocks of ``block``
    (:func:`berthjax.batching.in_blocks`; with a ``mesh``, the blocks spread over its devices)."""
    x0, u_d = consts
    dt, poa_horizon, poa_margin = tail
    return in_blocks(lambda tg: _rollout(*args, tg, x0, u_d, n_steps, dt, ideal, poa_horizon, poa_margin, record=False, method=method),
                     (targets,), (0,), block, mesh)


def encounter_batch(cases: list[list[dict]], duration: float = 2400.0, ideal: bool = False, ship: Ship | None = None,
                    speed: float = 4.0, dt: float = 0.1, vpm: VPMParams | None = None, colregs: ColregsParams | None = None,
                    length: float = 16000.0, poa_horizon: float = POA_HORIZON_S, poa_margin: float = POA_MARGIN_M,
                    chunk: int = 256, progress=None, method: str = "sbmpc", sbmpc: SBMPCParams | None = None,
                    start: tuple[float, float, float] = (0.0, 0.0, 0.0), mesh=None, pad_to: int | None = None) -> list[dict]:
    """:func:`encounter` for many target lists at once: the targets are padded to the largest
    count and the rollouts ``vmap``-ed, ``chunk`` at a time through one compiled function (no
    trajectories are recorded — the metrics are kept as running :class:`EncounterStats`).  Each
    result equals :func:`encounter`'s without its ``trajectory`` (to float rounding: the batch is
    compiled separately).  ``progress(done, total)`` is called after each chunk.  With a 1-D
    ``mesh`` (:func:`berthjax.batching.device_mesh`) each chunk's blocks are spread over its devices.
    ``pad_to``: pad every chunk to this many rollouts (a caller streaming its own chunks through
    here keeps one compiled shape, that of a single call over all of them)."""
    ship, vpm, cp, sb = _defaults(ship, vpm, colregs, sbmpc, method)
    path, x0 = _own_start(start, speed, length)
    n = int(round(duration / dt))
    m = max(1, max((len(c) for c in cases), default=1))
    los, ll = LOSParams.thesis(ship), LowLevelGains.thesis(ship)
    args = (ship, path, los, ll, vpm, cp, sb)
    consts = (x0, jnp.float32(speed))
    tail = (jnp.float32(dt), jnp.float32(poa_horizon), jnp.float32(poa_margin))
    out: list[dict] = []
    for i in range(0, len(cases), chunk):
        part = cases[i:i + chunk]
        size = chunk if len(cases) > chunk else len(part)  # one shape for every chunk
        size = max(size, pad_to or 0)
        nd = 1 if mesh is None else mesh.devices.size
        size = -(-size // nd) * nd  # as many rollouts on each device
        block = size // nd  # and one block of them per device
        pad = part + [[]] * (size - len(part))
        tg = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[Targets.from_lists(c, m) for c in pad])
        st = jax.device_get(_batch(args, tg, consts, n, tail, ideal, method, block, mesh))
        for k, specs in enumerate(part):
            out.append(_summarise(jax.tree_util.tree_map(lambda a: a[k], st), specs, dt, duration, ideal, speed, method))
        if progress is not None:
            progress(len(out), len(cases))
    return out


def head_on(distance: float = 6000.0, offset: float = 0.0, speed: float = 4.0, length: float = 200.0, beam: float = 30.0) -> list[dict]:
    """A target on the reciprocal course ``distance`` m ahead, ``offset`` m to starboard."""
    return [dict(north=distance, east=offset, course_deg=180.0, speed=speed, length=length, beam=beam)]


def crossing(from_deg: float, t_meet: float = 900.0, own_speed: float = 4.0, speed: float = 4.0, length: float = 200.0,
             beam: float = 30.0) -> list[dict]:
    """A target that would meet the own ship's track point at t_meet s, arriving from the
    bearing ``from_deg`` (deg, + = starboard) relative to the own course (north)."""
    meet = np.array([own_speed * t_meet, 0.0])
    b = math.radians(from_deg)
    start = meet + speed * t_meet * np.array([math.cos(b), math.sin(b)])
    course = (math.degrees(b) + 180.0) % 360.0
    return [dict(north=float(start[0]), east=float(start[1]), course_deg=course, speed=speed, length=length, beam=beam)]


ENCOUNTER_CASES = {
    "head-on": head_on(6000.0, 50.0),
    "crossing-starboard": crossing(90.0),
    "crossing-starboard-45": crossing(45.0),
    "crossing-port": crossing(-90.0),
    "crossing-port-45": crossing(-45.0),
    "overtaking": [dict(north=1500.0, east=30.0, course_deg=0.0, speed=2.0, length=200.0, beam=30.0)],
}
