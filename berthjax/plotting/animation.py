"""The mission as a GIF, drawn by blitting."""

from __future__ import annotations

import numpy as np

from .figure import _PHASE_COLOURS, _draw_obstacles, _plt, draw_map, hull_outline
from .mission import _mission_arrays


def animate_mission(prep, result: dict, path: str, frames: int = 120, fps: int = 12, width_px: int = 800,
                    progress=None) -> None:
    """GIF of the mission, ``width_px`` wide, with an inset that follows the ship (±600 m) so the
    hull is seen at berthing scale.  ``progress(frame, frames)`` is called as frames are drawn.

    Drawn by blitting: the harbour is rendered once and restored for every frame, on which only the
    trail, the hull, the clock and the inset (the map cropped around the ship) are drawn; frames are
    quantised to a shared palette and written by Pillow (which ships with matplotlib)."""
    plt = _plt()
    from PIL import Image

    tr, t, eta, ph = _mission_arrays(prep, result)
    L, B = float(prep.ship.vessel.L), float(prep.ship.vessel.B)
    fig, ax = plt.subplots(figsize=(8.0, 7.5), dpi=width_px / 8.0)
    if prep.harbour is not None:
        draw_map(ax, prep.harbour)
    else:
        ax.set_aspect("equal")
        pad = 500.0
        ax.set_xlim(eta[:, 1].min() - pad, eta[:, 1].max() + pad)
        ax.set_ylim(eta[:, 0].min() - pad, eta[:, 0].max() + pad)
    ax.plot(prep.plan_points[:, 1], prep.plan_points[:, 0], "--", color="0.5", lw=0.8)
    _draw_obstacles(ax, prep.spec, label=False)
    inset = ax.inset_axes([0.60, 0.02, 0.38, 0.38])
    inset.set_xticks([])
    inset.set_yticks([])
    half = 600.0
    m = prep.harbour
    img = np.where(m.free, 1.0, 0.55) if m is not None else None
    crop = inset.imshow(np.ones((2, 2)), cmap="gray", vmin=0, vmax=1, origin="upper", interpolation="nearest",
                        extent=(0, 1, 0, 1)) if m is not None else None
    inset.plot(prep.plan_points[:, 1], prep.plan_points[:, 0], "--", color="0.5", lw=0.8)
    _draw_obstacles(inset, prep.spec, label=False)
    inset.set_aspect("equal")
    (trail,) = ax.plot([], [], color="C0", lw=1.2, animated=True)
    (hull,) = ax.plot([], [], color="k", lw=1.0, animated=True)
    (trail_i,) = inset.plot([], [], color="C0", lw=1.0)
    (hull_i,) = inset.plot([], [], color="k", lw=1.4)
    txt = ax.text(0.02, 0.97, "", transform=ax.transAxes, fontsize=9, va="top", animated=True,
                  bbox=dict(fc="white", ec="none", alpha=0.8))
    inset.set_animated(True)
    from ..mission import PHASES

    ks = np.unique(np.linspace(0, len(t) - 1, max(2, frames)).astype(int))
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for i, k in enumerate(ks):
        fig.canvas.restore_region(background)
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        colour = _PHASE_COLOURS[int(ph[k])]
        for tr_, hu in ((trail, hull), (trail_i, hull_i)):
            tr_.set_data(eta[: k + 1, 1], eta[: k + 1, 0])
            hu.set_data(o[:, 0], o[:, 1])
            hu.set_color(colour)
        n_c, e_c = eta[k, 0], eta[k, 1]
        if m is not None:  # the map around the ship only: resampling the whole chart every frame is the slow part
            r0, c0 = m.to_cell(n_c + half, e_c - half)
            r1, c1 = m.to_cell(n_c - half, e_c + half)
            H, W = m.shape
            r0, r1, c0, c1 = max(int(r0), 0), min(int(r1) + 1, H), max(int(c0), 0), min(int(c1) + 1, W)
            if r1 > r0 and c1 > c0:
                crop.set_data(img[r0:r1, c0:c1])
                e_lo, _, n_lo, _ = m.extent_m
                crop.set_extent((e_lo + c0 * m.resolution, e_lo + c1 * m.resolution,
                                 n_lo + (H - r1) * m.resolution, n_lo + (H - r0) * m.resolution))
        inset.set_xlim(e_c - half, e_c + half)
        inset.set_ylim(n_c - half, n_c + half)
        txt.set_text(f"t = {t[k]:6.0f} s  {PHASES[int(ph[k])]}   (inset: ±{half:.0f} m around the ship)")
        for artist in (trail, hull, inset, txt):
            fig.draw_artist(artist)
        rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3]
        images.append(Image.fromarray(rgb.copy()))
        if progress is not None:
            progress(i + 1, len(ks))
    plt.close(fig)
    palette = images[len(images) // 2].quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames_p = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    frames_p[0].save(path, format="GIF", save_all=True, append_images=frames_p[1:], duration=int(1000 / fps), loop=0)
