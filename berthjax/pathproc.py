"""Post-processing of a grid path: prune, smooth, verify, resample, curvature (numpy).

1. **Prune**: greedy line-of-sight shortcutting on the dilated free space — from
   each kept vertex jump to the farthest later vertex whose straight segment
   touches no occupied cell (sampled at ≤ ¼ cell).
2. **Smooth**: a clamped uniform cubic B-spline with the pruned vertices as
   control points (C² continuous, passes through start and goal, stays in the
   convex hull of each four consecutive control points).
3. **Verify**: every point of the smoothed path, sampled at ≤ ¼ cell, must lie
   in the dilated free space.  Where it does not, the pruned-away grid vertices
   of that stretch are put back as control points and the spline is rebuilt
   (at most ``max_repairs`` times); if it still fails, ``ok`` is False and the
   caller says so.
4. **Resample** at a fixed arc length into fixed-size arrays (points + mask) for
   the JAX side; curvature κ by central differences of the resampled points and
   the minimum radius of curvature 1/max|κ|.
"""

from __future__ import annotations

import numpy as np

__all__ = ["segment_free", "prune", "bspline", "smooth_path", "resample", "curvature", "points_free"]


def points_free(pts_rc: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Whether each continuous (row, col) point (cell centres at integer + 0.5) lies on a free cell."""
    H, W = free.shape
    r = np.floor(pts_rc[:, 0]).astype(int)
    c = np.floor(pts_rc[:, 1]).astype(int)
    inside = (r >= 0) & (r < H) & (c >= 0) & (c < W)
    out = np.zeros(len(pts_rc), bool)
    out[inside] = free[r[inside], c[inside]]
    return out


def segment_free(a: np.ndarray, b: np.ndarray, free: np.ndarray) -> bool:
    """Whether the segment between continuous (row, col) points a and b stays on free cells."""
    n = max(2, int(np.ceil(np.hypot(*(b - a)) * 4)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return bool(points_free(a + t * (b - a), free).all())


def prune(pts: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Indices of the vertices kept by greedy line-of-sight pruning."""
    keep = [0]
    i = 0
    n = len(pts)
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not segment_free(pts[i], pts[j], free):
            j -= 1
        keep.append(j)
        i = j
    return np.array(keep, dtype=int)


def bspline(ctrl: np.ndarray, samples_per_span: int = 24) -> np.ndarray:
    """Clamped uniform cubic B-spline through the first and last control points."""
    if len(ctrl) < 3:
        t = np.linspace(0.0, 1.0, max(2, samples_per_span))[:, None]
        return ctrl[0] + t * (ctrl[-1] - ctrl[0])
    P = np.vstack([ctrl[0], ctrl[0], ctrl, ctrl[-1], ctrl[-1]])  # clamp the ends
    out = []
    u = np.linspace(0.0, 1.0, samples_per_span, endpoint=False)
    B = np.stack([(1 - u) ** 3, 3 * u**3 - 6 * u**2 + 4, -3 * u**3 + 3 * u**2 + 3 * u + 1, u**3], axis=1) / 6.0
    for s in range(len(P) - 3):
        out.append(B @ P[s : s + 4])
    out.append(ctrl[-1][None, :])
    return np.vstack(out)


def smooth_path(pts: np.ndarray, free: np.ndarray, max_repairs: int = 40, samples_per_span: int = 24) -> tuple[np.ndarray, bool, np.ndarray]:
    """Prune, smooth and verify a path of continuous (row, col) points.

    Returns (dense path, ok, control points).  If the spline cannot be kept in
    free space, the pruned polyline itself is returned (free by construction,
    but with corners) and ``ok`` is False.
    """
    pruned = prune(pts, free)
    keep = set(pruned.tolist())
    for _ in range(max_repairs + 1):
        idx = np.array(sorted(keep))
        dense = bspline(pts[idx], samples_per_span)
        spans = np.repeat(np.arange(len(dense) - 1) // samples_per_span, 1)
        bad = np.where(~points_free(dense, free))[0]
        # also check between samples
        mids = 0.5 * (dense[:-1] + dense[1:])
        bad = np.union1d(bad, np.where(~points_free(mids, free))[0])
        if len(bad) == 0 and bool(points_free(_densify(dense), free).all()):
            return dense, True, pts[idx]
        if len(bad) == 0:
            bad = np.where(~points_free(dense, free) | ~points_free(np.vstack([mids, dense[-1:]]), free))[0]
        added = False
        n_ctrl = len(idx)
        for j in bad:
            sp = int(spans[min(j, len(spans) - 1)])  # span sp uses padded control points sp..sp+3
            lo = max(0, sp - 2)
            hi = min(n_ctrl - 1, sp + 1)
            for mm in range(idx[lo], idx[hi] + 1):
                if mm not in keep:
                    keep.add(mm)
                    added = True
        if not added:
            break
    poly = pts[pruned]
    return _densify(poly, 0.5), False, poly


def _densify(pts: np.ndarray, step: float = 0.25) -> np.ndarray:
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + t * (b - a))
    return np.vstack(out)


def resample(points_ne: np.ndarray, ds: float, n_max: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Resample a polyline (N, 2) [north, east] (m) at arc-length spacing ``ds`` (m).

    Returns (points (n_max, 2), mask (n_max,) bool); the padding repeats the last point.
    Raises ValueError if ``n_max`` is too small for the path.
    """
    seg = np.hypot(*np.diff(points_ne, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = int(np.floor(s[-1] / ds)) + 1
    s_new = np.linspace(0.0, (n - 1) * ds, n)
    if s[-1] - s_new[-1] > 1e-9:
        s_new = np.append(s_new, s[-1])
    pts = np.column_stack([np.interp(s_new, s, points_ne[:, 0]), np.interp(s_new, s, points_ne[:, 1])])
    n_max = len(pts) if n_max is None else n_max
    if len(pts) > n_max:
        raise ValueError(f"path of {s[-1]:.0f} m needs {len(pts)} points at {ds} m spacing; n_max is {n_max}")
    out = np.repeat(pts[-1:], n_max, axis=0)
    out[: len(pts)] = pts
    mask = np.zeros(n_max, bool)
    mask[: len(pts)] = True
    return out, mask


def curvature(points_ne: np.ndarray) -> np.ndarray:
    """Signed curvature κ (1/m, positive = turning to starboard) by central differences."""
    if len(points_ne) < 3:
        return np.zeros(len(points_ne))
    dn, de = np.gradient(points_ne[:, 0]), np.gradient(points_ne[:, 1])
    ddn, dde = np.gradient(dn), np.gradient(de)
    den = (dn * dn + de * de) ** 1.5
    return np.where(den > 1e-12, (dn * dde - de * ddn) / np.maximum(den, 1e-12), 0.0)
