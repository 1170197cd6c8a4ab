"""The whole mission's figures: harbour and track with time-stamped hulls, and over time (on phase
bands) speed, cross-track error, clearance and the actuators; the berthing close-up."""

from __future__ import annotations

import numpy as np

from .figure import _PHASE_COLOURS, _draw_obstacles, _phase_bands, _plt, draw_map, hull_outline


def _mission_arrays(prep, result):
    tr = result["trajectory"]
    return tr, np.asarray(tr.t), np.asarray(tr.x.eta, float), np.asarray(tr.phase)


def quay_distances(prep, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (m) of the bow and stern corners on the quay side to the quay line, over time.

    The quay line runs along the berth heading through P_b^f, offset by half the beam plus the
    fender gap measured at P_b^f on the quay side (the land field's distance there)."""
    from ..land import sample_sdf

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
    route = result.get("route")
    if route is not None and result.get("replans"):  # the route re-planned round the sensed obstacles (berthjax.replan)
        ax.plot(route[:, 1], route[:, 0], "-.", color="C1", lw=1.0, label=f"re-planned route ({result['replans']}×)")
    _draw_obstacles(ax, prep.spec)
    from ..mission import PHASES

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
    r = {k: v for k, v in result.items() if k not in ("trajectory", "route")}
    clr = r.get('min_clearance_m')
    cpa_ = r.get("min_cpa_m")
    ax.set_title(title or (f"{r['scenario']}: {r['status']}" + (f" ({r['stop_reason']})" if r.get("stop_reason") else "")
                           + (f", min hull clearance {clr:.1f} m" if clr is not None else "")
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
    r = {k: v for k, v in result.items() if k not in ("trajectory", "route")}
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
