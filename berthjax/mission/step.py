"""One step of the mission: guidance (or its held set-points), the low-level loops or DP, the plant,
the collision check and the phase logic; and the mission's initial state."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .. import trig
from .._xp import wrap_angle
from ..geometry import hull_circle_clearance, hull_polygon_clearance
from ..control import Controller, Observation
from ..dp import approach_force_limit, dp_control, hold_force_limit
from ..environment import current_body
from ..land import hull_land_nearest
from ..low_level import low_level_tau
from ..reference_model import RefModelState, ref_model_matrices, ref_model_step
from ..simulate import PlantState, Ship, StepReport, loop_step
from ..vessel import damping_force, wind_force
from .types import APPROACH, BERTH, BERTHED, COLLIDED, DIVERGED, DONE, STOP_HOLD_RADIUS, STOP_HOLD_SPEED, STOP_NONE, STOP_SWAY_RATE, STOP_PAUSE, STOPPED, NEAR_BERTH_M, Guidance, MissionGains, MissionParams, MissionRecord, MissionState, MissionWorld, MPCCommand, RUNNING, TRANSIT, TrafficState, _has_polygons
from .traffic import traffic_clearance
from .guidance import _guidance, _no_guidance
from .parts import named

# the step's parts, each in its own jax.named_scope (berthjax.mission.parts, for the bench's profile)
dp_control, ref_model_step, wind_force, low_level_tau = named(dp_control, ref_model_step, wind_force, low_level_tau)


def clearance(ship: Ship, world: MissionWorld, eta):
    """Hull-outline clearance (m) to land, circles and polygons (negative = contact)."""
    return _clearance_parts(ship, world, eta)[0]


def clearance_parts(ship: Ship, world: MissionWorld, eta):
    """(land, per-circle (K,), per-polygon (P,)) hull clearances (m) at η: which of them a contact is with."""
    _, c_land, _, d_c, d_p = _clearance_parts(ship, world, eta)
    return c_land, jnp.where(world.circles.mask, d_c, jnp.inf), (jnp.where(world.polygons.mask, d_p, jnp.inf) if d_p.size else d_p)


@named
def _clearance_parts(ship: Ship, world: MissionWorld, eta):
    """(total clearance, land clearance, outward land normal (2,), per-circle (K,) and per-polygon (P,)
    clearances) of the hull at η."""
    L, B = ship.vessel.L, ship.vessel.B
    c_land, n_land = hull_land_nearest(world.land, eta, world.perimeter)
    d_c = hull_circle_clearance(eta, L, B, world.circles.centres, world.circles.radii)
    c_circ = jnp.min(jnp.where(world.circles.mask, d_c, jnp.inf))
    if _has_polygons(world):
        d_p = hull_polygon_clearance(eta, L, B, world.polygons)
        c_poly = jnp.min(jnp.where(world.polygons.mask, d_p, jnp.inf))
    else:
        d_p, c_poly = jnp.zeros((0,), eta.dtype), jnp.asarray(jnp.inf, eta.dtype)
    return jnp.minimum(c_land, jnp.minimum(c_circ, c_poly)), c_land, n_land, d_c, d_p


@named
def _where(c, a, b):
    return jax.tree_util.tree_map(lambda u, v: jnp.where(c, u, v), a, b)


def mission_init(ship: Ship, world: MissionWorld, gains: MissionGains, x0: PlantState, start_phase: int = TRANSIT,
                 k_stop: int = 2**31 - 1) -> MissionState:
    """Initial mission state.  ``start_phase`` TRANSIT (at x0's speed, surge integrator preset to
    hold it) or BERTH (DP from x0 straight to P_b^f, the thesis's §8.4 set-up)."""
    dt = x0.eta.dtype
    u0 = x0.nu[0]
    ll = gains.low_level
    integ0 = damping_force(ship.vessel, jnp.stack([u0, 0.0 * u0, 0.0 * u0]))[0] / (ll.Kp_s * ll.Ki_s)
    c, s = trig.cos(x0.eta[2]), trig.sin(x0.eta[2])
    v_ned = jnp.stack([c * x0.nu[0] - s * x0.nu[1], s * x0.nu[0] + c * x0.nu[1], x0.nu[2]])
    berth = start_phase == BERTH
    t_enter = jnp.full(4, -1.0, dt).at[start_phase].set(0.0)
    _, land_d, land_n, d_c, d_p = _clearance_parts(ship, world, x0.eta)
    z = jnp.zeros((), dt)
    return MissionState(
        k=jnp.asarray(0, jnp.int32), k_stop=jnp.asarray(k_stop, jnp.int32), phase=jnp.asarray(start_phase, jnp.int32), status=jnp.asarray(RUNNING, jnp.int32),
        dp_on=jnp.asarray(berth), idx=jnp.asarray(0, jnp.int32), integ=jnp.where(berth, 0.0, integ0).astype(dt),
        e_int=z, r_prev=z, ref=RefModelState(x0.eta, v_ned, jnp.zeros(3, dt)), z=jnp.zeros(3, dt), dwell=z,
        land_d=jnp.asarray(land_d, dt), land_n=jnp.asarray(land_n, dt), hull_d_c=d_c.astype(dt), hull_d_p=d_p.astype(dt),
        min_clearance=jnp.asarray(jnp.inf, dt), max_heading_dev=z, sum_e2=z, max_abs_e=z,
        n_follow=jnp.asarray(0, jnp.int32), t_enter=t_enter, t_end=jnp.asarray(-1.0, dt), t_berth=jnp.asarray(-1.0, dt),
        sailed=z, vpm_steps=jnp.asarray(0, jnp.int32), max_v_near_berth=jnp.asarray(-1.0, dt),
        stop=jnp.zeros((), bool), hold=x0.eta, stop_reason=jnp.asarray(STOP_NONE, jnp.int32), stop_obstacle=jnp.asarray(-1, jnp.int32),
        planned_c=jnp.zeros(d_c.shape, bool), planned_p=jnp.zeros(d_p.shape, bool), u_cap=jnp.asarray(jnp.inf, dt),
        traffic=None if world.traffic is None else TrafficState(z, jnp.ones((), dt), jnp.zeros(world.traffic.mask.shape, bool),
                                                                jnp.asarray(jnp.inf, dt)),
        dp_state=None if gains.dp_law is None else gains.dp_law.init(gains.dp_params, x0),
        mpc=MPCCommand.idle(dt) if gains.avoidance == "gmpc" else None)


def true_plant(ship: Ship, world: MissionWorld) -> Ship:
    """The ship the hull integrates: the controllers' nominal ``ship`` with ``world.model``'s error."""
    return ship.replace(vessel=world.model.apply(ship.vessel))


def _path_following_loops(ship: Ship, gains: MissionGains, params: MissionParams, x: PlantState, integ, stop, g: Guidance,
                          saturated, dt, tau_wind):
    """The low-level loops under the guidance: yaw-rate control (3.7) for N, the surge-speed PI (3.9)
    for X (from the integrator ``integ``), the sway assist for Y (off while the VPM steers; while a
    stop, ``stop``, brakes, Y damps the sway speed over ground instead, τ_Y = −M22 ·
    :data:`STOP_SWAY_RATE` · v, with the scaling allocation at most the tunnel's rated thrust), minus the measured-wind feed-forward.  Returns (τ_pf (3,) in N, N,
    N·m; the surge integrator after this step)."""
    eta, nu = x.eta, x.nu
    e, chi_p, active = g.e, g.chi_p, g.active
    tau_ll, integ = low_level_tau(gains.low_level, nu, g.r_d, g.u_d, integ, saturated, dt)  # yaw rate 3.7, surge PI 3.9
    X, N = tau_ll[0], tau_ll[2]
    # sway assist at low speed: e (starboard of the path) seen in the body frame
    n_path = jnp.stack([-trig.sin(chi_p), trig.cos(chi_p)])  # unit normal to starboard of the path
    e_y = e * (-trig.sin(eta[2]) * n_path[0] + trig.cos(eta[2]) * n_path[1])
    v_ned = jnp.stack([trig.cos(eta[2]) * nu[0] - trig.sin(eta[2]) * nu[1], trig.sin(eta[2]) * nu[0] + trig.cos(eta[2]) * nu[1]])
    e_dot = jnp.sum(v_ned * n_path)
    e_dot_y = e_dot * (-trig.sin(eta[2]) * n_path[0] + trig.cos(eta[2]) * n_path[1])
    fade = jnp.clip((params.sway_speed - nu[0]) / (0.5 * params.sway_speed), 0.0, 1.0)
    M22 = ship.vessel.m + ship.vessel.A22
    Y = -fade * M22 * (params.sway_omega**2 * e_y + 2.0 * params.sway_omega * e_dot_y)
    # braking: no sideways drift towards what the ship stopped for.  The redistributing allocation
    # serves surge and yaw first; with the scaling one the sway demand is held to the tunnel's
    # rated thrust, so that it never starves the astern thrust
    Y_stop = -M22 * STOP_SWAY_RATE * nu[1]
    if ship.allocation == "scale":
        Y_stop = jnp.clip(Y_stop, -ship.thrusters.tun_max, ship.thrusters.tun_max)
    if g.share is None:
        Y = jnp.where(stop, Y_stop, jnp.where(active, 0.0, Y))
    else:  # relaxed (berthjax.relaxation): the assist fades as the VPM's share of the command grows
        Y = jnp.where(stop, Y_stop, (1.0 - g.share) * Y)
    return jnp.stack([X, Y, N]) - gains.wind_ff * tau_wind, integ  # measured-wind feed-forward


def path_following_loops(ship: Ship, world: MissionWorld, params: MissionParams, dt, integ0=0.0) -> Controller:
    """The mission's loops under its guidance layer as a controller of :mod:`berthjax.control`:
    yaw-rate control (3.7), the surge-speed PI (3.9, frozen while the allocation saturates), the
    sway assist below ``params.sway_speed`` and the feed-forward of the wind load measured in
    ``world.env`` (weight ``gains.wind_ff``).  Params :class:`MissionGains`; state the surge
    integrator (from ``integ0``, m; the mission's ``m0.integ``); ``obs.reference`` the
    :class:`Guidance` that :func:`berthjax.mission.transit.transit_guidance` commands (the sway
    assist needs its cross-track error and path course, not only the set-points).  Info: {}."""

    def init(gains, x0):
        return jnp.asarray(integ0, x0.eta.dtype)

    def step(gains, integ, obs: Observation):
        x = obs.x
        tau_wind = wind_force(ship.vessel, world.env, x.eta[2], x.nu)
        tau, integ = _path_following_loops(ship, gains, params, x, integ, jnp.zeros((), bool), obs.reference, obs.report.scale < 1.0,
                                           dt, tau_wind)
        return tau, integ, {}

    return Controller(init, step)


class Command(NamedTuple):
    """What the mission's law decided at one step — handed to its supervisor with the step's
    outcome: the guidance ``g`` (after a stop's brake and the host's speed cap), the surge
    integrator, whether the ship was path following, the DP state (on, hold pose, reference model,
    PID integral, a protocol law's state) and the commanded τ (N, N, N·m)."""

    g: Guidance
    integ: jnp.ndarray
    following: jnp.ndarray
    dp_on: jnp.ndarray
    hold: jnp.ndarray
    ref: RefModelState
    z: jnp.ndarray
    dp_state: Any
    tau_cmd: jnp.ndarray


def mission_weather(world: MissionWorld):
    """``t -> Environment``: the world's weather with the gusts' wind speed at t (s), never below 0."""
    return lambda t: world.env.replace(wind_speed=jnp.maximum(world.env.wind_speed + world.gusts.speed(t), 0.0))


def mission_law(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, dt, ref_mats=None, window: int = 32,
                guidance: bool = True, multi: bool = False):
    """The mission's controller as a law of :func:`berthjax.simulate.closed_loop`:
    ``law(t, x, c, report) -> (τ_cmd, c, Command)`` with ``c`` the :class:`MissionState` (multi-rate:
    ``(MissionState, Guidance held since the last tick)``).  Guidance (LOS, VPM, speed profile,
    SB-MPC — or the held set-points) → the low-level loops (3.7, 3.9) or DP with the reference model
    (7.1, 7.5) after the handover; the phase logic is the supervisor's (:func:`mission_supervisor`)."""
    ref_mats = ref_model_matrices(gains.ref, dt) if ref_mats is None else ref_mats
    hold_lim = hold_force_limit(ship.thrusters)  # once, not per step
    approach_lim = approach_force_limit(ship.thrusters)

    def law(t, x, c, rep):
        m, held = c if multi else (c, None)
        dtype = x.eta.dtype
        eta, nu = x.eta, x.nu
        saturated = rep.scale < 1.0
        following = ~m.dp_on if guidance else jnp.zeros((), bool)
        if held is not None:
            g = held
        else:
            g = _guidance(ship, world, gains, params, x, m, t, dt, window) if guidance else _no_guidance(m, dtype)
        if guidance:  # a stop asked for: brake, heading held, until DP takes over to hold; a speed cap from the host
            g = g._replace(u_d=jnp.where(m.stop, 0.0, jnp.minimum(g.u_d, m.u_cap)), r_d=jnp.where(m.stop, 0.0, g.r_d))
        if g.traffic is not None:  # the clearance to traffic is tracked every step, not only at guidance ticks
            g = g._replace(traffic=g.traffic.replace(min_cpa=m.traffic.min_cpa))
        tau_wind = wind_force(ship.vessel, world.env, eta[2], nu)
        if guidance:
            tau_pf, integ = _path_following_loops(ship, gains, params, x, m.integ, m.stop, g, saturated, dt, tau_wind)
        else:
            tau_pf, integ = jnp.zeros(3, dtype), m.integ

        # --- DP with the reference model (APPROACH after the handover, BERTH, DONE) --------------
        active = g.active
        handover = (following & (m.phase == APPROACH) & (g.s_rem <= params.handover_distance) & ~active) if guidance else ~m.dp_on
        c_, s_ = trig.cos(eta[2]), trig.sin(eta[2])
        v_ned = jnp.stack([c_ * nu[0] - s_ * nu[1], s_ * nu[0] + c_ * nu[1], nu[2]])
        # a stopping ship slow enough over ground or through the water: DP holds it where it is.
        # Through the water ν_r = ν − ν_c (thesis eq. 3.2): a ship whose sway is left free drifts
        # with the current at V_c over ground; one whose sway is held is near rest over ground
        u_c, v_c = current_body(world.env, eta[2])
        slow = jnp.minimum(jnp.sqrt((nu[0] - u_c) ** 2 + (nu[1] - v_c) ** 2 + 1e-12), jnp.sqrt(nu[0] ** 2 + nu[1] ** 2 + 1e-12))
        hold_now = following & m.stop & (slow < STOP_HOLD_SPEED)
        handover = handover | hold_now
        hold = jnp.where(hold_now, eta, m.hold)
        ref0 = _where(handover, RefModelState(eta, v_ned, jnp.zeros_like(eta)), m.ref)
        z0 = jnp.where(handover, 0.0, m.z)
        dp_on = m.dp_on | handover
        target = jnp.where(m.stop, hold, jnp.where(m.phase >= BERTH, world.berth_final, world.berth_initial))
        ref = ref_model_step(gains.ref, ref0, target, dt, ref_mats)
        # holding where a stop ended: the surge force within what the azimuths give either way
        # without turning (dp.hold_force_limit: a moving hand-over can otherwise limit-cycle); the
        # approach's DP to the initial berthing point: that, and sway and yaw within what the
        # thrusters give in each axis alone (dp.approach_force_limit: else the allocation scales
        # the surge force away with them)
        lim = jnp.where(m.stop, hold_lim.astype(dtype), jnp.where(m.phase == APPROACH, approach_lim.astype(dtype),
                                                                   jnp.finfo(dtype).max))
        if gains.dp_law is None:  # the nonlinear PID (7.5)
            tau_dp, z = dp_control(gains.dp, eta, nu, ref, z0, saturated, dt, tau_wind_hat=gains.wind_ff * tau_wind, tau_max=lim)
            dp_state = m.dp_state
        else:  # a DP law of the control protocol (MissionGains.dp_law), restarted at the handover
            s0 = _where(handover, gains.dp_law.init(gains.dp_params, x), m.dp_state)
            tau_dp, dp_state, _ = gains.dp_law.step(gains.dp_params, s0, Observation(t, x, rep, reference=ref, tau_wind=tau_wind))
            tau_dp = jnp.clip(tau_dp, -lim, lim)
            z = m.z
        tau_cmd = jnp.where(dp_on, tau_dp, tau_pf)
        return tau_cmd, c, Command(g, integ, following, dp_on, hold, ref, z, dp_state, tau_cmd)

    return law


def mission_supervisor(ship: Ship, world: MissionWorld, params: MissionParams, dt, multi: bool = False):
    """The mission's phase logic, termination and metrics as the supervisor of
    :func:`berthjax.simulate.closed_loop`: ``(t⁺, x, c, report, x⁺, report⁺, Command) -> (x⁺, c⁺,
    report⁺, MissionRecord)`` on the new state — TRANSIT → APPROACH → BERTH → DONE, the collision
    check (hull outline to land, obstacles, traffic), BERTHED / COLLIDED / DIVERGED / STOPPED; a
    terminated mission is frozen (only the step counter moves)."""

    def supervise(t1, x, c, rep, x1, rep1, cmd: Command):
        m = c[0] if multi else c
        g = cmd.g
        idx, e, u_stop, u_d, r_d, active, e_int, ts = g.idx, g.e, g.u_stop, g.u_d, g.r_d, g.active, g.e_int, g.traffic
        eta, nu = x.eta, x.nu
        dp_on, hold, ref, following = cmd.dp_on, cmd.hold, cmd.ref, cmd.following
        finite = jnp.all(jnp.isfinite(x1.eta)) & jnp.all(jnp.isfinite(x1.nu))
        eta1 = jnp.where(finite, x1.eta, eta)
        nu1 = jnp.where(finite, x1.nu, nu)
        clear, land_d1, land_n1, d_c1, d_p1 = _clearance_parts(ship, world, eta1)
        if world.traffic is not None:
            c_tr = traffic_clearance(ship, world, eta1, t1)
            clear = jnp.minimum(clear, c_tr)
            ts = ts.replace(min_cpa=jnp.minimum(ts.min_cpa, c_tr))
        speed1 = jnp.sqrt(nu1[0] ** 2 + nu1[1] ** 2 + 1e-12)
        phase = m.phase
        phase = jnp.where((phase == TRANSIT) & (u_stop < params.cruise_speed), APPROACH, phase)
        d_i = jnp.sqrt(jnp.sum((eta1[:2] - world.berth_initial[:2]) ** 2) + 1e-12)
        aligned = (m.phase == APPROACH) & dp_on & (d_i <= params.align_position) & (
            jnp.abs(wrap_angle(eta1[2] - world.berth_initial[2])) <= params.align_heading) & (speed1 <= params.align_speed)
        phase = jnp.where(aligned, BERTH, phase)
        d_f = jnp.sqrt(jnp.sum((eta1[:2] - world.berth_final[:2]) ** 2) + 1e-12)
        in_tol = (m.phase == BERTH) & (d_f <= params.berth_position) & (
            jnp.abs(wrap_angle(eta1[2] - world.berth_final[2])) <= params.berth_heading) & (speed1 <= params.berth_speed) & (
            jnp.abs(nu1[2]) <= params.berth_yaw_rate)
        d_h = jnp.sqrt(jnp.sum((eta1[:2] - hold[:2]) ** 2) + 1e-12)
        in_hold = m.stop & dp_on & (d_h <= STOP_HOLD_RADIUS) & (speed1 <= params.berth_speed) & (jnp.abs(nu1[2]) <= params.berth_yaw_rate)
        dwell = jnp.where(in_tol | in_hold, m.dwell + dt, 0.0)
        berthed = in_tol & (dwell >= params.berth_dwell - 0.5 * dt)
        stopped = in_hold & (dwell >= params.berth_dwell - 0.5 * dt) & (m.stop_reason != STOP_PAUSE)
        phase = jnp.where(berthed, DONE, phase)
        status = jnp.where(~finite, DIVERGED, jnp.where(clear < 0.0, COLLIDED, jnp.where(berthed, BERTHED,
                                                                                        jnp.where(stopped, STOPPED, RUNNING))))

        running = (m.status == RUNNING) & (m.k < m.k_stop)
        dev = jnp.abs(wrap_angle(eta1[2] - ref.eta_d[2]))
        follow_now = running & following
        new = MissionState(
            k=m.k + 1, k_stop=m.k_stop, phase=phase, status=status, dp_on=dp_on, idx=idx, integ=cmd.integ, e_int=e_int, r_prev=r_d, ref=ref,
            z=cmd.z, dwell=dwell, land_d=land_d1, land_n=land_n1, hull_d_c=d_c1, hull_d_p=d_p1,
            min_clearance=jnp.minimum(m.min_clearance, clear),
            max_heading_dev=jnp.where(dp_on, jnp.maximum(m.max_heading_dev, dev), m.max_heading_dev),
            sum_e2=m.sum_e2 + jnp.where(follow_now, e * e, 0.0), max_abs_e=jnp.where(follow_now, jnp.maximum(m.max_abs_e, jnp.abs(e)), m.max_abs_e),
            n_follow=m.n_follow + follow_now.astype(jnp.int32),
            t_enter=jnp.where((jnp.arange(4) == phase) & (phase != m.phase), t1, m.t_enter),
            t_end=jnp.where(status != RUNNING, t1, m.t_end),
            t_berth=jnp.where(berthed, t1 - dwell + dt, m.t_berth),
            sailed=m.sailed + speed1 * dt, vpm_steps=m.vpm_steps + active.astype(jnp.int32),
            max_v_near_berth=jnp.where(d_f <= NEAR_BERTH_M, jnp.maximum(m.max_v_near_berth, jnp.abs(nu1[1])), m.max_v_near_berth),
            stop=m.stop, hold=hold, stop_reason=m.stop_reason, stop_obstacle=m.stop_obstacle, planned_c=m.planned_c, planned_p=m.planned_p,
            u_cap=m.u_cap, traffic=ts, dp_state=cmd.dp_state, mpc=m.mpc)
        # a terminated mission is frozen (only the step counter moves)
        m_out = _where(running, new, m.replace(k=m.k + 1))
        x_out = _where(running & finite, x1, x)
        rep_out = _where(running, rep1, rep)
        record = MissionRecord(t=t1, x=x_out, phase=m_out.phase, e=e, clearance=clear, eta_d=m_out.ref.eta_d, u_d=u_d,
                               vpm_active=active, tau_cmd=cmd.tau_cmd, tau=rep_out.tau)
        return x_out, ((m_out,) + tuple(c[1:]) if multi else m_out), rep_out, record

    return supervise


def mission_step(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState,
                 rep: StepReport, dt, ideal: bool = False, P=None, ref_mats=None, window: int = 32, plant: Ship | None = None,
                 guidance: bool = True, held: Guidance | None = None):
    """One step of the mission: :func:`mission_law` → allocation/actuators/hull of the true plant in
    the gusting weather → :func:`mission_supervisor` (:func:`berthjax.simulate.loop_step`, the step
    :func:`simulate_mission`'s closed loop scans).

    ``plant``: the true plant (the nominal ship with the world's model error), precomputed by
    :func:`simulate_mission` once per scan; computed here when None.  ``guidance`` (static): False
    for a mission without path following — the DP controller commands from the first step (a
    mission not yet in DP is handed over at once, from where it is), and no path, VPM or speed
    profile is computed.  For a mission that starts in DP (``start_phase`` BERTH) both give the same
    motion, metrics and berth (to float rounding: XLA fuses the two programs differently), and
    ``guidance=False`` skips the work the dead branch costs under ``vmap`` (2.5× less forward time,
    3.7× less for a gradient; ``berthjax bench``).  ``held``: the guidance computed at the last
    tick of multi-rate guidance (``params.guidance_every``), used instead of computing it.

    Returns (x⁺, m⁺, rep⁺, record)."""
    t = m.k.astype(x.eta.dtype) * dt
    multi = held is not None
    plant = true_plant(ship, world) if plant is None else plant
    law = mission_law(ship, world, gains, params, dt, ref_mats, window, guidance, multi)
    supervise = mission_supervisor(ship, world, params, dt, multi)
    x1, c, rep1, record = loop_step(plant, law, x, (m, held) if multi else m, rep, t, mission_weather(world), dt, ideal, P,
                                    world.model.thrust, supervise)
    return x1, (c[0] if multi else c), rep1, record
