"""The VPM's harbour add-ons (beyond Barisic 2012): rotor directions that know the land, and the
blocking test that engages the VPM only for obstacles in the way of the planned path."""

from __future__ import annotations


import jax.numpy as jnp

from .. import trig
from ..path import arc_interp
from ..relaxation import Relaxation, soft_le
from ..geometry import polygon_points_distance
from ..vpm import VPMParams, pass_side_vector, rotor_direction
from .types import MissionParams, MissionWorld, _has_polygons
from .speed import _path_end
from .parts import named


@named
def land_aware_rotor(world: MissionWorld, vpm: VPMParams, x, w):
    """(K,) forced rotor directions for the circles: the VPM's clustering rule applied to land.

    The discriminator (6.15–6.18) sends the ship round an obstacle the short way; if the water
    between the obstacle and land on that side is narrower than ``vpm.min_gap`` (the clustering
    gap: beam plus margins) while the other side is wider, the obstacle is treated as joined to
    the land and the ship is sent round the other side.  The gap on a side is the land field's
    distance at the obstacle's boundary point on that side, perpendicular to the waypoint
    direction (a lower bound on the passage width).  0 = keep the discriminator's choice."""
    from ..land import sample_sdf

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


@named
def blocking_obstacles(params: MissionParams, world: MissionWorld, vpm: VPMParams, s_arc, hull_d_c, hull_d_p, x=None, chi=None,
                       relax: Relaxation | None = None):
    """((K,), (P,)) masks of the obstacles that block the way ahead — boundary within
    ``vpm_trigger`` of any of 24 points of the planned path over the next sensor range or, given
    the position ``x`` (N, E) and course over ground ``chi``, of 12 points of the ship's own
    course line over the next ``vpm_activation`` metres (a ship that lags behind a bend of the
    path sweeps water the path does not) — and within ``vpm_activation`` of the hull.  With
    ``relax`` (:mod:`berthjax.relaxation`) the circles' mask is the weight
    σ((vpm_trigger − d)/s)·σ((vpm_activation − d_hull)/s) instead."""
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
    if relax is not None:
        rel_c = jnp.where(c.mask, soft_le(d_c, params.vpm_trigger, relax.distance) * soft_le(hull_d_c, params.vpm_activation,
                                                                                              relax.distance), 0.0)
    else:
        rel_c = (d_c <= params.vpm_trigger) & (hull_d_c <= params.vpm_activation)
    if not _has_polygons(world):
        return rel_c, jnp.zeros((0,), bool)
    d_p = polygon_points_distance(world.polygons, jnp.stack([qn, qe], axis=-1))
    rel_p = (d_p <= params.vpm_trigger) & (hull_d_p <= params.vpm_activation)
    return rel_c, rel_p
