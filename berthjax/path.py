"""Paths on the JAX side: fixed-size arc-length-resampled points with a mask, and
the Serret–Frenet projection (thesis §5.1).

A :class:`Path` is built once in numpy (course and curvature precomputed) and
then used inside jitted code.  The projection carries the index of the last
closest segment and searches only a fixed window around it, so its cost per
step does not depend on the path's length (and a path that comes back near
itself is not confused with its other leg).

Curvature (thesis eq. 5.4) is computed by central differences of the
resampled points and smoothed by a normalised Gaussian of standard deviation
``sigma_m`` metres along the path (the thesis's 1-D Gaussian filter).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .pytree import pytree_dataclass

__all__ = ["Path", "make_path", "project", "straight_path", "circle_path"]


@pytree_dataclass
class Path:
    """points (N, 2) [north, east] m; mask (N,) bool (valid points first); s (N,) arc length (m);
    course (N,) tangent direction of segment i → i+1 (rad); kappa (N,) smoothed curvature (1/m);
    n_valid () number of valid points."""

    points: jnp.ndarray
    mask: jnp.ndarray
    s: jnp.ndarray
    course: jnp.ndarray
    kappa: jnp.ndarray
    n_valid: jnp.ndarray


def make_path(points_ne, mask=None, sigma_m: float = 50.0, n_max: int | None = None) -> Path:
    """Build a :class:`Path` from points (N, 2) (already at roughly even spacing) and an optional mask."""
    pts = np.asarray(points_ne, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"path points must have shape (N, 2), got {pts.shape}")
    m = np.ones(len(pts), bool) if mask is None else np.asarray(mask, bool)
    n = int(m.sum())
    if n < 2:
        raise ValueError("a path needs at least two points")
    if not np.all(np.isfinite(pts[:n])):
        raise ValueError("path points must be finite")
    p = pts[:n]
    seg = np.diff(p, axis=0)
    ds = np.hypot(seg[:, 0], seg[:, 1])
    if np.any(ds <= 0):
        keep = np.concatenate([[True], ds > 1e-9])
        p = p[keep]
        n = len(p)
        seg = np.diff(p, axis=0)
        ds = np.hypot(seg[:, 0], seg[:, 1])
    s = np.concatenate([[0.0], np.cumsum(ds)])
    course = np.arctan2(seg[:, 1], seg[:, 0])
    course = np.concatenate([course, course[-1:]])
    if n >= 3:
        dn, de = np.gradient(p[:, 0], s), np.gradient(p[:, 1], s)
        ddn, dde = np.gradient(dn, s), np.gradient(de, s)
        kappa = (dn * dde - de * ddn) / np.maximum((dn * dn + de * de) ** 1.5, 1e-12)
    else:
        kappa = np.zeros(n)
    step = float(np.median(ds))
    sig = max(sigma_m / step, 1e-6)
    half = int(math.ceil(3 * sig))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sig) ** 2)
    k /= k.sum()  # normalised Gaussian
    padded = np.pad(kappa, half, mode="edge")
    kappa = np.convolve(padded, k, mode="valid")
    N = n if n_max is None else n_max
    if N < n:
        raise ValueError(f"path has {n} points but n_max is {N}")

    def pad(a, fill=None):
        out = np.empty((N,) + a.shape[1:], a.dtype)
        out[:n] = a
        out[n:] = a[-1] if fill is None else fill
        return out

    return Path(
        points=jnp.asarray(pad(p), jnp.float32), mask=jnp.asarray(np.arange(N) < n), s=jnp.asarray(pad(s), jnp.float32),
        course=jnp.asarray(pad(course), jnp.float32), kappa=jnp.asarray(pad(kappa, 0.0), jnp.float32),
        n_valid=jnp.asarray(n, jnp.int32),
    )


def project(path: Path, north, east, idx, window: int = 32, back: int | None = None):
    """Serret–Frenet projection of (north, east) onto the path near segment ``idx``.

    Searches segments idx − back … idx + window (``back`` defaults to ``window``); a small
    ``back`` keeps the projection moving forwards, so a path that doubles back on itself (a
    U-turn round a breakwater) is not mistaken for its earlier leg.

    Returns (idx, e, chi_p, kappa, s): the new segment index, the signed
    cross-track error e (m, positive when the ship is to starboard of the path
    direction), the path course χ_p (rad), the smoothed curvature κ (1/m) and
    the arc length s (m) at the projection.
    """
    n_seg = path.n_valid - 1
    offs = jnp.arange(-(window if back is None else back), window + 1)
    cand = jnp.clip(idx + offs, 0, n_seg - 1)
    a = path.points[cand]
    b = path.points[cand + 1]
    d = b - a
    L2 = jnp.maximum(jnp.sum(d * d, axis=-1), 1e-9)
    p = jnp.stack([north, east])
    t = jnp.clip(jnp.sum((p - a) * d, axis=-1) / L2, 0.0, 1.0)
    q = a + t[:, None] * d
    dist2 = jnp.sum((p - q) ** 2, axis=-1)
    k = jnp.argmin(dist2)
    i = cand[k]
    tk = t[k]
    chi_p = path.course[i]
    rel = p - path.points[i]
    e = -rel[0] * jnp.sin(chi_p) + rel[1] * jnp.cos(chi_p)
    kap = (1.0 - tk) * path.kappa[i] + tk * path.kappa[i + 1]
    s = path.s[i] + tk * jnp.sqrt(L2[k])
    return i, e, chi_p, kap, s


def straight_path(start_ne, course_deg: float, length: float, spacing: float = 10.0) -> np.ndarray:
    """Points of a straight line (m) from ``start_ne`` along a compass course."""
    n = int(length / spacing) + 1
    c = math.radians(course_deg)
    t = np.arange(n) * spacing
    return np.column_stack([start_ne[0] + t * math.cos(c), start_ne[1] + t * math.sin(c)])


def circle_path(center_ne, radius: float, start_angle_deg: float = 180.0, turns: float = 1.5, clockwise: bool = True,
                spacing: float = 10.0) -> np.ndarray:
    """Points of a circle of ``radius`` (m); angle measured from north at the centre."""
    n = int(2 * math.pi * radius * turns / spacing) + 1
    th = math.radians(start_angle_deg) + (1 if clockwise else -1) * np.arange(n) * spacing / radius
    return np.column_stack([center_ne[0] + radius * np.cos(th), center_ne[1] + radius * np.sin(th)])

