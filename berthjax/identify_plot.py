"""The identification figure: logged vs fitted motion per log, held-out validation, and the
parameters with their 95 % intervals and correlations (matplotlib, Agg backend)."""

from __future__ import annotations

import math

import numpy as np

from .plotting import _plt

__all__ = ["plot_identification"]


def plot_identification(result, logs, path: str, validation=None) -> None:
    """Write the figure of an :class:`~berthjax.identify.IdentifyResult` fitted to ``logs``.

    One row per log: track (logged samples, the fitted multiple-shooting segments), heading over
    time, and the position residual.  ``validation``: a list of ``(log, t, η̂_fitted, η̂_nominal)``
    single-shot predictions on held-out logs (:func:`berthjax.identify.predict`), one row each.
    Last row: each parameter's estimate over its nominal value with the 95 % interval (grey where
    not identified) and the correlation matrix."""
    plt = _plt()
    validation = validation or []
    rows = len(logs) + len(validation) + 1
    fig, axes = plt.subplots(rows, 3, figsize=(15, 3.4 * rows), squeeze=False)
    t_seg, x_seg, seg_log = result.segment_trajectories()
    for i, lg in enumerate(logs):
        a_tr, a_psi, a_res = axes[i]
        a_tr.plot(lg.eta[:, 1], lg.eta[:, 0], ".", ms=1.5, color="0.6", label="logged")
        a_psi.plot(lg.t, np.degrees(np.unwrap(np.nan_to_num(lg.eta[:, 2]))), ".", ms=1.5, color="0.6", label="logged")
        pred_n = np.interp(lg.t, t_seg[seg_log == i].ravel(), x_seg[seg_log == i][..., 0].ravel())
        pred_e = np.interp(lg.t, t_seg[seg_log == i].ravel(), x_seg[seg_log == i][..., 1].ravel())
        for k in np.nonzero(seg_log == i)[0]:
            a_tr.plot(x_seg[k, :, 1], x_seg[k, :, 0], "-", lw=1.0, color="C0", label="fitted" if k == np.nonzero(seg_log == i)[0][0] else None)
            a_psi.plot(t_seg[k], np.degrees(x_seg[k, :, 2]), "-", lw=1.0, color="C0")
        a_res.plot(lg.t, pred_n - lg.eta[:, 0], lw=0.6, label="north")
        a_res.plot(lg.t, pred_e - lg.eta[:, 1], lw=0.6, label="east")
        a_tr.set(xlabel="east (m)", ylabel="north (m)", title=f"{lg.name}: track")
        a_tr.set_aspect("equal", adjustable="datalim")
        a_tr.legend(loc="best", fontsize=8)
        a_psi.set(xlabel="t (s)", ylabel="ψ (deg)", title="heading")
        rn, re_ = (float(np.sqrt(np.nanmean(d**2))) for d in (pred_n - lg.eta[:, 0], pred_e - lg.eta[:, 1]))
        a_res.set(xlabel="t (s)", ylabel="fitted − logged (m)", title=f"position residual (RMS north {rn:.2f} m, east {re_:.2f} m)")
        a_res.legend(loc="best", fontsize=8)
    for j, (lg, t, eta_fit, eta_nom) in enumerate(validation):
        a_tr, a_psi, a_err = axes[len(logs) + j]
        a_tr.plot(lg.eta[:, 1], lg.eta[:, 0], ".", ms=1.5, color="0.6", label="logged (held out)")
        a_tr.plot(eta_fit[:, 1], eta_fit[:, 0], "-", color="C0", label="fitted ship")
        a_tr.plot(eta_nom[:, 1], eta_nom[:, 0], "--", color="C3", label="nominal ship")
        a_psi.plot(lg.t, np.degrees(np.unwrap(np.nan_to_num(lg.eta[:, 2]))), ".", ms=1.5, color="0.6")
        a_psi.plot(t, np.degrees(eta_fit[:, 2]), "-", color="C0")
        a_psi.plot(t, np.degrees(eta_nom[:, 2]), "--", color="C3")
        err_f = np.hypot(eta_fit[:, 0] - lg.eta[:, 0], eta_fit[:, 1] - lg.eta[:, 1])
        err_n = np.hypot(eta_nom[:, 0] - lg.eta[:, 0], eta_nom[:, 1] - lg.eta[:, 1])
        a_err.plot(t, err_f, color="C0", label="fitted ship")
        a_err.plot(t, err_n, "--", color="C3", label="nominal ship")
        a_tr.set(xlabel="east (m)", ylabel="north (m)", title=f"validation: {lg.name} (one shot from its first state)")
        a_tr.set_aspect("equal", adjustable="datalim")
        a_tr.legend(loc="best", fontsize=8)
        a_psi.set(xlabel="t (s)", ylabel="ψ (deg)", title="heading")
        a_err.set(xlabel="t (s)", ylabel="position error (m)", title="predicted − logged")
        a_err.legend(loc="best", fontsize=8)
    a_par, a_corr, a_txt = axes[-1]
    names = list(result.names)
    y = np.arange(len(names))
    for k, n in enumerate(names):
        nom, est = result.nominal[n], result.estimate[n]
        lo, hi = result.ci95[n]
        if nom != 0 and result.identified is not None and n not in ("current_north", "current_east"):
            val, lo, hi, unit = est / nom, lo / nom, hi / nom, "× nominal"
        else:
            val, unit = est, "m/s"
        color = "C0" if result.identified[n] else "0.6"
        a_par.errorbar([val], [k], xerr=[[val - lo], [hi - val]], fmt="o", color=color, capsize=3)
        a_par.annotate(f"{val:.3f} {unit}", (val, k), textcoords="offset points", xytext=(6, 4), fontsize=8)
    a_par.axvline(1.0, color="0.8", lw=0.8)
    a_par.set_yticks(y, names)
    a_par.invert_yaxis()
    a_par.set(xlabel="estimate (95 % interval)", title="parameters (grey: not identified)")
    im = a_corr.imshow(result.correlation, vmin=-1, vmax=1, cmap="RdBu_r")
    a_corr.set_xticks(y, names, rotation=60, ha="right", fontsize=8)
    a_corr.set_yticks(y, names, fontsize=8)
    a_corr.set_title(f"correlation (condition {result.condition_number:.1e})")
    fig.colorbar(im, ax=a_corr, fraction=0.046)
    a_txt.axis("off")
    lines = [f"{result.n_measurements} measured values, {result.n_segments} segments, {result.iterations} LM iterations"
             + (" (converged)" if result.converged else " (NOT converged)"),
             f"fit {result.runtime_s:.1f} s (compile {result.compile_s:.1f} s)",
             "noise σ̂: " + ", ".join(f"{k} {v * (180 / math.pi if k in ('heading', 'r') else 1):.3g}"
                                     for k, v in result.sigma.items())]
    lines += [f"{n}: {result.advice[n]}" for n in names if n in result.advice]
    a_txt.text(0.0, 1.0, "\n".join(lines), va="top", fontsize=8, wrap=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
