"""Obstacle and hull geometry (pure JAX): the one place where berthjax measures shapes.

The avoidance (:mod:`berthjax.vpm`, the mission's harbour add-ons), the collision check of every
loop (the mission, the chapter-8 VPM scenarios, the encounter simulator) and the re-planner all
measure distances here, so a shape means the same thing to the controller that avoids it and to
the check that scores it.

Conventions: positions are 2-D NED vectors [north, east] (m); a pose is η = [N, E, ψ] (m, m, rad);
the hull is the L × B rectangle centred on η's position, its long axis along ψ.  Distances are
*signed* and measured to a shape's boundary: positive outside, negative inside (overlap).

* :class:`Circles` / :class:`Polygons` — padded, masked obstacle arrays (fixed shapes for ``jit``
  and ``vmap``: K circles, P polygons of up to V vertices).
* :func:`circle_geometry`, :func:`polygon_geometry`, :func:`obstacle_geometry` — a point's signed
  distance to each obstacle, the outward normal, the centre and the angular half-width the VPM's
  local space needs (thesis §6.5).
* :func:`polygon_edges`, :func:`point_segment_distance`, :func:`polygon_points_distance` — the
  segment geometry beneath them.
* :func:`hull_circle_clearance`, :func:`hull_polygon_clearance` — the hull rectangle's clearance to
  circles (exact) and polygons (exact wherever the closest approach involves a vertex);
  :func:`hull_perimeter_body` — the outline's sample points against the land field
  (:mod:`berthjax.land`).

Square roots go through :func:`berthjax._xp.safe_norm2` (finite gradient at zero distance: a ship
exactly at an obstacle's centre or on a vertex).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from . import trig
from ._xp import ordered_sum, safe_atan2, safe_norm2, wrap_angle
from .pytree import pytree_dataclass

__all__ = ["Circles", "Polygons", "circle_geometry", "polygon_edges", "polygon_geometry", "obstacle_geometry",
           "point_segment_distance", "polygon_points_distance", "hull_circle_clearance", "hull_polygon_clearance",
           "hull_perimeter_body"]


@pytree_dataclass
class Circles:
    """Padded circular obstacles: centres (K, 2) [north, east] m, radii (K,) m, mask (K,) bool."""

    centres: jnp.ndarray
    radii: jnp.ndarray
    mask: jnp.ndarray


def circle_geometry(x, obs: Circles):
    """Boundary distance d (K,) (m, negative inside), outward normal n̂ (K, 2), centre distance ρ (K,)."""
    rel = x[None, :] - obs.centres
    rho = safe_norm2(rel[:, 0], rel[:, 1])
    n = rel / rho[:, None]
    return rho - obs.radii, n, rho


@pytree_dataclass
class Polygons:
    """Padded polygons: vertices (P, V, 2) [north, east] m, vmask (P, V) bool (valid vertices first,
    at least 3), mask (P,) bool."""

    vertices: jnp.ndarray
    vmask: jnp.ndarray
    mask: jnp.ndarray

    @classmethod
    def from_lists(cls, polys, n_max: int | None = None, v_max: int | None = None) -> "Polygons":
        """From a list of vertex lists [[north, east], ...] (m)."""
        P = max(1, len(polys) if n_max is None else n_max)
        V = max([3] + [len(p) for p in polys]) if v_max is None else v_max
        verts = np.zeros((P, V, 2), np.float32)
        vm = np.zeros((P, V), bool)
        for i, poly in enumerate(polys):
            a = np.asarray(poly, np.float32)
            if a.ndim != 2 or a.shape[1] != 2 or len(a) < 3:
                raise ValueError(f"polygon {i} needs at least 3 [north, east] points")
            verts[i, : len(a)] = a
            verts[i, len(a):] = a[-1]
            vm[i, : len(a)] = True
        mask = np.arange(P) < len(polys)
        return cls(jnp.asarray(verts), jnp.asarray(vm), jnp.asarray(mask))


def polygon_edges(polys: Polygons):
    """Edge start and end points (a, b), each (P, V, 2): edge i runs from vertex i to the next valid
    vertex, the last valid one wrapping to the first (padding vertices repeat the last point)."""
    V = polys.vertices.shape[1]
    idx = jnp.arange(V)
    nxt = (idx + 1) % V
    nxt = jnp.where(polys.vmask[:, nxt], nxt[None, :], 0)  # wrap to the first vertex after the last valid one
    return polys.vertices, jnp.take_along_axis(polys.vertices, nxt[:, :, None], axis=1)


def polygon_geometry(x, polys: Polygons):
    """Signed boundary distance d (P,) (negative inside), outward normal n̂ (P, 2), centroid (P, 2),
    centroid distance ρ (P,), angular half-width (P,) rad."""
    a, b = polygon_edges(polys)
    ab = b - a
    L2 = jnp.maximum(jnp.sum(ab * ab, axis=-1), 1e-9)
    t = jnp.clip(jnp.sum((x - a) * ab, axis=-1) / L2, 0.0, 1.0)
    q = a + t[..., None] * ab
    dq = x - q
    dist = jnp.where(polys.vmask, safe_norm2(dq[..., 0], dq[..., 1]), jnp.inf)
    k = jnp.argmin(dist, axis=1)
    dmin = jnp.take_along_axis(dist, k[:, None], axis=1)[:, 0]
    qk = jnp.take_along_axis(q, k[:, None, None], axis=1)[:, 0]
    # crossing number (ray towards +east)
    ya, yb = a[..., 0], b[..., 0]
    cond = (ya > x[0]) != (yb > x[0])
    den = jnp.where(jnp.abs(yb - ya) > 1e-12, yb - ya, 1e-12)
    xint = a[..., 1] + (x[0] - ya) * (b[..., 1] - a[..., 1]) / den
    crossings = jnp.sum(polys.vmask & cond & (x[1] < xint), axis=1)
    inside = (crossings % 2) == 1
    d = jnp.where(inside, -dmin, dmin)
    rel = x - qk
    n = rel / safe_norm2(rel[:, 0], rel[:, 1])[:, None] * jnp.where(inside, -1.0, 1.0)[:, None]
    cnt = jnp.maximum(jnp.sum(polys.vmask, axis=1), 1)
    centre = ordered_sum(jnp.where(polys.vmask[..., None], a, 0.0), axis=1) / cnt[:, None]
    rc = centre - x
    rho = safe_norm2(rc[:, 0], rc[:, 1])
    bc = safe_atan2(rc[:, 1], rc[:, 0])
    rv = a - x
    bv = safe_atan2(rv[..., 1], rv[..., 0])
    half = jnp.max(jnp.where(polys.vmask, jnp.abs(wrap_angle(bv - bc[:, None])), 0.0), axis=1)
    half = jnp.where(inside, jnp.pi, half)
    return d, n, centre, rho, half


def obstacle_geometry(x, obs):
    """(d, n̂, centre, ρ, angular half-width) for :class:`Circles` or :class:`Polygons`."""
    if isinstance(obs, Polygons):
        return polygon_geometry(x, obs)
    d, n, rho = circle_geometry(x, obs)
    half = jnp.arcsin(jnp.clip(obs.radii / jnp.maximum(rho, 1e-6), 0.0, 1.0))
    return d, n, obs.centres, rho, half


def point_segment_distance(p, a, b):
    """Distance (m) from points p (..., 2) to the segments a → b (..., 2), broadcast."""
    abn, abe = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    t = jnp.clip(((p[..., 0] - a[..., 0]) * abn + (p[..., 1] - a[..., 1]) * abe) / jnp.maximum(abn * abn + abe * abe, 1e-9), 0.0, 1.0)
    return safe_norm2(a[..., 0] + t * abn - p[..., 0], a[..., 1] + t * abe - p[..., 1])


def polygon_points_distance(polys: Polygons, q):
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


def hull_perimeter_body(L: float, B: float, spacing: float = 10.0) -> np.ndarray:
    """(P, 2) points [x forward, y starboard] (m) along the L × B rectangle's perimeter, ≤ ``spacing`` apart."""
    nx = max(2, int(math.ceil(L / spacing)) + 1)
    ny = max(2, int(math.ceil(B / spacing)) + 1)
    xs = np.linspace(-L / 2, L / 2, nx)
    ys = np.linspace(-B / 2, B / 2, ny)[1:-1]
    pts = np.concatenate([np.column_stack([xs, np.full(nx, B / 2)]), np.column_stack([xs, np.full(nx, -B / 2)]),
                          np.column_stack([np.full(len(ys), L / 2), ys]), np.column_stack([np.full(len(ys), -L / 2), ys])])
    return pts.astype(np.float32)
