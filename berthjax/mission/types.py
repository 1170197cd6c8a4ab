"""The mission's types: phases and statuses, parameters (:class:`MissionParams`), gains (:class:`MissionGains`),
the world it runs in (:class:`MissionWorld`), the scan's state (:class:`MissionState`, :class:`TrafficState`), the
per-step record (:class:`MissionRecord`) and the guidance layer's output (:class:`Guidance`)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax.numpy as jnp

from ..capability import REFERENCE_TURN_RADII as TURN_RADII  # the default ship's R(u) (berthjax.capability)
from ..capability import TURN_SPEEDS, capability, gain_scales, is_reference_ship
from ..dp import DPGains
from ..environment import Environment
from ..guidance import LOSParams
from ..land import LandField
from ..low_level import LowLevelGains
from ..path import Path
from ..pytree import pytree_dataclass, static_field
from ..reference_model import RefModelParams, RefModelState
from ..simulate import PlantState, Ship
from ..traffic import Targets
from ..uncertainty import Gusts, ModelError
from ..geometry import Circles, Polygons
from ..vpm import VPMParams


TRANSIT, APPROACH, BERTH, DONE = 0, 1, 2, 3
NEAR_BERTH_M = 5.0  # m: "near the berth", where the sway speed is scored (the DP target: |v| <= 0.1 m/s there)


PHASES = ("transit", "approach", "berth", "done")


RUNNING, BERTHED, COLLIDED, DIVERGED, STOPPED = 0, 1, 2, 3, 4


STATUSES = ("running", "berthed", "collided", "diverged", "stopped")
AVOIDANCE_MODES = ("harbour", "thesis", "gmpc")
"""What :attr:`MissionGains.avoidance` may be."""

OUTCOMES = ("timeout", "berthed", "collided", "diverged", "stopped")
"""A finished mission's outcome by its final status code (still running at the end = timeout): the
``status`` of result.json and the Monte-Carlo status counts.  ``stopped``: a stop was asked for
(:attr:`MissionState.stop`, e.g. by the re-planner of :mod:`berthjax.replan` when no safe passage
is left), and the ship braked and held its position with DP for ``berth_dwell`` s."""


STOP_NONE, STOP_BLOCKED, STOP_UNSAFE, STOP_PAUSE, STOP_TRAFFIC = 0, 1, 2, 3, 4
STOP_REASONS = ("", "passage blocked by obstacle {k}", "no safe way past obstacle {k}", "", "traffic did not clear in {k} s")
"""Why a mission stopped (:attr:`MissionState.stop_reason`; ``{k}`` the obstacle, 1-based).
``STOP_PAUSE``: a stop that does not end the mission — the ship brakes and holds until the host
resumes it (the re-planner's stop-and-go when a new route cannot be flown at speed)."""
STOP_HOLD_SPEED = 0.3  # m/s: a stopping ship is handed to DP, to hold where it is, below this speed (over ground or through the water)
STOP_SWAY_RATE = 0.05
"""1/s: while a stopping ship brakes, its sway speed over ground v is damped, τ_Y = −M22 · rate · v
(time constant 20 s): the ship is fully actuated, so it need not drift sideways with the wind and
current towards what it stopped for while its surge speed comes down (measured before: up to
0.9 m/s of drift in 0.3 m/s current and 10 m/s wind, the hull coming to rest 1.1 m off an obstacle)."""
STOP_HOLD_RADIUS = 5.0  # m: the hold counts as held within this of the hold pose (and at berth_speed, berth_yaw_rate)


def outcome(status) -> str:
    """The outcome name (:data:`OUTCOMES`) of a final status code."""
    return OUTCOMES[int(status)]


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
        vpm_planned_clearance: an obstacle the path was re-planned round (:attr:`MissionState.planned_c`)
            engages the VPM only within this hull clearance (m): the VPM as the last resort.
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
        traffic_omega_max: the SB-MPC's turn-rate limit for its predictions (rad/s; the seed's ship
            0.0026, another ship its own U/R(U), :meth:`for_ship`).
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
    vpm_planned_clearance: jnp.ndarray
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
    traffic_omega_max: jnp.ndarray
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
            vpm_trigger=_f(37.9 / 2 + 60.0), vpm_activation=_f(800.0), probe_distance=_f(500.0), vpm_planned_clearance=_f(40.0), vpm_speed=_f(2.0), vpm_waypoint_ahead=_f(600.0), offtrack_distance=_f(150.0),
            align_position=_f(5.0), align_heading=_f(d(2.0)), align_speed=_f(0.2),
            berth_position=_f(0.5), berth_heading=_f(d(0.5)), berth_speed=_f(0.05), berth_yaw_rate=_f(d(0.05)),
            berth_dwell=_f(30.0), traffic_omega_max=_f(0.0026))

    @classmethod
    def for_ship(cls, ship: Ship, cruise_speed: float = 4.0) -> "MissionParams":
        """:meth:`default` with the ship's own turning capability R(u), its beam in the blocking test
        and its yaw-rate limit in the SB-MPC (:mod:`berthjax.capability`); for the seed's ship exactly
        :meth:`default`."""
        p = cls.default(cruise_speed)
        if is_reference_ship(ship):
            return p
        cap = capability(ship, cruise_speed)
        return p.replace(turn_radii=_f(cap.turn_radii), vpm_trigger=_f(cap.blocking_margin), traffic_omega_max=_f(cap.omega_max))


@pytree_dataclass
class MissionGains:
    """Every controller's parameters: LOS (Table 8.1), low level (Table 8.1), VPM (Table 8.2),
    DP (Table 8.4 + integral action), reference model (Table 8.5), and the wind
    feed-forward weight of both the path-following and the DP commands (0 = off, 1 = cancel
    the measured wind load; the yaw-rate controller 3.7 has no integral action, so without it a
    10 m/s beam wind leaves a steady course error of several degrees).

    ``dp_law`` (static; default None = the nonlinear PID 7.5 with ``dp``) replaces the DP law of the
    APPROACH/BERTH/DONE phases by any :class:`berthjax.control.Controller` — yours included — with
    ``dp_params`` as its params: at every DP step it gets an :class:`~berthjax.control.Observation`
    whose ``reference`` is the mission's reference model (7.1) and ``tau_wind`` the measured wind load,
    and returns τ; its state is re-initialised (``dp_law.init``) at the handover to DP.

    ``relax`` (default None = the hard laws) a :class:`berthjax.relaxation.Relaxation`: the VPM's
    switches smoothed for gradient tuning (:mod:`berthjax.relaxation`; never in a flown mission).

    ``avoidance`` (static, :data:`AVOIDANCE_MODES`): ``"gmpc"`` the gradient MPC
    (:mod:`berthjax.gradient_mpc`; its decisions between segments, :func:`berthjax.mission.mpc.run_batch`,
    held in :attr:`MissionState.mpc`) in place of the VPM; ``"harbour"`` (default) the mission's VPM — on
    the hull-outline distances, steering the course over ground, with land repulsion, the bow ray to
    land, the land-aware rotor, the blocking and course tests and the obstacle brake
    (:mod:`berthjax.mission.guidance`); ``"thesis"`` the thesis's VPM as it stands (§6,
    :func:`berthjax.avoidance.thesis_vpm_command`: point distances, heading, the waypoint one
    sensor range ahead, every obstacle in the local space, none of the harbour add-ons, no
    clustering) over the same path following, speed profile and DP — the baseline the harbour
    method is measured against (``experiments/mission_obstacles.py --method thesis``).

    ``gmpc`` (default None = :meth:`berthjax.gradient_mpc.GMPCParams.default` for the ship) a dict
    of overrides of the gradient MPC's cost parameters (:data:`berthjax.gradient_mpc.TUNABLE`: names
    → values), which :func:`berthjax.mission.mpc.run_batch` applies — the ``[gmpc]`` table of a
    gains file, as ``berthjax tune harbour`` writes it.  A value with a leading axis of the batch's
    size gives every mission its own (a tuner's perturbed candidates flown side by side)."""

    los: LOSParams
    low_level: LowLevelGains
    vpm: VPMParams
    dp: DPGains
    ref: RefModelParams
    wind_ff: jnp.ndarray
    dp_params: Any = None
    dp_law: Any = static_field(default=None)
    relax: Any = None
    avoidance: str = static_field(default="harbour")
    gmpc: Any = None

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
    t_berth (s, −1 = not berthed), sailed (m), vpm_steps, max_v_near_berth: the largest sway speed
    |v| (m/s) within :data:`NEAR_BERTH_M` of the final berth pose (−1 = never that close).
    stop: a stop is asked for (set from outside the scan, between segments): the speed set-point
    is 0, and below :data:`STOP_HOLD_SPEED` (over ground or through the water) DP takes over to hold ``hold`` (the pose there, [N, E, ψ]; its surge force within
    :func:`berthjax.dp.hold_force_limit`);
    held for ``berth_dwell`` s the mission ends ``stopped``.  stop_reason (:data:`STOP_REASONS`) and
    stop_obstacle (the obstacle's index, −1 = none) say why.  planned_c (K,), planned_p (P,): the
    circles and polygons the current path was planned round (set from outside the scan by the
    re-planner, :mod:`berthjax.replan`); they engage the VPM only once the hull comes within
    ``MissionParams.vpm_planned_clearance`` of them (the path already keeps the ship off them, and
    the VPM steering the other way round an obstacle than the path does is worse than either).
    mpc: with ``MissionGains.avoidance = "gmpc"`` the gradient MPC's held decision
    (:class:`MPCCommand`, set from outside the scan; None otherwise).
    u_cap: a speed limit (m/s) set from outside the scan (the re-planner slows a ship that could
    not make its new route at speed; +inf = none).  A stopping ship brakes with its heading held
    (yaw-rate set-point 0, so that the yaw demand does not starve the astern thrust: the scaling
    allocation scales all of τ when one thruster saturates) and its sway speed over ground damped
    (:data:`STOP_SWAY_RATE`; with the scaling allocation at most the tunnel thruster's rated thrust).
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
    max_v_near_berth: jnp.ndarray
    stop: jnp.ndarray = None
    hold: jnp.ndarray = None
    stop_reason: jnp.ndarray = None
    stop_obstacle: jnp.ndarray = None
    planned_c: jnp.ndarray = None
    planned_p: jnp.ndarray = None
    u_cap: jnp.ndarray = None
    traffic: "TrafficState | None" = None
    dp_state: Any = None
    mpc: "MPCCommand | None" = None


@pytree_dataclass
class TrafficState:
    """The SB-MPC's behaviour against the world's traffic (:mod:`berthjax.sbmpc`): course offset
    χ_ca (rad) from the path's course and propulsion factor P, the targets it is engaged with (M,),
    and the smallest hull-to-hull clearance to any target so far (m)."""

    offset: jnp.ndarray
    factor: jnp.ndarray
    engaged: jnp.ndarray
    min_cpa: jnp.ndarray


@pytree_dataclass
class MPCCommand:
    """The gradient MPC's decision held by the scan (``MissionGains.avoidance = "gmpc"``; set from
    outside between segments by :func:`berthjax.mission.mpc.run_batch`): course offset (rad) added
    to the LOS course, propulsion factor (the speed set-point is at most factor × cruise speed), and
    whether the MPC is in command (else the mission's LOS and speed profile, as with no obstacle)."""

    offset: jnp.ndarray
    factor: jnp.ndarray
    active: jnp.ndarray

    @classmethod
    def idle(cls, dtype=jnp.float32) -> "MPCCommand":
        return cls(jnp.zeros((), dtype), jnp.ones((), dtype), jnp.zeros((), bool))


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


class Guidance(NamedTuple):
    """What the path-following and collision-avoidance layer hands the low-level loops (one step):
    path segment ``idx``, cross-track error ``e`` (m), path course χ_p and curvature κ (rad, 1/m),
    remaining path ``s_rem`` (m), the stopping-profile speed ``u_stop`` (m/s), the speed and
    yaw-rate set-points ``u_d`` (m/s), ``r_d`` (rad/s), whether the VPM is in command, the
    integral-LOS state ``e_int`` (m) after this step, the traffic state, and — only with
    :attr:`MissionGains.relax` — the VPM's share of the command in [0, 1] (None: ``active`` decides)."""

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
    share: Any = None


def _has_polygons(world: MissionWorld) -> bool:
    """Whether the world has polygon slots at all (a static shape: scenarios without polygon
    obstacles get none, and their step traces no polygon geometry)."""
    return world.polygons is not None and world.polygons.mask.shape[-1] > 0
