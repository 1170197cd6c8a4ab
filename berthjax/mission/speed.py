"""The speed profile: the ship's yaw-rate capability u/R(u), the bend speed limit, the stopping profile
towards the path's end, and braking for obstacles ahead (speeds m/s, distances m)."""

from __future__ import annotations


import jax.numpy as jnp

from .. import trig
from .._xp import interp
from ..path import Path, arc_interp
from ..geometry import obstacle_geometry
from .types import MissionParams, MissionWorld, _has_polygons
from .parts import named


def _path_end(path: Path):
    return path.s[path.n_valid - 1]


@named
def yaw_rate_capability(params: MissionParams, u):
    """The yaw rate (rad/s) the ship can sustain at surge speed u: u / (turn_margin·R(u))."""
    r_tab = jnp.asarray(params.turn_speeds[1:]) / jnp.asarray(params.turn_radii[1:])
    speeds = params.turn_speeds[1:]
    return interp(jnp.abs(u), jnp.asarray(speeds), [r_tab], method="compare_all")[0] / params.turn_margin


def curve_speed(params: MissionParams, kappa):
    """The highest speed (m/s) at which the ship can turn on radius 1/|κ| (with the margin)."""
    R = 1.0 / jnp.maximum(jnp.abs(kappa) * params.turn_margin, 1e-9)
    return interp(R, jnp.asarray(params.turn_radii), [jnp.asarray(params.turn_speeds)], method="compare_all")[0]


@named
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


@named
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
