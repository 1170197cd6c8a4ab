"""Hull-outline clearance: the ship as its L × B rectangle at the true heading (pure JAX).

Clearance to a circle is the exact distance from the circle to the rectangle
(negative = overlap), so 5° of heading at a quay counts as the 13 m it is.
"""

from __future__ import annotations

import jax.numpy as jnp

from . import trig

__all__ = ["hull_circle_clearance", "hull_polygon_clearance"]


def hull_circle_clearance(eta, L, B, centres, radii):
    """(K,) clearance (m) between the hull rectangle at pose η = [N, E, ψ] and circles."""
    c, s = trig.cos(eta[2]), trig.sin(eta[2])
    rel = centres - eta[None, :2]
    xb = c * rel[:, 0] + s * rel[:, 1]  # centre in the body frame
    yb = -s * rel[:, 0] + c * rel[:, 1]
    qx = jnp.abs(xb) - 0.5 * L
    qy = jnp.abs(yb) - 0.5 * B
    outside = jnp.sqrt(jnp.maximum(qx, 0.0) ** 2 + jnp.maximum(qy, 0.0) ** 2 + 1e-12) - 1e-6
    inside = jnp.minimum(jnp.maximum(qx, qy), 0.0)
    return outside + inside - radii


def hull_polygon_clearance(eta, L, B, polys):
    """(P,) clearance (m) between the hull rectangle and polygons (negative = overlap).

    The minimum over the polygon's vertices' distance to the rectangle and the
    signed distance of the rectangle's corners and side midpoints to the polygon:
    exact whenever the closest approach involves a vertex (always for two
    non-overlapping shapes); an overlap in which neither shape has a vertex or
    sampled point inside the other is not detected.
    """
    from .vpm import polygon_geometry

    P, V, _ = polys.vertices.shape
    flat = polys.vertices.reshape(P * V, 2)
    d_v = hull_circle_clearance(eta, L, B, flat, jnp.zeros(P * V)).reshape(P, V)
    d_v = jnp.min(jnp.where(polys.vmask, d_v, jnp.inf), axis=1)
    c, s = trig.cos(eta[2]), trig.sin(eta[2])
    hx, hy = 0.5 * L, 0.5 * B
    pts_b = jnp.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy], [hx, 0.0], [-hx, 0.0], [0.0, hy], [0.0, -hy]])
    pts = eta[None, :2] + jnp.stack([c * pts_b[:, 0] - s * pts_b[:, 1], s * pts_b[:, 0] + c * pts_b[:, 1]], axis=1)
    d_h = jnp.stack([polygon_geometry(p, polys)[0] for p in pts], axis=0)  # (8, P)
    return jnp.minimum(d_v, jnp.min(d_h, axis=0))
