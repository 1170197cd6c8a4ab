"""Land as a signed-distance field, and the hull's clearance to it (pure JAX lookup).

The harbour bitmap is turned once (numpy/OpenCV) into a signed distance
field on the map's grid: at each cell centre, the Euclidean distance (m) to
the nearest land cell boundary, positive on water and negative on land.
Inside jitted code the field is sampled bilinearly, which makes the hull's
land clearance a continuous, almost-everywhere differentiable function of
the pose (gradient-based tuners can push the hull away from a quay).

The hull is the ship's L × B rectangle at the true heading, sampled along its
perimeter every ``spacing`` metres or less; its clearance is the minimum of
the field over those points.  Between two samples a convex land corner can
poke in by at most ``spacing²/(8·ρ)`` for a corner of radius ρ, and the
field itself is exact to about half a cell, so the clearance is good to
≈ max(resolution/2, spacing²/(8ρ)) — stated in :attr:`LandField.accuracy_m`.
Outside the map the field is extended by its value at the nearest edge cell.
"""

from __future__ import annotations


import cv2
import jax
import jax.numpy as jnp
import numpy as np

from . import trig
from ._xp import first_argmin
from .geometry import hull_perimeter_body
from .pytree import pytree_dataclass, static_field

__all__ = ["LandField", "land_field", "open_water", "sample_sdf", "sdf_gradient", "hull_perimeter_body", "hull_land_clearance",
           "hull_land_nearest", "ray_to_land"]


@pytree_dataclass
class LandField:
    """sdf (H, W) signed distance to land (m, + on water), row 0 = north edge;
    origin (2,) [north, east] of the grid's lower-left corner (m); resolution (m per cell)."""

    sdf: jnp.ndarray
    origin: jnp.ndarray
    resolution: jnp.ndarray
    accuracy_m: float = static_field(default=0.0)


def land_field(free: np.ndarray, resolution: float, origin=(0.0, 0.0)) -> LandField:
    """Signed distance field (m) of a navigable-water mask ``free`` (True = water)."""
    free = np.asarray(free, bool)
    if free.ndim != 2 or free.size == 0:
        raise ValueError(f"land mask must be a non-empty 2-D array, got shape {free.shape}")
    if free.all():
        sdf = np.full(free.shape, 1e6, np.float32)
    else:
        d_water = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        d_land = cv2.distanceTransform((~free).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        # distance from a cell centre to the nearest cell of the other kind, minus half a cell: the boundary
        sdf = np.where(free, d_water - 0.5, -(d_land - 0.5)) * resolution
    return LandField(jnp.asarray(sdf, jnp.float32), jnp.asarray(origin, jnp.float32), jnp.asarray(resolution, jnp.float32),
                     accuracy_m=0.5 * float(resolution))


def open_water() -> LandField:
    """No land anywhere (a 2 × 2 field of +10⁶ m)."""
    return LandField(jnp.full((2, 2), 1e6, jnp.float32), jnp.zeros(2, jnp.float32), jnp.asarray(1e6, jnp.float32))


def sample_sdf(field: LandField, north, east):
    """Bilinear sample of the field at points (any matching shapes; m)."""
    H, W = field.sdf.shape
    res = field.resolution
    # continuous (row, col) in units of cells, cell centres at integers
    col = (east - field.origin[1]) / res - 0.5
    row = (H - 0.5) - (north - field.origin[0]) / res
    col = jnp.clip(col, 0.0, W - 1.0)
    row = jnp.clip(row, 0.0, H - 1.0)
    r0 = jnp.clip(jnp.floor(row), 0, max(H - 2, 0)).astype(jnp.int32)
    c0 = jnp.clip(jnp.floor(col), 0, max(W - 2, 0)).astype(jnp.int32)
    fr = row - r0
    fc = col - c0
    f = field.sdf
    if H < 2 or W < 2:
        r1, c1 = jnp.minimum(r0 + 1, H - 1), jnp.minimum(c0 + 1, W - 1)
        f00, f01, f10, f11 = f[r0, c0], f[r0, c1], f[r1, c0], f[r1, c1]
    else:  # four gathers from the flattened field: on XLA:CPU 1.6× cheaper than one 2 × 2 dynamic
        # slice per point and 3× cheaper than 2-D indexing (experiments: ~14 vs 22 ns per sample)
        ff = f.reshape(-1)
        i = r0 * W + c0  # r0 ≤ H − 2, c0 ≤ W − 2: i + W + 1 ≤ H·W − 1
        f00, f01, f10, f11 = ff[i], ff[i + 1], ff[i + W], ff[i + W + 1]
    top = (1 - fc) * f00 + fc * f01
    bot = (1 - fc) * f10 + fc * f11
    return (1 - fr) * top + fr * bot


def hull_land_clearance(field: LandField, eta, perimeter_body):
    """Clearance (m) between the hull rectangle at pose η = [N, E, ψ] and land (negative = aground/overlap)."""
    c, s = trig.cos(eta[2]), trig.sin(eta[2])
    x, y = perimeter_body[:, 0], perimeter_body[:, 1]
    north = eta[0] + c * x - s * y
    east = eta[1] + s * x + c * y
    return jnp.min(sample_sdf(field, north, east))


def sdf_gradient(field: LandField, north, east):
    """Unit direction (2,) [north, east] of increasing distance from land at a point (central differences
    over one cell; safe where the field is flat)."""
    h = field.resolution
    north, east = jnp.asarray(north), jnp.asarray(east)
    # the four samples in one call (one set of gathers instead of four: 3.5 % of a mission step)
    d = sample_sdf(field, jnp.stack([north + h, north - h, north, north]), jnp.stack([east, east, east + h, east - h]))
    gn = d[0] - d[1]
    ge = d[2] - d[3]
    norm = jnp.sqrt(gn * gn + ge * ge + 1e-12)
    return jnp.stack([gn, ge]) / norm


def hull_land_nearest(field: LandField, eta, perimeter_body):
    """(clearance (m), outward unit normal (2,) at the hull point nearest to land)."""
    c, s = trig.cos(eta[2]), trig.sin(eta[2])
    x, y = perimeter_body[:, 0], perimeter_body[:, 1]
    north = eta[0] + c * x - s * y
    east = eta[1] + s * x + c * y
    d = sample_sdf(field, north, east)
    k = first_argmin(d)
    return d[k], sdf_gradient(field, north[k], east[k])


def ray_to_land(field: LandField, origin, direction, length, radius=0.0, n_iter: int = 16):
    """Distance (m) along the unit ``direction`` from ``origin`` to the first land within ``radius``
    of the ray (a "thick" ray), or ``length`` if none: sphere tracing on the signed-distance field
    (each step advances by the field's value less the radius, which cannot overshoot land).
    ``n_iter`` steps of at least one cell each.  For ``jax.grad`` the distance is a constant (the
    probe is a trigger for the VPM's virtual obstacle; its gradients come from the ship's course)."""
    def body(_, t):
        p = origin_c + t * direction_c
        d = sample_sdf(field, p[0], p[1]) - radius
        return jnp.where(d > 0.0, t + jnp.maximum(d, field.resolution), t)

    # the distance is a constant for jax.grad: the iterates' derivatives describe the tracing, not
    # the hit (and differentiating the loop stored its every iterate, 60 % of a mission gradient)
    origin_c, direction_c = jax.lax.stop_gradient(origin), jax.lax.stop_gradient(direction)
    length_c = jax.lax.stop_gradient(length)
    t = jax.lax.fori_loop(0, n_iter, body, jnp.zeros_like(length_c))
    p = origin_c + t * direction_c
    hit = sample_sdf(field, p[0], p[1]) - radius <= 0.0
    return jnp.where(hit, jnp.minimum(t, length_c), length_c)
