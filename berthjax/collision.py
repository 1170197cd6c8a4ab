"""Hull-outline clearance: the ship as its L × B rectangle at the true heading (pure JAX).

Clearance to a circle is the exact distance from the circle to the rectangle
(negative = overlap), so 5° of heading at a quay counts as the 13 m it is.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["hull_circle_clearance"]


def hull_circle_clearance(eta, L, B, centres, radii):
    """(K,) clearance (m) between the hull rectangle at pose η = [N, E, ψ] and circles."""
    c, s = jnp.cos(eta[2]), jnp.sin(eta[2])
    rel = centres - eta[None, :2]
    xb = c * rel[:, 0] + s * rel[:, 1]  # centre in the body frame
    yb = -s * rel[:, 0] + c * rel[:, 1]
    qx = jnp.abs(xb) - 0.5 * L
    qy = jnp.abs(yb) - 0.5 * B
    outside = jnp.sqrt(jnp.maximum(qx, 0.0) ** 2 + jnp.maximum(qy, 0.0) ** 2 + 1e-12) - 1e-6
    inside = jnp.minimum(jnp.maximum(qx, qy), 0.0)
    return outside + inside - radii
