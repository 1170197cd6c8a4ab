"""The Monte-Carlo figure."""

from __future__ import annotations

import numpy as np

from .figure import _draw_obstacles, _plt, draw_map, hull_outline


def plot_montecarlo(prep, res, summary: dict, path: str) -> None:
    """Monte-Carlo figure: outcome map (tracks fanned over the harbour, failures in red), CDFs of
    the headline metrics, and success rate against wind and current strength."""
    from ..mission import BERTHED

    plt = _plt()
    fig = plt.figure(figsize=(15, 8.5))
    gs = fig.add_gridspec(2, 4, width_ratios=[1.6, 1, 1, 1])
    ax = fig.add_subplot(gs[:, 0])
    if prep.harbour is not None:
        draw_map(ax, prep.harbour)
    else:
        ax.set_aspect("equal")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
    pts = prep.plan_points
    ax.plot(pts[:, 1], pts[:, 0], color="C0", lw=1.0, ls="--", label="planned path")
    _draw_obstacles(ax, prep.spec)
    from ..mission import STOPPED

    labelled: set = set()
    for i, tr in sorted(res.tracks.items()):
        st = int(res.status[i])
        kind = "berthed" if st == BERTHED else ("stopped" if st == STOPPED else "failed")
        colour = {"berthed": "0.35", "stopped": "C1", "failed": "C3"}[kind]
        bad = kind != "berthed"
        ax.plot(tr[:, 1], tr[:, 0], color=colour, lw=1.0 if bad else 0.5, alpha=0.9 if bad else 0.4,
                label=None if kind in labelled else kind)
        labelled.add(kind)
        if bad:  # where it ended: the hull at the last track sample
            e = tr[-1]
            o = hull_outline(e[0], e[1], e[2], float(prep.ship.vessel.L), float(prep.ship.vessel.B))
            ax.fill(o[:, 0], o[:, 1], fc="none", ec=colour, lw=1.0)
    bf = prep.berth_final
    o = hull_outline(bf[0], bf[1], bf[2], float(prep.ship.vessel.L), float(prep.ship.vessel.B))
    ax.fill(o[:, 0], o[:, 1], fc="none", ec="C2", lw=1.2, label="berth")
    if res.tracks:
        allp = np.concatenate(list(res.tracks.values()))
        pad = 400.0
        ax.set_xlim(min(allp[:, 1].min(), pts[:, 1].min()) - pad, max(allp[:, 1].max(), pts[:, 1].max()) + pad)
        ax.set_ylim(min(allp[:, 0].min(), pts[:, 0].min()) - pad, max(allp[:, 0].max(), pts[:, 0].max()) + pad)
    ax.legend(fontsize=7, loc="best")
    sc = summary["status_counts"]
    ax.set_title(f"{summary['scenario']}: {summary['samples']} samples, success {100 * summary['success_rate']:.1f} %\n"
                 + ", ".join(f"{k} {v}" for k, v in sc.items() if v), fontsize=9)
    panels = [("berth_position_error_m", "final position error [m]"), ("berth_heading_error_deg", "final heading error [deg]"),
              ("max_heading_deviation_deg", "max |ψ − ψ_d| under DP [deg]"), ("min_clearance_m", "min hull clearance [m]"),
              ("time_to_berth_s", "time to berth [s]")]
    slots = [gs[0, 1], gs[0, 2], gs[0, 3], gs[1, 1], gs[1, 2]]
    for (key, label), slot in zip(panels, slots):
        a = fig.add_subplot(slot)
        vals = res.metrics[key]
        if key in ("berth_position_error_m", "berth_heading_error_deg"):
            vals = np.where(res.status == BERTHED, vals, np.nan)  # a failed mission's "berth error" is its distance away
            label += " (berthed)"
        v = np.sort(vals[np.isfinite(vals)])
        if v.size:
            a.step(v, np.arange(1, v.size + 1) / v.size, where="post", color="C0")
            p95 = float(np.percentile(v, 95))
            a.axvline(p95, color="0.5", ls=":", lw=0.8, label=f"p95 {p95:.3g}")
            a.legend(fontsize=7, loc="lower right")
        a.set_xlabel(label, fontsize=8)
        a.set_ylabel("fraction of samples", fontsize=8)
        a.grid(alpha=0.3)
        a.tick_params(labelsize=7)
    a = fig.add_subplot(gs[1, 3])
    ok = res.status == BERTHED
    for key, label, color in (("wind_speed", "wind speed [m/s] / 10", "C0"), ("current_speed", "current [m/s] / 0.3", "C1")):
        x = res.params[key]
        hi = max(float(np.nanmax(x)), 1e-9)
        edges = np.linspace(0.0, hi, 6)
        idx = np.clip(np.digitize(x, edges) - 1, 0, 4)
        centres = 0.5 * (edges[:-1] + edges[1:])
        rate = [np.mean(ok[idx == b]) if np.any(idx == b) else np.nan for b in range(5)]
        a.plot(centres / hi, rate, "o-", color=color, label=f"{key.replace('_', ' ')} (max {hi:.2g} m/s)")
    a.set_ylim(-0.02, 1.02)
    a.set_xlabel("disturbance / its largest sample", fontsize=8)
    a.set_ylabel("success rate", fontsize=8)
    a.legend(fontsize=7)
    a.grid(alpha=0.3)
    a.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
