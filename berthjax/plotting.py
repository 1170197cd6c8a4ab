"""Figures (matplotlib, Agg backend): trajectories with hull outlines and time series.

Why one file (≈590 lines): every figure here — scenario, encounter, mission, berthing, animation,
Monte-Carlo, planner — is drawn from the same few helpers (hull outlines, map background, phase
colours) and none is imported by the simulator; splitting it per figure would spread those helpers
without separating concepts.  It is the next candidate for a ``berthjax.plotting`` package when
the actuator panels of the finishing issue land."""

from __future__ import annotations

import math

import numpy as np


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


def draw_map(ax, m, margin_m: float | None = None) -> None:
    """Land in grey and, if given, the dilated safety margin in light grey, in metres."""
    from .costmap import dilate

    img = np.where(m.free, 1.0, 0.55)
    if margin_m:
        grown = dilate(m.free, margin_m, m.resolution)
        img = np.where(m.free & ~grown, 0.85, img)
    ax.imshow(img, cmap="gray", vmin=0, vmax=1, extent=m.extent_m, origin="upper", interpolation="nearest")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal")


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


_PHASE_COLOURS = ("C0", "C2", "C3", "k")


def _mission_arrays(prep, result):
    tr = result["trajectory"]
    return tr, np.asarray(tr.t), np.asarray(tr.x.eta, float), np.asarray(tr.phase)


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


def quay_distances(prep, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (m) of the bow and stern corners on the quay side to the quay line, over time.

    The quay line runs along the berth heading through P_b^f, offset by half the beam plus the
    fender gap measured at P_b^f on the quay side (the land field's distance there)."""
    from .land import sample_sdf

    L, B = float(prep.ship.vessel.L), float(prep.ship.vessel.B)
    bf = prep.berth_final
    psi = float(bf[2])
    side = prep.quay_side
    n_hat = np.array([-np.sin(psi), np.cos(psi)]) * side  # towards the quay
    gap = float(np.asarray(sample_sdf(prep.world.land, bf[0] + n_hat[0] * B / 2, bf[1] + n_hat[1] * B / 2)))
    gap = gap if np.isfinite(gap) and gap < 1e5 else 0.0
    quay = bf[:2] + n_hat * (B / 2 + gap)
    out = []
    for x_b in (0.5 * L, -0.5 * L):
        c, s = np.cos(eta[:, 2]), np.sin(eta[:, 2])
        y_b = side * B / 2
        pn = eta[:, 0] + c * x_b - s * y_b
        pe = eta[:, 1] + s * x_b + c * y_b
        out.append((quay[0] - pn) * n_hat[0] + (quay[1] - pe) * n_hat[1])
    return out[0], out[1]


def _phase_bands(ax, t, ph):
    """Light bands behind a time plot, one colour per mission phase."""
    if len(t) == 0:
        return
    change = np.nonzero(np.diff(ph))[0]
    starts = np.concatenate([[0], change + 1])
    ends = np.concatenate([change + 1, [len(t) - 1]])
    for a, b in zip(starts, ends):
        ax.axvspan(t[a], t[b], color=_PHASE_COLOURS[int(ph[a])], alpha=0.07, lw=0)


def _actuator_panels(axes, prep, tr, t, ph, sl=slice(None)):
    """Azimuth angles; thrusts as a fraction of their limits with saturation marked; commanded vs
    produced τ.  ``axes``: three axes; ``sl``: the time window."""
    thr = prep.ship.thrusters
    x = tr.x
    alpha = np.degrees(np.unwrap(np.asarray(x.thr.alpha, float), axis=0))[sl]  # continuous through ±180°
    F = np.asarray(x.thr.thrust, float)[sl]
    tt, pp = t[sl], ph[sl]
    a0, a1, a2 = axes
    a0.plot(tt, alpha[:, 0], lw=1, label="port azimuth α₁")
    a0.plot(tt, alpha[:, 1], lw=1, label="starboard azimuth α₂")
    a0.set_ylabel("azimuth angle [deg]")
    a0.legend(fontsize=7, loc="best")
    ahead = np.asarray(thr.az_max, float)
    astern = np.asarray(thr.az_rev, float)
    tun = float(thr.tun_max)
    frac = np.column_stack([np.where(F[:, i] >= 0, F[:, i] / ahead[i], F[:, i] / max(astern[i], 1e-9)) for i in range(2)]
                           + [F[:, 2] / tun])
    for i, lab in enumerate(("port azimuth", "starboard azimuth", "tunnel (bollard)")):
        a1.plot(tt, frac[:, i], lw=1, label=lab)
        sat = np.abs(frac[:, i]) >= 0.98
        if sat.any():
            a1.plot(tt[sat], frac[sat, i], "|", ms=4, color=f"C{i}")
    a1.axhline(1.0, color="k", lw=0.5, ls=":")
    a1.axhline(-1.0, color="k", lw=0.5, ls=":")
    a1.set_ylabel("thrust / limit (| : saturated)")
    a1.legend(fontsize=7, loc="best")
    tc, tp = np.asarray(tr.tau_cmd, float)[sl], np.asarray(tr.tau, float)[sl]
    L = float(prep.ship.vessel.L)
    for i, lab, scale in ((0, "X", 1e-6), (1, "Y", 1e-6), (2, "N / L", 1e-6 / L)):
        a2.plot(tt, tc[:, i] * scale, "--", lw=0.8, color=f"C{i}", label=f"{lab} commanded")
        a2.plot(tt, tp[:, i] * scale, lw=1, color=f"C{i}", label=f"{lab} produced")
    a2.set_ylabel("τ [MN]")
    a2.legend(fontsize=6, loc="best", ncol=3)
    for a in axes:
        _phase_bands(a, tt, pp)


def plot_mission(prep, result: dict, path: str, title: str = "") -> None:
    """Harbour, planned path, trajectory coloured by phase with time-stamped hull outlines,
    obstacles; and over time, on bands coloured by phase: speed, cross-track error, hull clearance,
    azimuth angles, thrusts against their limits (saturation marked) and commanded vs produced τ."""
    plt = _plt()
    tr, t, eta, ph = _mission_arrays(prep, result)
    L, B = float(prep.ship.vessel.L), float(prep.ship.vessel.B)
    fig = plt.figure(figsize=(15, 11))
    ax = fig.add_axes([0.05, 0.06, 0.52, 0.88])
    if prep.harbour is not None:
        draw_map(ax, prep.harbour)
    ax.plot(prep.plan_points[:, 1], prep.plan_points[:, 0], "--", color="0.4", lw=1.0, label="planned path")
    _draw_obstacles(ax, prep.spec)
    from .mission import PHASES

    for i, name in enumerate(PHASES):
        sel = ph == i
        if sel.any():
            e_ = np.where(sel, eta[:, 1], np.nan)
            n_ = np.where(sel, eta[:, 0], np.nan)
            ax.plot(e_, n_, color=_PHASE_COLOURS[i], lw=1.6, label=name)
    every = max(1, len(t) // 25)
    for j, k in enumerate(list(range(0, len(t), every)) + [len(t) - 1]):
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        ax.fill(o[:, 0], o[:, 1], fc="none", ec=_PHASE_COLOURS[int(ph[k])], lw=0.6)
        if j % 3 == 0 or k == len(t) - 1:  # time stamps on every third outline and the last
            ax.annotate(f"{t[k]:.0f} s", (eta[k, 1], eta[k, 0]), textcoords="offset points", xytext=(6, -8), fontsize=6,
                        color=_PHASE_COLOURS[int(ph[k])])
    tg = getattr(prep.world, "traffic", None)
    if tg is not None:  # other ships: their tracks, and their hulls at the own hull outlines' times (dashed)
        lims = ax.get_xlim(), ax.get_ylim()
        p0, v = np.asarray(tg.position, float), np.asarray(tg.velocity(), float)
        Lt, Bt, crs = np.asarray(tg.length, float), np.asarray(tg.beam, float), np.asarray(tg.course, float)
        for j in range(int(np.sum(np.asarray(tg.mask)))):
            q = p0[j][None, :] + t[:, None] * v[j][None, :]
            ax.plot(q[:, 1], q[:, 0], ":", color="C4", lw=1.0, label="traffic" if j == 0 else None)
            d = np.hypot(q[:, 0] - eta[:, 0], q[:, 1] - eta[:, 1])
            k = int(np.argmin(d))
            ax.plot([eta[k, 1], q[k, 1]], [eta[k, 0], q[k, 0]], "-", color="C4", lw=1.5)
            for kk in list(range(0, len(t), every)):
                o = hull_outline(q[kk, 0], q[kk, 1], crs[j], Lt[j], Bt[j])
                ax.fill(o[:, 0], o[:, 1], fc="none", ec="C4", lw=0.6, ls="--")
        ax.set_xlim(*lims[0])
        ax.set_ylim(*lims[1])
    bi, bf = prep.berth_initial, prep.berth_final
    ax.plot(bi[1], bi[0], "o", ms=5, mfc="none", color="C3", label="$P_b^i$")
    ax.plot(bf[1], bf[0], "s", ms=5, mfc="none", color="k", label="$P_b^f$")
    if prep.harbour is None:
        ax.set_aspect("equal")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
    ax.legend(fontsize=7, loc="best")
    r = {k: v for k, v in result.items() if k != "trajectory"}
    clr = r.get('min_clearance_m')
    cpa_ = r.get("min_cpa_m")
    ax.set_title(title or (f"{r['scenario']}: {r['status']}" + (f", min hull clearance {clr:.1f} m" if clr is not None else "")
                           + (f", min CPA to traffic {cpa_:.0f} m" if cpa_ is not None else "")), fontsize=9)
    nu = np.asarray(tr.x.nu, float)
    axes = [fig.add_axes([0.63, 0.06 + 0.152 * i, 0.35, 0.125]) for i in (5, 4, 3, 2, 1, 0)]
    axes[0].plot(t, nu[:, 0], lw=1, label="u")
    axes[0].plot(t, nu[:, 1], lw=1, label="v")
    u_d = np.where(np.asarray(tr.phase) <= 1, np.asarray(tr.u_d), np.nan)
    axes[0].plot(t, u_d, "--", lw=1, label="$u_d$ (path following)")
    axes[0].set_ylabel("speed [m/s]")
    axes[0].legend(fontsize=7)
    axes[1].plot(t, np.asarray(tr.e), lw=1)
    axes[1].set_ylabel("cross-track e [m]")
    cl = np.asarray(tr.clearance, float)
    axes[2].semilogy(t, np.maximum(cl, 0.1), lw=1)
    axes[2].set_ylabel("hull clearance [m]")
    _actuator_panels(axes[3:], prep, tr, t, ph)
    axes[5].set_xlabel("t [s] (bands: transit, approach, berth, done)")
    for a in axes:
        a.grid(alpha=0.3)
    for a in axes[:3]:
        _phase_bands(a, t, ph)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_berthing(prep, result: dict, path: str, title: str = "") -> None:
    """Berthing close-up: the last approach and sideways step with hull outlines and the quay,
    and the bow/stern distances to the quay, heading error and sway speed over time."""
    plt = _plt()
    tr, t, eta, ph = _mission_arrays(prep, result)
    L, B = float(prep.ship.vessel.L), float(prep.ship.vessel.B)
    sel = ph >= 1
    if not sel.any():
        sel = np.ones_like(ph, bool)
    k0 = int(np.argmax(sel))
    fig = plt.figure(figsize=(15, 11))
    ax = fig.add_axes([0.05, 0.06, 0.45, 0.88])
    bf = prep.berth_final
    span = 1.3 * L
    if prep.harbour is not None:
        draw_map(ax, prep.harbour)
    ax.set_xlim(bf[1] - span, bf[1] + span)
    ax.set_ylim(bf[0] - span, bf[0] + span)
    ax.set_aspect("equal")
    ax.plot(eta[k0:, 1], eta[k0:, 0], color="C0", lw=1.2)
    dp = np.where(ph >= 1)[0]
    pick = dp[np.linspace(0, len(dp) - 1, 12).astype(int)] if len(dp) else [len(t) - 1]
    for k in pick:
        o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
        ax.fill(o[:, 0], o[:, 1], fc="none", ec=_PHASE_COLOURS[int(ph[k])], lw=0.8)
        ax.annotate(f"{t[k]:.0f} s", (eta[k, 1], eta[k, 0]), fontsize=6, color=_PHASE_COLOURS[int(ph[k])])
    o = hull_outline(bf[0], bf[1], bf[2], L, B)
    ax.plot(o[:, 0], o[:, 1], "k--", lw=0.8, label="$P_b^f$")
    _draw_obstacles(ax, prep.spec)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    handles, labels = [], []
    for h, lab in zip(*ax.get_legend_handles_labels()):  # only what is in view
        try:
            ext = h.get_path().transformed(h.get_transform() - ax.transData).get_extents() if hasattr(h, "get_path") else None
        except (AttributeError, ValueError):
            ext = None
        if ext is None or (ext.x1 >= x0 and ext.x0 <= x1 and ext.y1 >= y0 and ext.y0 <= y1):
            handles.append(h)
            labels.append(lab)
    ax.legend(handles, labels, fontsize=7)
    r = {k: v for k, v in result.items() if k != "trajectory"}
    pe, he = r.get("berth_position_error_m"), r.get("berth_heading_error_deg")
    ax.set_title(title or (f"berthing ({r['status']}): position error {pe:.2f} m, heading error {he:.2f}°"
                           if pe is not None and he is not None else f"berthing ({r['status']})"), fontsize=9)
    bow, stern = quay_distances(prep, eta)
    tt = t[k0:]
    panels = [fig.add_axes([0.57, 0.06 + 0.152 * i, 0.4, 0.125]) for i in (5, 4, 3, 2, 1, 0)]
    a1 = panels[0]
    a1.plot(tt, bow[k0:], lw=1, label="bow corner")
    a1.plot(tt, stern[k0:], lw=1, label="stern corner")
    a1.set_ylabel("distance to quay [m]")
    a1.set_yscale("symlog", linthresh=1.0)
    a1.axhline(0.0, color="k", lw=0.6)
    a1.legend(fontsize=7)
    a2 = panels[1]
    eta_d = np.asarray(tr.eta_d, float)
    dev = np.degrees((eta[:, 2] - eta_d[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    a2.plot(tt, np.where(ph[k0:] >= 1, dev[k0:], np.nan), lw=1, label="ψ − ψ_d")
    a2.plot(tt, np.degrees((eta[k0:, 2] - bf[2] + np.pi) % (2 * np.pi) - np.pi), lw=1, label="ψ − ψ_b")
    a2.set_ylabel("heading [deg]")
    lim = np.nanmax(np.abs(np.concatenate([np.where(ph[k0:] >= 1, dev[k0:], np.nan), [1.0]])))
    a2.set_ylim(-1.1 * lim, 1.1 * lim)  # never clipped
    a2.legend(fontsize=7)
    a3 = panels[2]
    nu = np.asarray(tr.x.nu, float)
    a3.plot(tt, nu[k0:, 0], lw=1, label="u")
    a3.plot(tt, nu[k0:, 1], lw=1, label="v")
    a3.set_ylabel("speed [m/s]")
    a3.legend(fontsize=7)
    _actuator_panels(panels[3:], prep, tr, t, ph, slice(k0, None))
    panels[5].set_xlabel("t [s] (bands: approach, berth, done)")
    for a in panels[:3]:
        _phase_bands(a, tt, ph[k0:])
    for a in panels:
        a.grid(alpha=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
    from .mission import PHASES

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


def plot_montecarlo(prep, res, summary: dict, path: str) -> None:
    """Monte-Carlo figure: outcome map (tracks fanned over the harbour, failures in red), CDFs of
    the headline metrics, and success rate against wind and current strength."""
    from .mission import BERTHED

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
    n_ok = n_bad = 0
    for i, tr in sorted(res.tracks.items()):
        bad = int(res.status[i]) != BERTHED
        ax.plot(tr[:, 1], tr[:, 0], color="C3" if bad else "0.35", lw=1.0 if bad else 0.5, alpha=0.9 if bad else 0.4,
                label=("failed" if not n_bad else None) if bad else ("berthed" if not n_ok else None))
        n_bad += bad
        n_ok += not bad
        if bad:
            e = tr[-1]
            o = hull_outline(e[0], e[1], e[2], float(prep.ship.vessel.L), float(prep.ship.vessel.B))
            ax.fill(o[:, 0], o[:, 1], fc="none", ec="C3", lw=1.0)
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
