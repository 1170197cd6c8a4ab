"""Path following with the VPM taking over (thesis §8.3): one guidance-and-control step.

The thesis's collision-avoidance loop, one law (:func:`avoidance_control`) and its controller of the
:mod:`berthjax.control` protocol (:func:`vpm_avoidance`), shared by the chapter-8 scenarios
(:mod:`berthjax.scenarios`), the encounter simulator's VPM method and the VPM tuner
(:mod:`berthjax.tuning.vpm`):

* the Serret–Frenet projection on the path (window search around the last index) gives the
  cross-track error e (m), the path course and curvature, and the arc length s (m);
* the LOS path-following law (5.1–5.3) gives r_LOS;
* the VPM's waypoint is the path point one sensor range ahead of s (§6.6); its total control
  (6.4–6.18) over the local space (intersected with the course test of
  :func:`berthjax.vpm.course_relevance`, off at Table 8.2's values) gives r_VPM (6.23, limits
  6.27–6.28), used while that set is non-empty;
* the yaw-rate controller (3.7) and the surge speed PI (3.9, anti-windup from the allocation's
  saturation report) turn r_d and the speed set-point u_d into τ = [X, 0, N].

The hull's clearance to the obstacles (L × B rectangle at the true heading, m; negative =
overlap) is computed by :func:`hull_clearance`.
"""

from __future__ import annotations

import jax.numpy as jnp

from .control import Controller, Observation
from .geometry import Circles, Polygons, hull_circle_clearance, hull_polygon_clearance
from .guidance import LOSParams
from .low_level import LowLevelGains, low_level_tau
from .path import Path
from .path_following import cruise_integrator, los_command
from .pytree import pytree_dataclass
from .simulate import PlantState, Ship, StepReport
from .vessel import VesselParams
from .vpm import VPMParams, cluster, course_relevance, vpm_accel, yaw_rate_command

__all__ = ["AvoidanceState", "avoidance_init", "avoidance_control", "thesis_vpm_command", "hull_clearance", "AvoidanceParams", "VPMAvoidanceState",
           "vpm_avoidance"]


@pytree_dataclass
class AvoidanceState:
    """Controller state: last path index, surge PI integral (in the PI's units, eq. 3.9), last
    yaw-rate command r_d (rad/s; the VPM's rate limit 6.28 acts against it)."""

    idx: jnp.ndarray
    integ: jnp.ndarray
    r_prev: jnp.ndarray


def avoidance_init(ship: Ship, ll: LowLevelGains, u_d) -> AvoidanceState:
    """Start on the path's first point with the surge integral at the cruise-speed thrust."""
    return AvoidanceState(jnp.asarray(0, jnp.int32), cruise_integrator(ship.vessel, ll, u_d), jnp.float32(0.0))


def thesis_vpm_command(vpm: VPMParams, x: PlantState, circles: Circles, polygons: Polygons | None, w, r_prev, dt, half_beam,
                       prefer_polygons=None):
    """The thesis's VPM yaw-rate command as the thesis states it (§6): the total control (6.4–6.18)
    of the obstacles in the local space (sensor range, field of view, shadowing; point distances from
    the ship's centre, the heading ψ as the direction of motion; intersected with the course test
    of :func:`berthjax.vpm.course_relevance`, off at Table 8.2's values) and the waypoint ``w``
    (2,) [N, E] m, turned into r_c (6.23) with the limits 6.27–6.28 against ``r_prev`` (rad/s; the
    ship's own yaw rate when the VPM was not acting).  ``polygons`` may be None.  Returns
    (r_VPM rad/s, whether any obstacle is in the local space)."""
    relevant = (course_relevance(vpm, x.eta[:2], x.eta[2], half_beam, circles),
                None if polygons is None else course_relevance(vpm, x.eta[:2], x.eta[2], half_beam, polygons))  # all at Table 8.2's values
    a, vis = vpm_accel(vpm, x.eta[:2], x.eta[2], circles, w, polygons=polygons, relevant=relevant, prefer_polygons=prefer_polygons)
    active = jnp.any(vis)
    return yaw_rate_command(vpm, a, x.eta[2], x.nu[0], jnp.where(active, r_prev, x.nu[2]), dt), active


def avoidance_control(path: Path, los: LOSParams, ll: LowLevelGains, vpm: VPMParams, circles: Circles, polygons: Polygons,
                      x: PlantState, c: AvoidanceState, rep: StepReport, u_d, dt, half_beam,
                      prefer_polygons=None):
    """One step: (τ_cmd (3,) [N, N, N·m], new state, e (m), VPM active, s (m)).

    ``circles`` are the obstacles the VPM sees (already merged by :func:`berthjax.vpm.cluster`
    if clustering is used); ``half_beam`` (m) widens the course test of
    :func:`berthjax.vpm.course_relevance`; ``prefer_polygons`` (P,) optional forced rotor directions
    for the polygons (COLREGS, :mod:`berthjax.encounter`)."""
    lc = los_command(los, path, x.eta, x.nu, c.idx, 32)
    idx, e, s_arc, r_los = lc.idx, lc.e, lc.s, lc.r_d
    s_w = jnp.minimum(s_arc + vpm.sensor_range, path.s[path.n_valid - 1])  # waypoint one sensor range ahead (§6.6)
    w = jnp.stack([jnp.interp(s_w, path.s, path.points[:, 0]), jnp.interp(s_w, path.s, path.points[:, 1])])
    r_vpm, active = thesis_vpm_command(vpm, x, circles, polygons, w, c.r_prev, dt, half_beam, prefer_polygons)
    r_d = jnp.clip(jnp.where(active, r_vpm, r_los), -vpm.omega_max, vpm.omega_max)  # feasible yaw rate either way
    tau, integ = low_level_tau(ll, x.nu, r_d, u_d, c.integ, rep.scale < 1.0, dt)
    return tau, AvoidanceState(idx, integ, r_d), e, active, s_arc


@pytree_dataclass
class AvoidanceParams:
    """The avoidance loop's gains: LOS and low level (Table 8.1), VPM (Table 8.2)."""

    los: LOSParams
    low_level: LowLevelGains
    vpm: VPMParams

    @classmethod
    def thesis(cls, ship) -> "AvoidanceParams":
        return cls(LOSParams.thesis(ship), LowLevelGains.thesis(ship), VPMParams.thesis())


@pytree_dataclass
class VPMAvoidanceState:
    """The law's state (:class:`AvoidanceState`) and the obstacles as the VPM sees them (merged by
    :func:`berthjax.vpm.cluster` with the params' ``min_gap`` when clustering is on)."""

    law: AvoidanceState
    circles: Circles


def vpm_avoidance(path: Path, u_d, vessel: VesselParams, dt, circles: Circles, polygons: Polygons, clustering: bool = True,
                  half_beam=None, prefer_polygons=None) -> Controller:
    """The thesis's path following with the VPM taking over (§8.3) as a :mod:`berthjax.control`
    controller: along ``path`` at ``u_d`` (m/s) past the unforeseen ``circles`` (merged when
    ``clustering``) and ``polygons``; ``half_beam`` (m, default B/2 of ``vessel``) widens the course
    test.  Params: :class:`AvoidanceParams`.  Info: e (m), active (the VPM steers), s (m)."""
    half_beam = 0.5 * vessel.B if half_beam is None else half_beam

    def init(params: AvoidanceParams, x0) -> VPMAvoidanceState:
        seen = cluster(params.vpm, circles) if clustering else circles
        law = AvoidanceState(jnp.asarray(0, jnp.int32), cruise_integrator(vessel, params.low_level, u_d), jnp.float32(0.0))
        return VPMAvoidanceState(law, seen)

    def step(params: AvoidanceParams, state: VPMAvoidanceState, obs: Observation):
        tau, law, e, active, s_arc = avoidance_control(path, params.los, params.low_level, params.vpm, state.circles, polygons,
                                                       obs.x, state.law, obs.report, u_d, dt, half_beam, prefer_polygons)
        return tau, VPMAvoidanceState(law, state.circles), {"e": e, "active": active, "s": s_arc}

    return Controller(init, step)


def hull_clearance(ship: Ship, eta, circles: Circles, polygons: Polygons):
    """Smallest clearance (m) between the hull rectangle at pose η and any (unmerged) obstacle."""
    L, B = ship.vessel.L, ship.vessel.B
    clear = jnp.min(jnp.where(circles.mask, hull_circle_clearance(eta, L, B, circles.centres, circles.radii), jnp.inf))
    clear_p = jnp.min(jnp.where(polygons.mask, hull_polygon_clearance(eta, L, B, polygons), jnp.inf))
    return jnp.minimum(clear, clear_p)
