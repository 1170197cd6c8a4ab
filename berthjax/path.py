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

from . import trig
from ._xp import first_argmin, interp
from .pytree import pytree_dataclass, static_field

__all__ = ["Path", "make_path", "project", "arc_interp", "straight_path", "circle_path"]


@pytree_dataclass
class Path:
    """points (N, 2) [north, east] m; mask (N,) bool (valid points first); s (N,) arc length (m);
    course (N,) tangent direction of segment i → i+1 (rad); kappa (N,) smoothed curvature (1/m);
    n_valid () number of valid points.

    s_base (N + 4,), s_inv_h (), s_window (static): the arc-length bucket table of
    :func:`arc_interp` (bucket j = [j·h, (j+1)·h), h the mean spacing; s_base[j] = how many
    samples lie at or below j·h; s_window = the compares that finish a look-up, :data:`ARC_WINDOW`
    for every path whose three adjacent buckets never hold more samples); None / 0 = no table (:func:`arc_interp` falls back to a binary search)."""

    points: jnp.ndarray
    mask: jnp.ndarray
    s: jnp.ndarray
    course: jnp.ndarray
    kappa: jnp.ndarray
    n_valid: jnp.ndarray
    s_base: jnp.ndarray | None = None
    s_inv_h: jnp.ndarray | None = None
    s_window: int = static_field(default=0)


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

    s32 = pad(s).astype(np.float32)
    base, inv_h, window = _arc_buckets(s32, n)
    return Path(
        points=jnp.asarray(pad(p), jnp.float32), mask=jnp.asarray(np.arange(N) < n), s=jnp.asarray(s32),
        course=jnp.asarray(pad(course), jnp.float32), kappa=jnp.asarray(pad(kappa, 0.0), jnp.float32),
        n_valid=jnp.asarray(n, jnp.int32), s_base=None if base is None else jnp.asarray(base),
        s_inv_h=None if base is None else jnp.asarray(inv_h), s_window=window,
    )


def _arc_buckets(s32: np.ndarray, n: int):
    """The bucket table of :func:`arc_interp` for the float32 arc lengths ``s32`` (N,), n of them valid."""
    N = len(s32)
    s_end = float(s32[n - 1])
    inv_h = np.float32(max(n - 1, 1) / max(s_end, 1e-3))
    grid = np.arange(N + 4, dtype=np.float64) / np.float64(inv_h)  # G_j = j·h, h = 1/inv_h exactly
    base = np.searchsorted(s32.astype(np.float64), grid, side="right").astype(np.int32)
    # samples above G_{j-1} and below G_{j+2} (what the search below may have to count)
    j = np.arange(N + 4)
    lo = np.where(j >= 1, base[np.maximum(j - 1, 0)], 0)
    hi = np.minimum(base[np.minimum(j + 2, N + 3)], n - 1)  # below s_end (x ≥ s_end is handled apart)
    window = int(np.max(np.maximum(hi - lo, 0))) + 1
    if window > ARC_WINDOW:  # very uneven spacing: the binary search
        return None, None, 0
    # one fixed window for every path (a static field: a path-dependent one would recompile the
    # mission for each path of the same size); evenly resampled paths need 4–6
    return base, inv_h, ARC_WINDOW


ARC_WINDOW = 8


def arc_interp(path: Path, x, fps):
    """``interp(x, path.s, fps)`` — piecewise-linear lookup of path tables ``fps`` at arc lengths x
    (m) — with the search done in O(1) through the path's bucket table: the bucket j = ⌊x/h⌋
    gives a lower bound on the count of samples ≤ x (s_base[j − 1]), and ``s_window`` comparisons
    finish it.  The same index, hence the same values, as the binary search, in a handful of
    gathers instead of log₂N dependent ones (the look-ahead speed profile and the VPM's
    blocking test query the path ~60 times per step)."""
    if path.s_base is None or path.s_window <= 0:
        return interp(x, path.s, fps)
    N = path.s.shape[0]
    nb = path.s_base.shape[0]
    j = jnp.clip(jnp.floor(x * path.s_inv_h), 0, nb - 1).astype(jnp.int32)
    lo = jnp.where(j >= 1, path.s_base[jnp.maximum(j - 1, 0)], 0)
    c = lo
    for k in range(path.s_window):
        c = c + (path.s[jnp.minimum(lo + k, N - 1)] <= x).astype(jnp.int32)
    c = jnp.where(x >= path.s[N - 1], N, c)
    i = jnp.clip(c, 1, N - 1)
    return interp(x, path.s, fps, index=i)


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
    # component by component: on XLA:CPU a reduction over a length-2 axis costs more than the
    # arithmetic around it (same values: a two-term sum is the same addition either way)
    an, ae = path.points[cand, 0], path.points[cand, 1]
    dn, de = path.points[cand + 1, 0] - an, path.points[cand + 1, 1] - ae
    L2 = jnp.maximum(dn * dn + de * de, 1e-9)
    t = jnp.clip(((north - an) * dn + (east - ae) * de) / L2, 0.0, 1.0)
    rn, re = north - (an + t * dn), east - (ae + t * de)
    dist2 = rn * rn + re * re
    k = first_argmin(dist2)
    i = cand[k]
    tk = t[k]
    chi_p = path.course[i]
    e = -(north - path.points[i, 0]) * trig.sin(chi_p) + (east - path.points[i, 1]) * trig.cos(chi_p)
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

