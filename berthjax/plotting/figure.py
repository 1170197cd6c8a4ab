"""Figure basics shared by every berthjax figure: the Agg backend, hull outlines, the harbour map,
the phase colours and bands, obstacles."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["hull_outline", "draw_map"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def hull_outline(north: float, east: float, psi: float, L: float, B: float) -> np.ndarray:
    """Closed pentagon (pointed bow) of a hull L × B at pose (N, E, ψ); returns (6, 2) [east, north]."""
    pts = np.array([[0.5 * L, 0.0], [0.35 * L, 0.5 * B], [-0.5 * L, 0.5 * B], [-0.5 * L, -0.5 * B], [0.35 * L, -0.5 * B], [0.5 * L, 0.0]])
    c, s = math.cos(psi), math.sin(psi)
    n = north + c * pts[:, 0] - s * pts[:, 1]
    e = east + s * pts[:, 0] + c * pts[:, 1]
    return np.column_stack([e, n])


def draw_map(ax, m, margin_m: float | None = None) -> None:
    """Land in grey and, if given, the dilated safety margin in light grey, in metres."""
    from ..costmap import dilate

    img = np.where(m.free, 1.0, 0.55)
    if margin_m:
        grown = dilate(m.free, margin_m, m.resolution)
        img = np.where(m.free & ~grown, 0.85, img)
    ax.imshow(img, cmap="gray", vmin=0, vmax=1, extent=m.extent_m, origin="upper", interpolation="nearest")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal")


_PHASE_COLOURS = ("C0", "C2", "C3", "k")


def _draw_obstacles(ax, spec, label=True):
    th = np.linspace(0, 2 * np.pi, 100)
    first = label
    for n0, e0, r0 in spec.circles:
        ax.fill(e0 + r0 * np.sin(th), n0 + r0 * np.cos(th), color="C1", alpha=0.9, label="unforeseen obstacles" if first else None)
        first = False
    for poly in spec.polygons:
        p = np.asarray(poly, float)
        ax.fill(p[:, 1], p[:, 0], color="C1", alpha=0.9, label="unforeseen obstacles" if first else None)
        first = False


def _phase_bands(ax, t, ph):
    """Light bands behind a time plot, one colour per mission phase."""
    if len(t) == 0:
        return
    change = np.nonzero(np.diff(ph))[0]
    starts = np.concatenate([[0], change + 1])
    ends = np.concatenate([change + 1, [len(t) - 1]])
    for a, b in zip(starts, ends):
        ax.axvspan(t[a], t[b], color=_PHASE_COLOURS[int(ph[a])], alpha=0.07, lw=0)
