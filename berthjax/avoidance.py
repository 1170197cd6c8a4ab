"""Path following with the VPM taking over (thesis §8.3): one guidance-and-control step.

The thesis's collision-avoidance loop, as one pure function shared by the chapter-8 scenarios
(:mod:`berthjax.scenarios`) and the VPM tuner (:mod:`tuning.vpm`):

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

from .collision import hull_circle_clearance, hull_polygon_clearance
from .guidance import LOSParams, los_yaw_rate
from .low_level import LowLevelGains, surge_speed_pi, yaw_rate_control
from .path import Path, project
from .pytree import pytree_dataclass
from .simulate import PlantState, Ship, StepReport
from .vessel import damping_force
from .vpm import Circles, Polygons, VPMParams, course_relevance, vpm_accel, yaw_rate_command

__all__ = ["AvoidanceState", "avoidance_init", "avoidance_control", "hull_clearance"]


@pytree_dataclass
class AvoidanceState:
    """Controller state: last path index, surge PI integral (in the PI's units, eq. 3.9), last
    yaw-rate command r_d (rad/s; the VPM's rate limit 6.28 acts against it)."""

    idx: jnp.ndarray
    integ: jnp.ndarray
    r_prev: jnp.ndarray


def avoidance_init(ship: Ship, ll: LowLevelGains, u_d) -> AvoidanceState:
    """Start on the path's first point with the surge integral at the cruise-speed thrust."""
    u_d = jnp.asarray(u_d, jnp.float32)
    integ0 = damping_force(ship.vessel, jnp.stack([u_d, 0.0 * u_d, 0.0 * u_d]))[0] / (ll.Kp_s * ll.Ki_s)
    return AvoidanceState(jnp.asarray(0, jnp.int32), integ0.astype(jnp.float32), jnp.float32(0.0))


def avoidance_control(path: Path, los: LOSParams, ll: LowLevelGains, vpm: VPMParams, circles: Circles, polygons: Polygons,
                      x: PlantState, c: AvoidanceState, rep: StepReport, u_d, dt, half_beam,
                      prefer_polygons=None):
    """One step: (τ_cmd (3,) [N, N, N·m], new state, e (m), VPM active, s (m)).

    ``circles`` are the obstacles the VPM sees (already merged by :func:`berthjax.vpm.cluster`
    if clustering is used); ``half_beam`` (m) widens the course test of
    :func:`berthjax.vpm.course_relevance`; ``prefer_polygons`` (P,) optional forced rotor directions
    for the polygons (COLREGS, :mod:`berthjax.encounter`)."""
    idx, e, chi_p, kappa, s_arc = project(path, x.eta[0], x.eta[1], c.idx, 32)
    r_los, _, _ = los_yaw_rate(los, e, chi_p, kappa, x.eta[2], x.nu)
    s_w = jnp.minimum(s_arc + vpm.sensor_range, path.s[path.n_valid - 1])  # waypoint one sensor range ahead (§6.6)
    w = jnp.stack([jnp.interp(s_w, path.s, path.points[:, 0]), jnp.interp(s_w, path.s, path.points[:, 1])])
    relevant = (course_relevance(vpm, x.eta[:2], x.eta[2], half_beam, circles),
                course_relevance(vpm, x.eta[:2], x.eta[2], half_beam, polygons))  # all of them at Table 8.2's values
    a, vis = vpm_accel(vpm, x.eta[:2], x.eta[2], circles, w, polygons=polygons, relevant=relevant, prefer_polygons=prefer_polygons)
    active = jnp.any(vis)
    r_vpm = yaw_rate_command(vpm, a, x.eta[2], x.nu[0], jnp.where(active, c.r_prev, x.nu[2]), dt)
    r_d = jnp.clip(jnp.where(active, r_vpm, r_los), -vpm.omega_max, vpm.omega_max)  # feasible yaw rate either way
    N = yaw_rate_control(ll, x.nu[2], r_d)
    X, integ = surge_speed_pi(ll, x.nu[0], u_d, c.integ, rep.scale < 1.0, dt)
    tau = jnp.stack([X, jnp.zeros_like(X), N])
    return tau, AvoidanceState(idx, integ, r_d), e, active, s_arc


def hull_clearance(ship: Ship, eta, circles: Circles, polygons: Polygons):
    """Smallest clearance (m) between the hull rectangle at pose η and any (unmerged) obstacle."""
    L, B = ship.vessel.L, ship.vessel.B
    clear = jnp.min(jnp.where(circles.mask, hull_circle_clearance(eta, L, B, circles.centres, circles.radii), jnp.inf))
    clear_p = jnp.min(jnp.where(polygons.mask, hull_polygon_clearance(eta, L, B, polygons), jnp.inf))
    return jnp.minimum(clear, clear_p)
