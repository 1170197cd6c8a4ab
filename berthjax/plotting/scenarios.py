"""Figures of the thesis's scenarios run alone: turning circle, plan, DP step, encounters, path following."""

from __future__ import annotations

import numpy as np

from .figure import _plt, draw_map, hull_outline


def plot_turning_circle(result: dict, path: str, L: float, B: float) -> None:
    """Trajectory (east right, north up) with hull outlines, and the time series of u, r and N."""
    plt = _plt()
    tr = result["trajectory"]
    t, eta, nu, tau = tr["t"], tr["eta"], tr["nu"], tr["tau"]
    fig = plt.figure(figsize=(11, 5.5))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(eta[:, 1], eta[:, 0], lw=1.2, color="C0", label="track")
    every = max(1, len(t) // 24)
    for k in range(0, len(t), every):
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        ax.fill(o[:, 0], o[:, 1], fc="none", ec="0.3", lw=0.7)
    R = result.get("turning_radius_m")
    if R:
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(result["centre_east_m"] + R * np.sin(th), result["centre_north_m"] + R * np.cos(th), "--", color="C3", lw=0.8,
                label=f"fitted circle R = {R:.0f} m")
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("turning circle at 4 m/s, " + ("with TA" if result.get("thrust_allocation") else "ideal actuators"))
    ax.grid(alpha=0.3)
    for i, (y, lab) in enumerate(((nu[:, 0], "u [m/s]"), (np.degrees(nu[:, 2]), "r [deg/s]"), (tau[:, 2] / 1e6, "N [MN·m]"))):
        a = fig.add_subplot(3, 2, 2 * (i + 1))
        a.plot(t, y, lw=1)
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        if i == 2:
            a.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_plan(m, res, path: str, title: str | None = None) -> None:
    """Harbour (land grey), dilated margin (light), grid path, smoothed path, start and goal."""
    plt = _plt()
    H, W = m.shape
    fig_w = 10.0
    fig, ax = plt.subplots(figsize=(fig_w, max(3.0, fig_w * H / W * 0.9 + 0.8)))
    draw_map(ax, m, res.options.safety_margin)
    n = int(res.mask.sum())
    ax.plot(res.grid_path[:, 1], res.grid_path[:, 0], color="C1", lw=0.8, alpha=0.8, label="A* grid path")
    ax.plot(res.path[:n, 1], res.path[:n, 0], color="C0", lw=1.8, label="smoothed path")
    ax.plot(res.start.east, res.start.north, "o", color="green", ms=7, label="start")
    ax.plot(res.goal[1], res.goal[0], "o", color="red", ms=7, label="goal")
    if m.berth is not None:
        ax.plot(m.berth.east, m.berth.north, "s", color="red", ms=5, mfc="none", label="berth $P_b^f$")
    ax.set_title(title or (f"{m.name}: {res.length_m:.0f} m, search {res.runtime_s:.2f} s, "
                           f"min clearance {res.min_clearance_m:.0f} m, min radius {res.min_turn_radius_m:.0f} m"), fontsize=9)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_dp(result: dict, path: str, L: float, B: float, title: str = "") -> None:
    """DP step like the thesis's Figs. 8.16–8.19: track with hull outlines, η vs η_d,
    commanded vs produced τ, azimuth angles and thrusts."""
    plt = _plt()
    tr = result["trajectory"]
    t, eta, eta_d, tc, tau = tr["t"], tr["eta"], tr["eta_d"], tr["tau_cmd"], tr["tau"]
    fig = plt.figure(figsize=(13, 8))
    ax = fig.add_subplot(1, 3, 1)
    every = max(1, len(t) // 10)
    for k in range(0, len(t), every):
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        ax.fill(o[:, 0], o[:, 1], fc="none", ec="0.4", lw=0.7)
    o = hull_outline(tr["target"][0], tr["target"][1], tr["target"][2], L, B)
    ax.fill(o[:, 0], o[:, 1], fc="none", ec="C3", lw=1.2, ls="--", label="final pose")
    ax.plot(eta[:, 1], eta[:, 0], color="C0", lw=1.2, label="track")
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    panels = [
        ("north [m]", eta[:, 0], eta_d[:, 0]), ("east [m]", eta[:, 1], eta_d[:, 1]),
        ("ψ [deg]", np.degrees(eta[:, 2]), np.degrees(eta_d[:, 2])),
        ("X [kN]", tau[:, 0] / 1e3, tc[:, 0] / 1e3), ("Y [kN]", tau[:, 1] / 1e3, tc[:, 1] / 1e3),
        ("N [MN·m]", tau[:, 2] / 1e6, tc[:, 2] / 1e6),
    ]
    for i, (lab, a, b) in enumerate(panels):
        axp = fig.add_subplot(4, 3, 2 + 3 * (i % 3) + (i // 3))  # η in the middle column, τ on the right
        axp.plot(t, a, lw=1, label="actual" if i < 3 else "produced τ")
        axp.plot(t, b, lw=1, ls="--", label="η_d" if i < 3 else "commanded τ")
        axp.set_ylabel(lab, fontsize=8)
        axp.grid(alpha=0.3)
        axp.tick_params(labelsize=7)
        if i in (0, 3):
            axp.legend(fontsize=7)
    ax_a = fig.add_subplot(4, 3, 11)
    ax_a.plot(t, np.degrees(tr["alpha"]), lw=1)
    ax_a.set_ylabel("azimuth α [deg]", fontsize=8)
    ax_a.set_xlabel("t [s]")
    ax_a.grid(alpha=0.3)
    ax_f = fig.add_subplot(4, 3, 12)
    ax_f.plot(t, tr["thrust"] / 1e3, lw=1)
    ax_f.legend(["port az", "stbd az", "tunnel"], fontsize=7)
    ax_f.set_ylabel("thrust [kN]", fontsize=8)
    ax_f.set_xlabel("t [s]")
    ax_f.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_encounter(result: dict, path: str, L: float, B: float, title: str = "") -> None:
    """Own and target tracks with hull outlines at equal times (same colour = same time, every
    two minutes up to the last CPA), each CPA marked and annotated with its rule and the own
    ship's action, and the hull-to-hull clearance to each target against time."""
    plt = _plt()
    tr = result["trajectory"]
    t, eta, tg = tr["t"], tr["eta"], tr["targets"]
    m = tg.shape[1]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 6.8), gridspec_kw={"width_ratios": [1.3, 1]})
    ax.plot(eta[:, 1], eta[:, 0], color="k", lw=1.4, label="own ship")
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    k_cpas = [int(np.argmin(tr["clearance"][:, j])) for j in range(m)]
    k_end = min(len(t) - 1, max(k_cpas) + int(300 / dt))
    ks = list(range(0, k_end + 1, max(1, int(120 / dt))))
    cmap = plt.get_cmap("viridis")
    for i, k in enumerate(ks):
        col = cmap(i / max(1, len(ks) - 1))
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        ax.fill(o[:, 0], o[:, 1], fc="none", ec=col, lw=0.9)
        for j in range(m):
            Lt, Bt = tr["target_size"][j]
            o = hull_outline(tg[k, j, 0], tg[k, j, 1], tr["target_course"][j], Lt, Bt)
            ax.fill(o[:, 0], o[:, 1], fc="none", ec=col, lw=0.9, ls="--")
    pts = [eta[: k_end + 1, :2]] + [tg[: k_end + 1, j] for j in range(m)]
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - 300.0, allp.max(axis=0) + 300.0
    for j in range(m):
        colr = f"C{j + 1}"
        ax.plot(tg[:, j, 1], tg[:, j, 0], color=colr, lw=1.0, ls="--", label=f"target {j}")
        k = k_cpas[j]
        ax.plot([eta[k, 1], tg[k, j, 1]], [eta[k, 0], tg[k, j, 0]], "-", color=colr, lw=2.0)
        ax.plot([eta[k, 1], tg[k, j, 1]], [eta[k, 0], tg[k, j, 0]], "o", color=colr, ms=3)
        e = result["encounters"][j]
        mark = "" if e["compliant"] else "  NOT COMPLIANT"
        ax.annotate(f"{j}: {e['rule']}, CPA {e['cpa_m']:.0f} m at {e['t_cpa_s']:.0f} s\n{e['own_action']}{mark}",
                    (tg[k, j, 1], tg[k, j, 0]), fontsize=7, xytext=(8, -22 - 10 * j), textcoords="offset points", color=colr)
        ax2.plot(t, np.maximum(tr["clearance"][:, j], 1.0), color=colr, label=f"target {j}")
    ax.set_xlim(lo[1], hi[1])
    ax.set_ylim(lo[0], hi[0])
    ax.set_aspect("equal")
    ax.set(xlabel="east [m]", ylabel="north [m]")
    ax.legend(fontsize=8, loc="lower left")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0.0, float(t[ks[-1]])))
    fig.colorbar(sm, ax=ax, orientation="horizontal", shrink=0.7, pad=0.09,
                 label="time of the hull outlines [s] (solid: own ship, dashed: targets)")
    ax.set_title(title, fontsize=9)
    ax2.axhline(L, color="0.5", ls=":", lw=0.8, label="one ship length")
    ax2.set(xlabel="t [s]", ylabel="hull-to-hull clearance [m] (log; ≤ 1 m shown as 1 m)", yscale="log")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_encounter_mc(out: dict, per: dict, path: str, L: float) -> None:
    """Random-encounter Monte-Carlo: where the targets came from (bearing at the start vs. their
    course relative to the own ship, coloured by the hull-to-hull CPA, failures ringed), the CPA's
    distribution against one ship length, and the success rate per COLREGS rule."""
    plt = _plt()
    cpa = np.asarray(per["min_cpa_m"], float)
    ok = (np.asarray(per["status"]) == "passed") & np.asarray(per["compliant"], bool) & (cpa >= L)
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(16, 5.2), gridspec_kw={"width_ratios": [1.3, 1, 1]})
    brg = np.asarray(per["bearing_deg"], float)
    crs = (np.asarray(per["course_deg"], float) + 180.0) % 360.0 - 180.0
    sc = a1.scatter(brg, crs, c=np.clip(cpa, 0, 3 * L), s=4, cmap="viridis")
    a1.scatter(brg[~ok], crs[~ok], s=40, facecolors="none", edgecolors="r", label=f"failed ({int((~ok).sum())})")
    fig.colorbar(sm := sc, ax=a1, label="hull-to-hull CPA [m] (clipped at 3 L)")
    del sm
    a1.set(xlabel="target's bearing from the own ship at the start [deg] (+ = starboard)",
           ylabel="target's course relative to the own ship [deg]", xlim=(-180, 180), ylim=(-180, 180))
    a1.legend(fontsize=8, loc="upper right")
    a1.set_title(f"{out['samples']} random encounters, success {100 * out['success_rate']:.2f} %", fontsize=10)
    c = np.sort(cpa[np.isfinite(cpa)])
    a2.plot(c, np.arange(1, c.size + 1) / max(1, c.size), color="C0")
    a2.axvline(L, color="r", ls=":", label=f"one ship length ({L:.0f} m)")
    a2.set(xlabel="hull-to-hull CPA [m]", ylabel="fraction of samples ≤ CPA", xscale="log")
    a2.legend(fontsize=8)
    a2.set_title("CPA distribution (CDF)", fontsize=10)
    rules = list(out["by_rule"])
    rates = [100 * out["by_rule"][r]["success_rate"] for r in rules]
    ns = [out["by_rule"][r]["samples"] for r in rules]
    a3.barh(range(len(rules)), rates, color="C2")
    a3.set_yticks(range(len(rules)), [f"{r}\n(n = {n})" for r, n in zip(rules, ns)], fontsize=7)
    a3.set(xlabel="success [%]", xlim=(min(90.0, min(rates, default=100.0) - 1.0), 100.5))
    a3.set_title("by encounter (first COLREGS classification)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_path_following(result: dict, path: str, L: float, B: float, title: str = "") -> None:
    """Path following like the thesis's Figs. 8.9–8.11: path and track with hull outlines,
    cross-track error, commanded vs produced yaw moment, azimuth angles."""
    plt = _plt()
    tr = result["trajectory"]
    t, eta, e = tr["t"], tr["eta"], tr["e"]
    fig = plt.figure(figsize=(13, 7))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(tr["path"][:, 1], tr["path"][:, 0], color="C3", lw=1.2, label="path")
    ax.plot(eta[:, 1], eta[:, 0], color="C0", lw=1.2, label="ship")
    th = np.linspace(0, 2 * np.pi, 100)
    for k, (n0, e0, r0) in enumerate(tr.get("obstacles", [])):
        ax.fill(e0 + r0 * np.sin(th), n0 + r0 * np.cos(th), color="0.3", label="obstacles" if k == 0 else None)
    for k, poly in enumerate(tr.get("polygons", [])):
        ax.fill(poly[:, 1], poly[:, 0], color="0.3", label="obstacles" if k == 0 and not len(tr.get("obstacles", [])) else None)
    for k, (n0, e0, r0) in enumerate(tr.get("merged", [])):
        ax.plot(e0 + r0 * np.sin(th), n0 + r0 * np.cos(th), ":", color="C1", lw=0.8, label="after clustering" if k == 0 else None)
    every = max(1, len(t) // 20)
    for k in range(0, len(t), every):
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        ax.fill(o[:, 0], o[:, 1], fc="none", ec="0.35", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    a1 = fig.add_subplot(3, 2, 2)
    a1.plot(t, e, lw=1)
    a1.set_ylabel("cross-track e [m]")
    a1.grid(alpha=0.3)
    a2 = fig.add_subplot(3, 2, 4)
    a2.plot(t, tr["tau"][:, 2] / 1e6, lw=1, label="produced")
    a2.plot(t, np.clip(tr["tau_cmd"][:, 2] / 1e6, -100, 100), lw=1, ls="--", label="commanded (clipped ±100)")
    a2.set_ylabel("N [MN·m]")
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3)
    a3 = fig.add_subplot(3, 2, 6)
    a3.plot(t, np.degrees(tr["alpha"]), lw=1)
    a3.set_ylabel("azimuth α [deg]")
    a3.set_xlabel("t [s]")
    a3.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
