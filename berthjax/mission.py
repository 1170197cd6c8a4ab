"""The whole berthing mission — follow, avoid, approach, berth — as one ``lax.scan``.

Pure JAX: one step of the mission is :func:`mission_step`, a function of the
ship, the world (path, obstacles, land, berth poses, weather), the gains and
the mission parameters, all explicit pytrees; :func:`simulate_mission` scans
it.  One mission or a ``vmap`` batch of ten thousand run the same code, and
``jax.grad`` flows through it.  Planning (A*) happens once before, in numpy
(:mod:`berthjax.runner`).

Phases and their transitions (``phase`` is recorded each step):

``TRANSIT``
    Path following (thesis §5: LOS guidance, eq. 5.1–5.3, yaw-rate control
    3.7, surge PI 3.9) at the cruise speed.  Whenever the VPM's local space
    (§6.5–6.6) holds an unforeseen obstacle the VPM's yaw-rate command
    (6.22–6.28) replaces the LOS one.  The speed set-point comes from
    :func:`speed_setpoint`.
``APPROACH``
    Entered when the stopping profile towards the path's end falls below the
    cruise speed, i.e. ``s_rem < handover_distance + (U² − u_h²)/(2·decel)``:
    the speed is brought down along the last part of the path.  When the
    remaining path is shorter than ``handover_distance`` (and the VPM is not
    active) the DP controller takes over (``dp_on``): the reference model
    (7.1) starts from the ship's current pose and velocity and is driven to
    the initial berthing point P_b^i with the berth heading — the heading
    turns parallel to the quay while the ship slows to a stop.
``BERTH``
    Entered once the ship is within ``align_position`` m, ``align_heading``
    and ``align_speed`` of P_b^i: the reference model is re-targeted at the
    final pose P_b^f (the thesis's sideways step, §8.4) and the nonlinear
    PID (7.5) follows it.
``DONE``
    Berthed: within ``berth_position`` m, ``berth_heading``, ``berth_speed``
    m/s and ``berth_yaw_rate`` of P_b^f continuously for ``berth_dwell`` s.

Rates: by default every part runs every step (dt = 0.1 s, the thesis's single-rate loop).  With
``MissionParams.guidance_every`` = G > 1 the guidance layer (:func:`_guidance`: projection, LOS, VPM,
speed profile, SB-MPC) runs once per G steps and its set-points are held in between — a scan of
guidance ticks over a scan of G steps — while the low-level loops, DP, plant, collision check and
phase logic run every step.  A mission in DP from the start needs no guidance at all
(``guidance=False``, :func:`needs_guidance`).

Termination (``status``): ``BERTHED``; ``COLLIDED`` when the hull rectangle
touches land (signed-distance field, :mod:`berthjax.land`) or an obstacle;
``DIVERGED`` when the state turns non-finite.  A terminated mission is frozen
(the plant state stops changing), so the result does not depend on how many
steps are scanned after it ended — which is also what lets the host run the
scan in segments and stop early.  Still running at the end = timeout.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import trig
from ._xp import interp, wrap_angle
from .allocation import pseudo_inverse
from .capability import REFERENCE_TURN_RADII as TURN_RADII  # the default ship's R(u) (berthjax.capability)
from .capability import TURN_SPEEDS, capability, gain_scales, is_reference_ship
from .collision import hull_circle_clearance, hull_polygon_clearance
from .dp import DPGains, dp_control
from .environment import Environment
from .guidance import LOSParams, los_yaw_rate
from .land import LandField, hull_land_nearest, ray_to_land, sample_sdf
from .low_level import LowLevelGains, surge_speed_pi, yaw_rate_control
from .path import Path, arc_interp, project
from .pytree import pytree_dataclass, static_field
from .reference_model import RefModelParams, RefModelState, ref_model_matrices, ref_model_step
from .simulate import PlantState, Ship, StepReport, _join, _split, step
from .traffic import Targets, cpa
from .uncertainty import Gusts, ModelError
from .vessel import damping_force, wind_force
from .vpm import (Circles, Polygons, VPMParams, course_relevance, obstacle_accel, obstacle_geometry, pass_side_vector, polygon_edges,
                  rotor_direction, vpm_accel, yaw_rate_command)

__all__ = ["TRANSIT", "APPROACH", "BERTH", "DONE", "PHASES", "RUNNING", "BERTHED", "COLLIDED", "DIVERGED", "STATUSES",
           "MissionParams", "MissionGains", "MissionWorld", "MissionState", "MissionRecord", "TrafficState", "speed_setpoint",
           "mission_init", "mission_step", "simulate_mission", "true_plant", "clearance", "yaw_rate_capability", "curve_speed",
           "land_aware_rotor", "blocking_obstacles", "TURN_SPEEDS", "TURN_RADII", "simulate_batch", "init_batch", "needs_guidance", "Guidance", "BLOCK", "WORLD_AXES"]

TRANSIT, APPROACH, BERTH, DONE = 0, 1, 2, 3
PHASES = ("transit", "approach", "berth", "done")
RUNNING, BERTHED, COLLIDED, DIVERGED = 0, 1, 2, 3
STATUSES = ("running", "berthed", "collided", "diverged")




def _f(v):
    return jnp.asarray(v, jnp.float32)


@pytree_dataclass
class MissionParams:
    """Mission logic (speeds m/s, distances m, angles rad, accelerations m/s², times s).

    Attributes:
        cruise_speed: U, the transit speed set-point.
        decel: the deceleration the speed profile plans with (well inside the ~0.05 m/s² that
            2 × 1.2 MN astern thrust gives this ship).
        speed_lead: the speed profile plans to be at each limit ``speed_lead`` seconds early
            (azimuths need ~36 s to turn astern, and the surge loop lags), i.e. it looks from a point
            u·speed_lead further along the path.
        turn_speeds, turn_radii: the ship's steady turning radius R(u) (m) at full yaw moment against
            surge speed u (m/s), measured with :func:`berthjax.manoeuvres.turning_circle` (default:
            the seed's ship, with TA: 43 m at 0.5 m/s, 199 m at 2 m/s, 1515 m at 4 m/s —
            ``experiments/turning_capability.py``; :meth:`for_ship` measures another ship's,
            :mod:`berthjax.capability`).  The yaw rate the ship can sustain is
            u/R(u), divided by ``turn_margin``; it limits the LOS and VPM yaw-rate commands (and the
            VPM's ω_max and α_max scale with it), and a bend of curvature κ ahead limits the speed
            to the u with turn_margin·R(u) = 1/|κ|.
        min_speed: floor of the curvature speed limit (steerage).
        handover_distance, handover_speed: remaining path length at which DP takes over, and the
            speed the profile plans to have there.
        brake_speed, brake_margin, brake_cone: obstacle braking — an obstacle in the local space within
            ±brake_cone of the heading limits the speed to √(brake_speed² + 2·decel·(d − brake_margin)).
        los_lookahead_time, los_lookahead_min: the LOS lookahead Δ scales with speed,
            Δ = clip(u·T, Δ_min, Δ_thesis): the thesis's Δ = 600 m at 4 m/s is T = 150 s; at the 1.5 m/s of
            a harbour U-turn on a 250 m radius a 600 m lookahead would cut the bend.  T ≤ 0 keeps Δ fixed.
        los_integral_time, los_integral_limit: integral LOS (Børhaug, Pavlov & Pettersen 2008;
            Fossen 2011 §10.3.2): the LOS law's cross-track error becomes e + (1/T_i)∫e dt, the
            integral clipped to ±limit (m) and frozen while the VPM steers, in bends (|κ| > 1/1500 m) and
            farther than 100 m off the path (conditional integration against wind-up).  The thesis's law has no
            integral action anywhere between the path and the rudder-like yaw moment, so a current's
            Munk moment leaves a steady offset (≈100 m at 0.3 m/s in Rijeka ×10).  T_i ≤ 0 disables it.
        land_margin: near land the speed is limited to √(brake_speed² + 2·decel·(d − land_margin)), d
            the hull's clearance to land: this ship's yaw authority collapses above ~2.5 m/s (the bow
            tunnel's effect fades with speed and the allocation scales the whole τ to what it can
            give — the 1500 m turning circle), so near land it must be slow enough to turn.
        sway_omega, sway_speed: sway assist — the ship is fully actuated, so below ``sway_speed`` the
            path follower also pushes sideways towards the path with a PD on the cross-track error,
            τ_Y = −M22 (ω² e_y + 2ω ė_y) (e_y the error's body-y component, ω = sway_omega), faded in
            linearly as u falls from sway_speed to half of it (beyond the thesis: its path following
            used surge and yaw only, which in a 0.3 m/s current at 1.5 m/s drifts 200 m in a U-turn).
            sway_omega = 0 disables it.
        vpm_trigger, vpm_activation: an obstacle in the local space only engages the VPM if it blocks
            the planned path — its boundary comes within ``vpm_trigger`` of the path over the next
            sensor range — and the hull is within ``vpm_activation`` of it.  The thesis engaged the
            VPM for anything within 1500 m; in a harbour that abandons the planner's safe path
            for obstacles that are not in the way, or not yet (then the VPM's waypoint attraction
            steers across piers the planner went round).
        probe_distance: while the VPM steers, a ray from the bow along the course over ground (as
            wide as the beam) is traced through the land field this far; land it hits is a virtual
            obstacle: repulsive (6.5) along the ray, and a rotor (6.18) towards whichever side of
            the hit point has more water.  The nearest-point repulsion alone reacts too late for
            a ship whose turning circle at 2 m/s is 200 m across.
        vpm_speed: speed limit while the VPM is in command (a slower ship turns on a tighter circle).
        vpm_waypoint_ahead: arc length from the ship's projection to the VPM's waypoint.  The thesis
            puts it one sensor range (1500 m) ahead, which is right in open water; in a harbour the
            straight line to a point 1500 m further along a bending fairway crosses the land the
            planner went round (the corner-cutting the thesis saw in Fig. 8.15), so the default is
            the LOS lookahead Δ = 600 m.
        offtrack_distance: off the planned path the planner's clearance guarantee is gone, so the
            speed limit falls linearly from U at e = 0 to brake_speed at |e| = offtrack_distance.
        align_position, align_heading, align_speed: P_b^i reached (APPROACH → BERTH).
        berth_position, berth_heading, berth_speed, berth_yaw_rate, berth_dwell: berthed (BERTH → DONE).
        look_ahead: number of path samples the speed profile looks at (static).
        guidance_every: multi-rate guidance (static): the guidance layer — path projection, LOS,
            the VPM with its local space, land probe and blocking test, the speed profile, the
            SB-MPC — runs once every ``guidance_every`` steps and its set-points (r_d, u_d) are held
            in between (zero-order hold), while the low-level loops, DP, reference model, plant,
            collision check and phase logic run every step.  1 (the default) is the thesis's
            single-rate loop at dt; 10 runs the guidance at 1 Hz, the usual rate of a ship's
            guidance and collision avoidance, for large studies (``berthjax bench``: the step's
            cost).  Scanned segments must be whole multiples of it.
    """

    cruise_speed: jnp.ndarray
    decel: jnp.ndarray
    speed_lead: jnp.ndarray
    turn_speeds: jnp.ndarray
    turn_radii: jnp.ndarray
    turn_margin: jnp.ndarray
    min_speed: jnp.ndarray
    handover_distance: jnp.ndarray
    handover_speed: jnp.ndarray
    brake_speed: jnp.ndarray
    brake_margin: jnp.ndarray
    brake_cone: jnp.ndarray
    los_lookahead_time: jnp.ndarray
    los_lookahead_min: jnp.ndarray
    los_integral_time: jnp.ndarray
    los_integral_limit: jnp.ndarray
    land_margin: jnp.ndarray
    sway_omega: jnp.ndarray
    sway_speed: jnp.ndarray
    vpm_trigger: jnp.ndarray
    vpm_activation: jnp.ndarray
    probe_distance: jnp.ndarray
    vpm_speed: jnp.ndarray
    vpm_waypoint_ahead: jnp.ndarray
    offtrack_distance: jnp.ndarray
    align_position: jnp.ndarray
    align_heading: jnp.ndarray
    align_speed: jnp.ndarray
    berth_position: jnp.ndarray
    berth_heading: jnp.ndarray
    berth_speed: jnp.ndarray
    berth_yaw_rate: jnp.ndarray
    berth_dwell: jnp.ndarray
    look_ahead: int = static_field(default=32)
    guidance_every: int = static_field(default=1)

    @classmethod
    def default(cls, cruise_speed: float = 4.0) -> "MissionParams":
        d = math.radians
        return cls(
            cruise_speed=_f(cruise_speed), decel=_f(0.01), speed_lead=_f(60.0),
            turn_speeds=_f(TURN_SPEEDS), turn_radii=_f(TURN_RADII), turn_margin=_f(1.5), min_speed=_f(0.8),
            handover_distance=_f(250.0), handover_speed=_f(1.0),
            brake_speed=_f(1.5), brake_margin=_f(300.0), brake_cone=_f(d(30.0)),
            los_lookahead_time=_f(150.0), los_lookahead_min=_f(300.0), los_integral_time=_f(300.0), los_integral_limit=_f(150.0),
            land_margin=_f(150.0), sway_omega=_f(0.01), sway_speed=_f(2.5),
            vpm_trigger=_f(37.9 / 2 + 60.0), vpm_activation=_f(800.0), probe_distance=_f(500.0), vpm_speed=_f(2.0), vpm_waypoint_ahead=_f(600.0), offtrack_distance=_f(150.0),
            align_position=_f(5.0), align_heading=_f(d(2.0)), align_speed=_f(0.2),
            berth_position=_f(0.5), berth_heading=_f(d(0.5)), berth_speed=_f(0.05), berth_yaw_rate=_f(d(0.05)),
            berth_dwell=_f(30.0))

    @classmethod
    def for_ship(cls, ship: Ship, cruise_speed: float = 4.0) -> "MissionParams":
        """:meth:`default` with the ship's own turning capability R(u) and its beam in the blocking
        test (:mod:`berthjax.capability`); for the seed's ship exactly :meth:`default`."""
        p = cls.default(cruise_speed)
        if is_reference_ship(ship):
            return p
        cap = capability(ship, cruise_speed)
        return p.replace(turn_radii=_f(cap.turn_radii), vpm_trigger=_f(cap.blocking_margin))


@pytree_dataclass
class MissionGains:
    """Every controller's parameters: LOS (Table 8.1), low level (Table 8.1), VPM (Table 8.2),
    DP (Table 8.4 + integral action), reference model (Table 8.5), and the wind
    feed-forward weight of both the path-following and the DP commands (0 = off, 1 = cancel
    the measured wind load; the yaw-rate controller 3.7 has no integral action, so without it a
    10 m/s beam wind leaves a steady course error of several degrees)."""

    los: LOSParams
    low_level: LowLevelGains
    vpm: VPMParams
    dp: DPGains
    ref: RefModelParams
    wind_ff: jnp.ndarray

    @classmethod
    def default(cls, ship: Ship) -> "MissionGains":
        """The thesis's guidance, low-level and VPM gains (Tables 8.1, 8.2); for DP and the reference
        model the gradient-tuned gains (:meth:`DPGains.tuned_with_ta`, :meth:`RefModelParams.tuned`,
        from ``experiments/tune_dp.py``) with integral action — the thesis had to leave it out with
        TA (its allocation gave no saturation signal; ours does, so the integrator has anti-windup)
        — and the wind feed-forward on.  Table 8.4's gains (K_d,ψ = 6·10⁵ N·m·s/rad, 10⁴ times under
        critical damping for this ship's M66 = 4·10¹¹ kg·m²) let the heading lag 15° behind the
        45° turn at P_b^i and put the stern on the quay; the pole-placed starting point of the
        tuning (:meth:`DPGains.pole_placement`) berths but lets the heading deviate 1.7°."""
        if is_reference_ship(ship):
            return cls(LOSParams.thesis(ship), LowLevelGains.thesis(ship), VPMParams.thesis(), DPGains.tuned_with_ta(),
                       RefModelParams.tuned(),
                       _f(1.0))
        # another ship: the same loops at the same natural frequencies (gains ∝ M_ii), the VPM's
        # limits and clustering gap from its own capability (berthjax.capability)
        cap = capability(ship)
        r, r11, r66 = gain_scales(ship)
        ll = LowLevelGains.thesis(ship)
        ll = ll.replace(Kp_r=ll.Kp_r * r66, Kp_s=ll.Kp_s * r11)
        dp = DPGains.tuned_with_ta()
        dp = dp.replace(Kp=dp.Kp * r, Kd=dp.Kd * r, Ki=dp.Ki * r)
        vpm = VPMParams.thesis(omega_max=cap.omega_max, alpha_max=cap.alpha_max, min_gap=cap.vpm_min_gap)
        return cls(LOSParams.thesis(ship), ll, vpm, dp, RefModelParams.tuned(), _f(1.0))


@pytree_dataclass
class MissionWorld:
    """What the mission runs in: the planned path, unforeseen obstacles (padded), land, the berth
    poses P_b^i and P_b^f ([N, E, ψ], m and rad), the weather, the hull's perimeter samples
    (body frame, m; :func:`berthjax.land.hull_perimeter_body`), and what the controllers do not
    know (:mod:`berthjax.uncertainty`): the plant's model error and the wind gusts; and other ships
    (:class:`berthjax.traffic.Targets` at t = 0, constant velocity; None = no traffic, and the step
    does no traffic work at all)."""

    path: Path
    circles: Circles
    polygons: Polygons
    land: LandField
    berth_initial: jnp.ndarray
    berth_final: jnp.ndarray
    env: Environment
    perimeter: jnp.ndarray
    model: ModelError
    gusts: Gusts
    traffic: Targets | None = None


@pytree_dataclass
class MissionState:
    """Controller and bookkeeping state carried by the scan (plant state is separate).

    k: step counter; k_stop: the mission is frozen from this step on (its duration); phase, status (ints above); dp_on: DP in command; idx: path segment;
    integ: surge PI integrator (m); e_int: integral-LOS term (m); r_prev: last yaw-rate command (rad/s); ref: reference model;
    z: DP integrator (NED, m·s, m·s, rad·s); dwell: time within the berthing tolerances (s);
    land_d, land_n: the hull's clearance to land (m) and the outward normal there, and hull_d_c (K,),
    hull_d_p (P,) its clearances to each circle and polygon, at the current pose (computed once per
    step, by the termination check of the step before).
    Metrics: min_clearance (m), max_heading_dev (rad, while DP is active), sum_e2 (m²·steps) and
    max_abs_e (m) of the cross-track error while following the path, n_follow (steps),
    t_enter (4,) time each phase was entered (s, −1 = never), t_end (s, −1 = running),
    t_berth (s, −1 = not berthed), sailed (m), vpm_steps.
    """

    k: jnp.ndarray
    k_stop: jnp.ndarray
    phase: jnp.ndarray
    status: jnp.ndarray
    dp_on: jnp.ndarray
    idx: jnp.ndarray
    integ: jnp.ndarray
    e_int: jnp.ndarray
    r_prev: jnp.ndarray
    ref: RefModelState
    z: jnp.ndarray
    dwell: jnp.ndarray
    land_d: jnp.ndarray
    land_n: jnp.ndarray
    hull_d_c: jnp.ndarray
    hull_d_p: jnp.ndarray
    min_clearance: jnp.ndarray
    max_heading_dev: jnp.ndarray
    sum_e2: jnp.ndarray
    max_abs_e: jnp.ndarray
    n_follow: jnp.ndarray
    t_enter: jnp.ndarray
    t_end: jnp.ndarray
    t_berth: jnp.ndarray
    sailed: jnp.ndarray
    vpm_steps: jnp.ndarray
    traffic: "TrafficState | None" = None


@pytree_dataclass
class TrafficState:
    """The SB-MPC's behaviour against the world's traffic (:mod:`berthjax.sbmpc`): course offset
    χ_ca (rad) from the path's course and propulsion factor P, the targets it is engaged with (M,),
    and the smallest hull-to-hull clearance to any target so far (m)."""

    offset: jnp.ndarray
    factor: jnp.ndarray
    engaged: jnp.ndarray
    min_cpa: jnp.ndarray


TRAFFIC_DECIDE_EVERY = 50  # steps between SB-MPC decisions (5 s at dt = 0.1 s)
LAND_COST = 20.0  # SB-MPC hazard of a behaviour predicted to bring the hull near land (at t_ref; falls as (t_ref/t)^p)


def _traffic_positions(tg: Targets, t):
    return tg.replace(position=tg.position + t * tg.velocity())


def _traffic_control(ship: Ship, world: MissionWorld, params: "MissionParams", m: "MissionState", eta, nu, chi_p, t, following,
                     vpm_active, r_d, u_d, w_max):
    """Traffic in the transit and approach phases: the encounter loop's SB-MPC
    (:mod:`berthjax.encounter`) takes the yaw-rate and speed commands while it is engaged with a
    target and the VPM is not acting on a static obstacle (the nearer danger); its predictions
    start from the mission's speed set-point and it also scores grounding on the land field.  Returns
    (r_d, u_d, new TrafficState)."""
    from .colregs import SAFE, ColregsParams, classify, give_way
    from .encounter import COURSE_GAIN, PAST_AND_CLEAR_M
    from .sbmpc import SBMPCParams, select_behaviour

    ts = m.traffic
    tg = _traffic_positions(world.traffic, t)
    L = ship.vessel.L
    cp = ColregsParams.default(L)
    sb = SBMPCParams.default(L)
    v_own = jnp.stack([trig.cos(eta[2]) * nu[0] - trig.sin(eta[2]) * nu[1], trig.sin(eta[2]) * nu[0] + trig.cos(eta[2]) * nu[1]])
    chi = trig.atan2(v_own[1], v_own[0] + 1e-9)
    U = jnp.sqrt(jnp.sum(v_own**2) + 1e-12)
    t_cpa, d_cpa, rng = cpa(tg, eta[:2], v_own)
    code = classify(cp, eta[:2], chi, U, tg.position, tg.course, tg.speed, t_cpa, d_cpa)
    act = give_way(cp, code, t_cpa, d_cpa) & tg.mask
    past = (t_cpa <= 0.0) & (rng > PAST_AND_CLEAR_M)
    engaged = (ts.engaged | act) & ~past & tg.mask & following
    on = jnp.any(engaged) & ~vpm_active
    half_l = 0.5 * L

    def grounding(pos, tt):  # land (which the SB-MPC's targets do not include) within half a ship length + 50 m
        d = sample_sdf(world.land, pos[..., 0], pos[..., 1])
        hit = jax.nn.sigmoid((half_l + 50.0 - d) / 20.0)
        return LAND_COST * jnp.max(hit * (sb.t_ref / tt[None, :]) ** sb.p, axis=1)

    def choose(_):
        off, fac, _h = select_behaviour(sb, eta[:2], chi, U, chi_p, u_d, tg.position, tg.velocity(), tg.mask,
                                        ((code != SAFE) | engaged) & tg.mask, ts.offset, ts.factor, chi_p, extra_cost=grounding)
        return jnp.where(on, off, 0.0).astype(ts.offset.dtype), jnp.where(on, fac, 1.0).astype(ts.factor.dtype)

    # the 27 predicted behaviours only at decision steps (a real branch for one mission; vmapped it evaluates both)
    decide = (m.k % TRAFFIC_DECIDE_EVERY) < params.guidance_every  # the tick whose hold spans the decision step
    off, fac = jax.lax.cond(decide, choose, lambda _: (ts.offset, ts.factor), None)
    r_c = jnp.clip(COURSE_GAIN * wrap_angle(chi_p + off - chi), -w_max, w_max)
    r_d = jnp.where(on, r_c, r_d)
    u_d = jnp.where(on, jnp.minimum(u_d, fac * params.cruise_speed), u_d)
    return r_d, u_d, TrafficState(off, fac, engaged, ts.min_cpa)


def _traffic_clearance(ship: Ship, world: MissionWorld, eta, t):
    """Smallest hull-to-hull clearance (m) between the own hull at η and the traffic at time t."""
    from .traffic import poa_polygons

    tg = _traffic_positions(world.traffic, t)
    hulls = poa_polygons(tg, jnp.zeros_like(tg.speed), 0.0, 0.0)
    return jnp.min(jnp.where(tg.mask, hull_polygon_clearance(eta, ship.vessel.L, ship.vessel.B, hulls), jnp.inf))


@pytree_dataclass
class MissionRecord:
    """Per-step record: t (s), plant state, phase, cross-track e (m), hull clearance (m), η_d,
    speed set-point u_d (m/s), VPM active, commanded / produced τ."""

    t: jnp.ndarray
    x: PlantState
    phase: jnp.ndarray
    e: jnp.ndarray
    clearance: jnp.ndarray
    eta_d: jnp.ndarray
    u_d: jnp.ndarray
    vpm_active: jnp.ndarray
    tau_cmd: jnp.ndarray
    tau: jnp.ndarray


def clearance(ship: Ship, world: MissionWorld, eta):
    """Hull-outline clearance (m) to land, circles and polygons (negative = contact)."""
    return _clearance_parts(ship, world, eta)[0]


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


def _has_polygons(world: MissionWorld) -> bool:
    """Whether the world has polygon slots at all (a static shape: scenarios without polygon
    obstacles get none, and their step traces no polygon geometry)."""
    return world.polygons is not None and world.polygons.mask.shape[-1] > 0


def _path_end(path: Path):
    return path.s[path.n_valid - 1]


def yaw_rate_capability(params: MissionParams, u):
    """The yaw rate (rad/s) the ship can sustain at surge speed u: u / (turn_margin·R(u))."""
    r_tab = jnp.asarray(params.turn_speeds[1:]) / jnp.asarray(params.turn_radii[1:])
    speeds = params.turn_speeds[1:]
    return interp(jnp.abs(u), jnp.asarray(speeds), [r_tab], method="compare_all")[0] / params.turn_margin


def curve_speed(params: MissionParams, kappa):
    """The highest speed (m/s) at which the ship can turn on radius 1/|κ| (with the margin)."""
    R = 1.0 / jnp.maximum(jnp.abs(kappa) * params.turn_margin, 1e-9)
    return interp(R, jnp.asarray(params.turn_radii), [jnp.asarray(params.turn_speeds)], method="compare_all")[0]


def speed_setpoint(params: MissionParams, path: Path, s_arc, s_rem, u=None):
    """Look-ahead surge speed set-point (m/s): min of the cruise speed, the curvature limit
    :func:`curve_speed` at ``look_ahead`` points ahead (reachable at ``decel``), and the stopping
    profile √(u_h² + 2·decel·(s_rem − d_h)) towards the handover point."""
    U = params.cruise_speed
    reach = (U * U - params.min_speed**2) / (2 * params.decel)  # how far ahead a bend can matter
    ahead = jnp.linspace(0.0, 1.0, params.look_ahead) * reach
    kap = jnp.abs(arc_interp(path, jnp.minimum(s_arc + ahead, _path_end(path)), [path.kappa])[0])
    u_curve = jnp.maximum(curve_speed(params, kap), params.min_speed)
    lead = 0.0 if u is None else jnp.maximum(u, 0.0) * params.speed_lead
    u_ahead = jnp.sqrt(u_curve**2 + 2 * params.decel * jnp.maximum(ahead - lead, 0.0))
    u_stop = jnp.sqrt(params.handover_speed**2 + 2 * params.decel * jnp.maximum(s_rem - lead - params.handover_distance, 0.0))
    return jnp.minimum(jnp.minimum(U, jnp.min(u_ahead)), u_stop), u_stop


def _obstacle_brake(params: MissionParams, world: MissionWorld, eta, vis_c, vis_p):
    """Speed limit (m/s) from visible obstacles ahead (within ±brake_cone of the heading)."""
    x = eta[:2]
    lim = jnp.asarray(jnp.inf, eta.dtype)
    for obs, vis in ((world.circles, vis_c), (world.polygons, vis_p))[:2 if _has_polygons(world) else 1]:
        d, _, centres, _, _ = obstacle_geometry(x, obs)
        # |bearing − ψ| ≤ cone as cos(bearing − ψ) ≥ cos(cone): no atan2 or angle wrapping
        rn, re = centres[:, 0] - x[0] + 1e-9, centres[:, 1] - x[1]
        cos_rel = (rn * trig.cos(eta[2]) + re * trig.sin(eta[2])) / jnp.sqrt(rn * rn + re * re)
        ahead = vis & (cos_rel >= trig.cos(params.brake_cone))
        u = jnp.sqrt(params.brake_speed**2 + 2 * params.decel * jnp.maximum(d - params.brake_margin, 0.0))
        lim = jnp.minimum(lim, jnp.min(jnp.where(ahead, u, jnp.inf)))
    return lim


def land_aware_rotor(world: MissionWorld, vpm: VPMParams, x, w):
    """(K,) forced rotor directions for the circles: the VPM's clustering rule applied to land.

    The discriminator (6.15–6.18) sends the ship round an obstacle the short way; if the water
    between the obstacle and land on that side is narrower than ``vpm.min_gap`` (the clustering
    gap: beam plus margins) while the other side is wider, the obstacle is treated as joined to
    the land and the ship is sent round the other side.  The gap on a side is the land field's
    distance at the obstacle's boundary point on that side, perpendicular to the waypoint
    direction (a lower bound on the passage width).  0 = keep the discriminator's choice."""
    from .land import sample_sdf

    c = world.circles
    s_plus = pass_side_vector(c.centres, w)
    p_plus = c.centres + c.radii[:, None] * s_plus
    p_minus = c.centres - c.radii[:, None] * s_plus
    K = c.radii.shape[0]
    g = sample_sdf(world.land, jnp.concatenate([p_plus[:, 0], p_minus[:, 0]]), jnp.concatenate([p_plus[:, 1], p_minus[:, 1]]))
    g_plus, g_minus = g[:K], g[K:]  # both sides in one call (one set of gathers)
    d0 = rotor_direction(x, c.centres, w)
    g_chosen = jnp.where(d0 > 0, g_plus, g_minus)
    g_other = jnp.where(d0 > 0, g_minus, g_plus)
    flip = (g_chosen < vpm.min_gap) & (g_other > g_chosen)
    return jnp.where(flip, -d0, 0.0)


def blocking_obstacles(params: MissionParams, world: MissionWorld, vpm: VPMParams, s_arc, hull_d_c, hull_d_p, x=None, chi=None):
    """((K,), (P,)) masks of the obstacles that block the way ahead — boundary within
    ``vpm_trigger`` of any of 24 points of the planned path over the next sensor range or, given
    the position ``x`` (N, E) and course over ground ``chi``, of 12 points of the ship's own
    course line over the next ``vpm_activation`` metres (a ship that lags behind a bend of the
    path sweeps water the path does not) — and within ``vpm_activation`` of the hull."""
    path = world.path
    s_q = jnp.minimum(s_arc + jnp.linspace(0.0, 1.0, 24) * vpm.sensor_range, _path_end(path))
    qn, qe = arc_interp(path, s_q, [path.points[:, 0], path.points[:, 1]])
    if x is not None:
        d = jnp.linspace(0.0, 1.0, 12) * params.vpm_activation
        qn, qe = jnp.concatenate([qn, x[0] + d * trig.cos(chi)]), jnp.concatenate([qe, x[1] + d * trig.sin(chi)])
    # minimum over squared distances, one square root per obstacle (this test ran 24 × (K + P·V)
    # square roots per step and was the mission step's most expensive part; see `berthjax bench`)
    c = world.circles
    cn, ce = c.centres[:, 0], c.centres[:, 1]
    d2 = None
    for k in range(qn.shape[0]):  # an element-wise chain of minima: XLA:CPU's reduction over the short axis was slower
        dn, de = cn - qn[k], ce - qe[k]
        d2 = dn * dn + de * de if d2 is None else jnp.minimum(d2, dn * dn + de * de)
    d_c = jnp.sqrt(d2 + 1e-9) - c.radii
    rel_c = (d_c <= params.vpm_trigger) & (hull_d_c <= params.vpm_activation)
    if not _has_polygons(world):
        return rel_c, jnp.zeros((0,), bool)
    d_p = _polygon_path_distance(world.polygons, jnp.stack([qn, qe], axis=-1))
    rel_p = (d_p <= params.vpm_trigger) & (hull_d_p <= params.vpm_activation)
    return rel_c, rel_p


def _polygon_path_distance(polys: Polygons, q):
    """(P,) smallest distance (m) from the points q (Q, 2) to each polygon's boundary, −1 where a
    point lies inside."""
    a, b = polygon_edges(polys)  # (P, V, 2)
    ab = b - a
    L2 = jnp.maximum(ab[..., 0] ** 2 + ab[..., 1] ** 2, 1e-9)  # (P, V)
    qn, qe = q[None, None, :, 0], q[None, None, :, 1]  # (1, 1, Q)
    an, ae = a[..., 0, None], a[..., 1, None]  # (P, V, 1)
    t = jnp.clip(((qn - an) * ab[..., 0, None] + (qe - ae) * ab[..., 1, None]) / L2[..., None], 0.0, 1.0)
    rn = qn - (an + t * ab[..., 0, None])
    re = qe - (ae + t * ab[..., 1, None])
    d2 = jnp.where(polys.vmask[..., None], rn * rn + re * re, jnp.inf)  # (P, V, Q)
    bn = b[..., 0, None]
    cond = (an > qn) != (bn > qn)
    den = jnp.where(jnp.abs(bn - an) > 1e-12, bn - an, 1e-12)
    xint = ae + (qn - an) * (b[..., 1, None] - ae) / den
    crossings = jnp.sum((polys.vmask[..., None] & cond & (qe < xint)).astype(jnp.int32), axis=1)  # (P, Q)
    inside = jnp.any((crossings % 2) == 1, axis=1)
    d = jnp.sqrt(jnp.min(jnp.min(d2, axis=1), axis=1) + 1e-9)
    return jnp.where(inside, -1.0, d)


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
        sailed=z, vpm_steps=jnp.asarray(0, jnp.int32),
        traffic=None if world.traffic is None else TrafficState(z, jnp.ones((), dt), jnp.zeros(world.traffic.mask.shape, bool),
                                                                jnp.asarray(jnp.inf, dt)))


def true_plant(ship: Ship, world: MissionWorld) -> Ship:
    """The ship the hull integrates: the controllers' nominal ``ship`` with ``world.model``'s error."""
    return Ship(world.model.apply(ship.vessel), ship.thrusters)


class Guidance(NamedTuple):
    """What the path-following and collision-avoidance layer hands the low-level loops (one step):
    path segment ``idx``, cross-track error ``e`` (m), path course χ_p and curvature κ (rad, 1/m),
    remaining path ``s_rem`` (m), the stopping-profile speed ``u_stop`` (m/s), the speed and
    yaw-rate set-points ``u_d`` (m/s), ``r_d`` (rad/s), whether the VPM is in command, the
    integral-LOS state ``e_int`` (m) after this step, and the traffic state."""

    idx: jnp.ndarray
    e: jnp.ndarray
    chi_p: jnp.ndarray
    kappa: jnp.ndarray
    s_rem: jnp.ndarray
    u_stop: jnp.ndarray
    u_d: jnp.ndarray
    r_d: jnp.ndarray
    active: jnp.ndarray
    e_int: jnp.ndarray
    traffic: "TrafficState | None"


def _no_guidance(m: MissionState, dtype) -> Guidance:
    """The guidance of a mission without path following (``guidance=False``): DP in command from the
    first step — no path, no VPM, zero set-points, the integral-LOS state kept."""
    z = jnp.zeros((), dtype)
    return Guidance(idx=m.idx, e=z, chi_p=z, kappa=z, s_rem=z, u_stop=z, u_d=z, r_d=z, active=jnp.zeros((), bool), e_int=m.e_int,
                    traffic=m.traffic)


def _guidance(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState, t, dt,
              window: int) -> Guidance:
    """Path following with the VPM (TRANSIT / APPROACH before the DP handover): projection on the
    path, LOS (5.1–5.3) with integral action, the VPM (6.22–6.28) with land awareness, the speed
    profile and its limits, and the SB-MPC against traffic; ``dt`` is the step of the integral-LOS state."""
    eta, nu = x.eta, x.nu
    path, vpm = world.path, gains.vpm
    idx, e, chi_p, kappa, s_arc = project(path, eta[0], eta[1], m.idx, window, back=4)
    s_end = _path_end(path)
    s_rem = jnp.maximum(s_end - s_arc, 0.0)
    ilos = params.los_integral_time > 0
    delta = jnp.where(params.los_lookahead_time > 0,
                      jnp.clip(nu[0] * params.los_lookahead_time, params.los_lookahead_min, gains.los.delta), gains.los.delta)
    r_los, _, _ = los_yaw_rate(gains.los.replace(delta=delta), e + jnp.where(ilos, m.e_int, 0.0), chi_p, kappa, eta[2], nu)
    s_w = jnp.minimum(s_arc + params.vpm_waypoint_ahead, s_end)  # the VPM's waypoint on the path (§6.6)
    w = jnp.stack(arc_interp(path, s_w, [path.points[:, 0], path.points[:, 1]]))
    # The VPM is a kinematic law for the velocity vector (Barisic 2012): steer the course over
    # ground χ = ψ + β (β the crab angle from current and wind), not the heading.
    U_g = jnp.sqrt(nu[0] ** 2 + nu[1] ** 2 + 1e-12)
    chi = eta[2] + trig.atan2(nu[1], jnp.maximum(nu[0], 0.0) + 1e-3)
    prefer = land_aware_rotor(world, vpm, eta[:2], w)
    hull_d_c, hull_d_p = m.hull_d_c, m.hull_d_p
    relevant = blocking_obstacles(params, world, vpm, s_arc, hull_d_c, hull_d_p, eta[:2], chi)
    half_b = 0.5 * ship.vessel.B  # and the VPM's course test (off at Table 8.2's values)
    polys = world.polygons if _has_polygons(world) else None
    relevant = (relevant[0] & course_relevance(vpm, eta[:2], chi, half_b, world.circles),
                relevant[1] if polys is None else relevant[1] & course_relevance(vpm, eta[:2], chi, half_b, polys))
    hull_d = (hull_d_c, hull_d_p)
    a, vis = vpm_accel(vpm, eta[:2], chi, world.circles, w, polygons=polys, prefer=prefer, hull_d=hull_d, relevant=relevant)
    # land, which the planner went round but the VPM's waypoint attraction does not know, repels
    # like an obstacle (6.5) from the hull point nearest to it (no rotor: land has no "other side")
    d_land, n_land = m.land_d, m.land_n
    a = a + obstacle_accel(vpm.A_o, jnp.maximum(d_land, 1e-3)[None], n_land[None, :])[0]
    # land straight ahead on the course: a virtual obstacle with a rotor towards the open side
    c_dir = jnp.stack([trig.cos(chi), trig.sin(chi)])
    bow = eta[:2] + 0.5 * ship.vessel.L * jnp.stack([trig.cos(eta[2]), trig.sin(eta[2])])
    t_hit = ray_to_land(world.land, bow, c_dir, params.probe_distance, 0.5 * ship.vessel.B)
    p_hit = bow + t_hit * c_dir
    perp = jnp.stack([-c_dir[1], c_dir[0]])  # to starboard of the course
    room_s, room_p = sample_sdf(world.land, jnp.stack([p_hit[0] + 200.0 * perp[0], p_hit[0] - 200.0 * perp[0]]),
                                jnp.stack([p_hit[1] + 200.0 * perp[1], p_hit[1] - 200.0 * perp[1]]))
    side = jnp.where(room_s >= room_p, 1.0, -1.0)
    ahead = t_hit < params.probe_distance
    d_hit = jnp.maximum(t_hit, 1.0)
    a_probe = obstacle_accel(vpm.A_o, d_hit[None], -c_dir[None, :])[0] + side * obstacle_accel(vpm.A_r, d_hit[None], perp[None, :])[0]
    a = a + jnp.where(ahead, a_probe, 0.0)
    K = world.circles.radii.shape[0]
    following = ~m.dp_on
    active = jnp.any(vis) & following
    w_max = yaw_rate_capability(params, nu[0])
    vpm_u = vpm.replace(omega_max=w_max, alpha_max=vpm.alpha_max * w_max / vpm.omega_max)
    r_vpm = yaw_rate_command(vpm_u, a, chi, U_g, jnp.where(m.vpm_steps > 0, m.r_prev, nu[2]), dt)
    r_vpm = jnp.where(active, r_vpm, 0.0)
    r_d = jnp.clip(jnp.where(active, r_vpm, r_los), -w_max, w_max)
    u_d, u_stop = speed_setpoint(params, path, s_arc, s_rem, nu[0])
    u_d = jnp.minimum(u_d, _obstacle_brake(params, world, eta, vis[:K], vis[K:]))
    u_d = jnp.where(active, jnp.minimum(u_d, params.vpm_speed), u_d)
    u_d = jnp.minimum(u_d, jnp.sqrt(params.brake_speed**2 + 2 * params.decel * jnp.maximum(d_land - params.land_margin, 0.0)))
    off = jnp.clip(jnp.abs(e) / params.offtrack_distance, 0.0, 1.0)
    u_d = jnp.minimum(u_d, params.cruise_speed - (params.cruise_speed - params.brake_speed) * off)
    ts = m.traffic
    if world.traffic is not None:
        r_d, u_d, ts = _traffic_control(ship, world, params, m, eta, nu, chi_p, t, following, active, r_d, u_d, w_max)
    # conditional integration: only on straight-ish legs and near the path (no wind-up in bends)
    integrate = following & ~active & ilos & (jnp.abs(e) < 100.0) & (jnp.abs(kappa) < 1.0 / 1500.0)
    e_int = jnp.where(integrate,
                      jnp.clip(m.e_int + e * dt / jnp.maximum(params.los_integral_time, 1e-3), -params.los_integral_limit,
                               params.los_integral_limit), m.e_int)
    return Guidance(idx, e, chi_p, kappa, s_rem, u_stop, u_d, r_d, active, e_int, ts)


def _path_following_loops(ship: Ship, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState, g: Guidance,
                          saturated, dt, tau_wind):
    """The low-level loops under the guidance: yaw-rate control (3.7) for N, the surge-speed PI (3.9)
    for X, the sway assist for Y, minus the measured-wind feed-forward.  Returns (τ_pf (3,) in N, N, N·m;
    the surge integrator after this step)."""
    eta, nu = x.eta, x.nu
    e, chi_p, active = g.e, g.chi_p, g.active
    N = yaw_rate_control(gains.low_level, nu[2], g.r_d)
    X, integ = surge_speed_pi(gains.low_level, nu[0], g.u_d, m.integ, saturated, dt)
    # sway assist at low speed: e (starboard of the path) seen in the body frame
    n_path = jnp.stack([-trig.sin(chi_p), trig.cos(chi_p)])  # unit normal to starboard of the path
    e_y = e * (-trig.sin(eta[2]) * n_path[0] + trig.cos(eta[2]) * n_path[1])
    v_ned = jnp.stack([trig.cos(eta[2]) * nu[0] - trig.sin(eta[2]) * nu[1], trig.sin(eta[2]) * nu[0] + trig.cos(eta[2]) * nu[1]])
    e_dot = jnp.sum(v_ned * n_path)
    e_dot_y = e_dot * (-trig.sin(eta[2]) * n_path[0] + trig.cos(eta[2]) * n_path[1])
    fade = jnp.clip((params.sway_speed - nu[0]) / (0.5 * params.sway_speed), 0.0, 1.0)
    M22 = ship.vessel.m + ship.vessel.A22
    Y = -fade * M22 * (params.sway_omega**2 * e_y + 2.0 * params.sway_omega * e_dot_y)
    Y = jnp.where(active, 0.0, Y)
    return jnp.stack([X, Y, N]) - gains.wind_ff * tau_wind, integ  # measured-wind feed-forward


def mission_step(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState,
                 rep: StepReport, dt, ideal: bool = False, P=None, ref_mats=None, window: int = 32, plant: Ship | None = None,
                 guidance: bool = True, held: Guidance | None = None):
    """One step of the mission: controllers → allocation/actuators/hull → phase logic → metrics.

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
    dtype = x.eta.dtype
    t = m.k.astype(dtype) * dt
    eta, nu = x.eta, x.nu
    saturated = rep.scale < 1.0
    ref_mats = ref_model_matrices(gains.ref, dt) if ref_mats is None else ref_mats

    following = ~m.dp_on if guidance else jnp.zeros((), bool)
    if held is not None:
        g = held
    else:
        g = _guidance(ship, world, gains, params, x, m, t, dt, window) if guidance else _no_guidance(m, dtype)
    idx, e, chi_p, kappa, s_rem, u_stop, u_d, r_d, active, e_int, ts = g
    if ts is not None:  # the clearance to traffic is tracked every step, not only at guidance ticks
        ts = ts.replace(min_cpa=m.traffic.min_cpa)
    tau_wind = wind_force(ship.vessel, world.env, eta[2], nu)
    if guidance:
        tau_pf, integ = _path_following_loops(ship, gains, params, x, m, g, saturated, dt, tau_wind)
    else:
        tau_pf, integ = jnp.zeros(3, dtype), m.integ

    # --- DP with the reference model (APPROACH after the handover, BERTH, DONE) ------------------
    handover = (following & (m.phase == APPROACH) & (s_rem <= params.handover_distance) & ~active) if guidance else ~m.dp_on
    c, s = trig.cos(eta[2]), trig.sin(eta[2])
    v_ned = jnp.stack([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])
    ref0 = _where(handover, RefModelState(eta, v_ned, jnp.zeros_like(eta)), m.ref)
    z0 = jnp.where(handover, 0.0, m.z)
    dp_on = m.dp_on | handover
    target = jnp.where(m.phase >= BERTH, world.berth_final, world.berth_initial)
    ref = ref_model_step(gains.ref, ref0, target, dt, ref_mats)
    tau_dp, z = dp_control(gains.dp, eta, nu, ref, z0, saturated, dt, tau_wind_hat=gains.wind_ff * tau_wind)

    tau_cmd = jnp.where(dp_on, tau_dp, tau_pf)
    # the true plant: the nominal ship with the world's model error, in the gusting wind
    plant = true_plant(ship, world) if plant is None else plant
    env_t = world.env.replace(wind_speed=jnp.maximum(world.env.wind_speed + world.gusts.speed(t), 0.0))
    x1, rep1 = step(plant, x, tau_cmd, env_t, dt, ideal, P, thrust_scale=world.model.thrust)

    # --- phase logic and termination on the new state ----------------------------------------------
    t1 = t + dt
    finite = jnp.all(jnp.isfinite(x1.eta)) & jnp.all(jnp.isfinite(x1.nu))
    eta1 = jnp.where(finite, x1.eta, eta)
    nu1 = jnp.where(finite, x1.nu, nu)
    clear, land_d1, land_n1, d_c1, d_p1 = _clearance_parts(ship, world, eta1)
    if world.traffic is not None:
        c_tr = _traffic_clearance(ship, world, eta1, t1)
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
    dwell = jnp.where(in_tol, m.dwell + dt, 0.0)
    berthed = in_tol & (dwell >= params.berth_dwell - 0.5 * dt)
    phase = jnp.where(berthed, DONE, phase)
    status = jnp.where(~finite, DIVERGED, jnp.where(clear < 0.0, COLLIDED, jnp.where(berthed, BERTHED, RUNNING)))

    running = (m.status == RUNNING) & (m.k < m.k_stop)
    dev = jnp.abs(wrap_angle(eta1[2] - ref.eta_d[2]))
    follow_now = running & following
    new = MissionState(
        k=m.k + 1, k_stop=m.k_stop, phase=phase, status=status, dp_on=dp_on, idx=idx, integ=integ, e_int=e_int, r_prev=r_d, ref=ref, z=z, dwell=dwell,
        land_d=land_d1, land_n=land_n1, hull_d_c=d_c1, hull_d_p=d_p1,
        min_clearance=jnp.minimum(m.min_clearance, clear),
        max_heading_dev=jnp.where(dp_on, jnp.maximum(m.max_heading_dev, dev), m.max_heading_dev),
        sum_e2=m.sum_e2 + jnp.where(follow_now, e * e, 0.0), max_abs_e=jnp.where(follow_now, jnp.maximum(m.max_abs_e, jnp.abs(e)), m.max_abs_e),
        n_follow=m.n_follow + follow_now.astype(jnp.int32),
        t_enter=jnp.where((jnp.arange(4) == phase) & (phase != m.phase), t1, m.t_enter),
        t_end=jnp.where(status != RUNNING, t1, m.t_end),
        t_berth=jnp.where(berthed, t1 - dwell + dt, m.t_berth),
        sailed=m.sailed + speed1 * dt, vpm_steps=m.vpm_steps + active.astype(jnp.int32), traffic=ts)
    # a terminated mission is frozen (only the step counter moves)
    m_out = _where(running, new, m.replace(k=m.k + 1))
    x_out = _where(running & finite, x1, x)
    rep_out = _where(running, rep1, rep)
    record = MissionRecord(t=t1, x=x_out, phase=m_out.phase, e=e, clearance=clear, eta_d=m_out.ref.eta_d, u_d=u_d,
                           vpm_active=active, tau_cmd=tau_cmd, tau=rep_out.tau)
    return x_out, m_out, rep_out, record


def _scan(f, carry, length: int):
    """``lax.scan(f, carry, None, length)`` with the carry's small vectors (η, ν, τ, …) split into
    scalar components (:func:`berthjax.simulate._split`): vmapped, each component is then its own
    contiguous (batch,) array and XLA:CPU fuses the step into element-wise loops."""
    parts0, treedef = _split(carry)

    def g(parts, _):
        c, y = f(_join(parts, treedef), None)
        return _split(c)[0], y

    parts, ys = jax.lax.scan(g, parts0, None, length=length)
    return _join(parts, treedef), ys


@partial(jax.jit, static_argnames=("n_steps", "ideal", "record", "window", "guidance"))
def simulate_mission(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x0: PlantState, m0: MissionState,
                     rep0: StepReport | None = None, n_steps: int = 1000, dt=0.1, ideal: bool = False, record: bool = True,
                     window: int = 32, guidance: bool = True):
    """Scan :func:`mission_step` ``n_steps`` times from (x0, m0, rep0); ``guidance=False`` for a
    mission in DP from the start (see :func:`mission_step`, :func:`needs_guidance`).

    Returns ((x, m, rep) final, MissionRecord stacked over the steps or None).  Calling it
    again with the returned final carry continues the same mission exactly (segments)."""
    rep0 = StepReport.idle(x0.eta.dtype) if rep0 is None else rep0
    P = None if ideal else pseudo_inverse(ship.thrusters)
    mats = ref_model_matrices(gains.ref, dt)
    plant = true_plant(ship, world)  # once per scan, not once per step

    G = params.guidance_every
    if not (isinstance(G, int) and G >= 1):
        raise ValueError(f"guidance_every must be a whole number of steps >= 1, got {G!r}")
    if guidance and G > 1 and n_steps % G:
        raise ValueError(f"n_steps = {n_steps} is not a whole number of guidance periods (guidance_every = {G})")

    def body(carry, held):
        x, m, rep = carry
        x, m, rep, rec = mission_step(ship, world, gains, params, x, m, rep, dt, ideal, P, mats, window, plant, guidance, held)
        return (x, m, rep), (rec if record else None)

    # reverse mode: each step is recomputed in the backward pass from its carry (jax.checkpoint)
    # instead of storing its ~1,000 intermediates — a per-step residual store each, which on XLA:CPU
    # cost more than the recomputation (`berthjax bench`), and memory stays at the carry per step
    if G == 1 or not guidance:
        return _scan(jax.checkpoint(lambda c, _: body(c, None)), (x0, m0, rep0), n_steps)

    def tick_body(carry, _):  # multi-rate: the guidance once, then G steps under its held set-points
        x, m, _ = carry
        held = _guidance(ship, world, gains, params, x, m, m.k.astype(x.eta.dtype) * dt, G * dt, window)
        return _scan(jax.checkpoint(lambda c, _: body(c, held)), carry, G)

    carry, recs = _scan(jax.checkpoint(tick_body), (x0, m0, rep0), n_steps // G)
    if record:
        recs = jax.tree_util.tree_map(lambda a: a.reshape((n_steps,) + a.shape[2:]), recs)
    return carry, recs


# ---------------------------------------------------------------------------------------------- batches
BLOCK = 8
"""Missions are always computed in blocks of this many, side by side (``vmap``), blocks one after
another (``lax.map``).  XLA:CPU may order floating-point operations differently for different batch
shapes, so the *same* compiled block shape is what makes a mission's trajectory bit-identical
whether it runs alone (padded to one block), inside a batch of ten thousand, or with any chunk size."""

WORLD_AXES = MissionWorld(path=None, circles=0, polygons=0, land=None, berth_initial=0, berth_final=0, env=0, perimeter=None,
                          model=0, gusts=0)
"""Default batch axes of a world: obstacles, berth poses, weather and model error per mission; the
path, the land field and the hull samples shared (one plan, one harbour)."""


def _leaf_flags(tree, axes):
    """A pytree like ``tree`` with True at the leaves that carry a batch axis (``axes`` is a prefix:
    None = shared, 0 = batched, or a dataclass of those)."""
    if axes is None or axes == 0:
        return jax.tree_util.tree_map(lambda _: axes == 0, tree)
    return jax.tree_util.tree_map(lambda ax, sub: _leaf_flags(sub, ax), axes, tree, is_leaf=lambda x: x is None or x == 0)


def _in_blocks(fn, args, axes, block: int, mesh):
    """Apply ``fn(*args)`` to a batch: leaves flagged by ``axes`` carry the batch on axis 0, the
    rest are shared.  The batch is padded to whole blocks of ``block`` (copies of item 0), each
    block is ``vmap``-ed, blocks run one after another (``lax.map``) — and, with a ``mesh``, the
    blocks are split over its devices (``jax.shard_map`` on the mesh's first axis)."""
    leaves, treedef = jax.tree_util.tree_flatten(args)
    flags = jax.tree_util.tree_leaves(tuple(_leaf_flags(a, ax) for a, ax in zip(args, axes)))
    assert len(flags) == len(leaves)
    n = next(a.shape[0] for a, f in zip(leaves, flags) if f)
    B = block
    nd = 1 if mesh is None else mesh.devices.size
    nb = -(-n // (B * nd)) * nd
    n_pad = nb * B

    def pad_block(a):
        k = n_pad - a.shape[0]
        a = a if k == 0 else jnp.concatenate([a, jnp.repeat(a[:1], k, axis=0)], axis=0)
        return a.reshape((nb, B) + a.shape[1:])

    mapped = [pad_block(a) for a, f in zip(leaves, flags) if f]
    shared = [a for a, f in zip(leaves, flags) if not f]
    in_axes = jax.tree_util.tree_unflatten(treedef, [0 if f else None for f in flags])
    vm = jax.vmap(fn, in_axes=in_axes)

    def blocks(mapped_, shared_):
        def block_fn(items):
            it, sh = iter(items), iter(shared_)
            full = [next(it) if f else next(sh) for f in flags]
            return vm(*jax.tree_util.tree_unflatten(treedef, full))

        return jax.lax.map(block_fn, mapped_)

    if mesh is None:
        out = blocks(mapped, shared)
    else:
        from jax.sharding import PartitionSpec as P
        spec = P(mesh.axis_names[0])
        out = jax.shard_map(blocks, mesh=mesh, in_specs=(spec, P()), out_specs=spec, check_vma=False)(mapped, shared)
    return jax.tree_util.tree_map(lambda a: a.reshape((n_pad,) + a.shape[2:])[:n], out)


@partial(jax.jit, static_argnames=("n_steps", "ideal", "record", "window", "axes", "block", "mesh", "guidance"))
def simulate_batch(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x0: PlantState, m0: MissionState,
                   rep0: StepReport | None = None, n_steps: int = 1000, dt=0.1, ideal: bool = False, record: bool = False,
                   window: int = 32, axes=(None, WORLD_AXES, None, None), block: int = BLOCK, mesh=None, guidance: bool = True):
    """:func:`simulate_mission` for a batch of N missions (leading axis on x0, m0, rep0 and on the
    ship / world / gains / params leaves marked 0 in ``axes``), in blocks of ``block``; with a
    ``mesh`` (a 1-D :class:`jax.sharding.Mesh`) the blocks are spread over its devices.

    Returns ((x, m, rep) final, records or None), each with the leading axis N.  Mission i's
    result does not depend on N, on its position in the batch, on its companions, nor on the
    number of devices."""
    n = jax.tree_util.tree_leaves(x0)[0].shape[0]
    rep0 = jax.vmap(lambda _: StepReport.idle(x0.eta.dtype))(jnp.arange(n)) if rep0 is None else rep0

    def one(s_, w, g, p, x, m, r):
        return simulate_mission(s_, w, g, p, x, m, r, n_steps=n_steps, dt=dt, ideal=ideal, record=record, window=window,
                                guidance=guidance)

    return _in_blocks(one, (ship, world, gains, params, x0, m0, rep0), tuple(axes) + (0, 0, 0), block, mesh)


def needs_guidance(m0: MissionState) -> bool:
    """Whether missions starting from ``m0`` (one, or a batch; concrete values) can ever need path
    following: False when every one is in DP already (DP never hands back), so that
    :func:`simulate_mission` / :func:`simulate_batch` can run with ``guidance=False``."""
    import numpy as np

    return not bool(np.all(np.asarray(m0.dp_on)))


@partial(jax.jit, static_argnames=("start_phase", "axes", "block", "mesh"))
def init_batch(ship: Ship, world: MissionWorld, gains: MissionGains, x0: PlantState, k_stop, start_phase: int = TRANSIT,
               axes=(None, WORLD_AXES, None), block: int = BLOCK, mesh=None):
    """:func:`mission_init` for a batch (leading axis on x0), computed in the same blocks as
    :func:`simulate_batch` so that a mission's initial state, too, is bit-identical alone or in a batch."""
    n = jax.tree_util.tree_leaves(x0)[0].shape[0]
    ks = jnp.broadcast_to(jnp.asarray(k_stop, jnp.int32), (n,))

    def one(s_, w, g, x, k):
        return mission_init(s_, w, g, x, start_phase, 0).replace(k_stop=k)

    return _in_blocks(one, (ship, world, gains, x0, ks), tuple(axes) + (0, 0), block, mesh)
