"""Do the gradient estimators see the VPM's switches?  One-at-a-time loss scans around the shipped set.

At the VPM parameters the mission flies by default (Table 8.2, ``berthjax.tuning.vpm.default_base``,
the point ``berthjax tune vpm`` starts from), on the tuner's own training fields (``--batch`` fields
of ``sample_fields(PRNGKey(--seed))``, 2,400 s missions with TA), each of the four logits is scanned
in steps of ``--step`` (default 0.1: Adam's learning rate, the distance its first step moves each
logit).  Against the loss's central finite-difference slope at that step size,
(L(z + h) − L(z − h)) / 2h, it sets

* the exact AD gradient (``--estimator ad``),
* the antithetic randomised-smoothing estimate (``smoothed``, σ = h, ``--pairs`` per field), and
* the α-order blend (``blend``, σ = h), and
* the exact gradient of the loss through the loop with its switches relaxed
  (``relaxed``, :mod:`berthjax.relaxation`) at the temperatures ``--temperatures`` (deterministic),

each of the stochastic ones over ``--repeats`` independent perturbation keys (mean ± sd), and
reports per parameter whether the sign agrees and the ratio of slopes.  Writes a JSON record and a
figure: each scan with the tangent lines the slopes imply.

    python experiments/estimator_scan.py --out experiments/out/estimator_scan.json --fig docs/estimator_scan.png
    python experiments/estimator_scan.py --relaxed-only --out experiments/out/estimator_scan.json --fig docs/estimator_scan.png

(``--relaxed-only`` adds the relaxed estimator to an existing record: the same fields and point.)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from berthjax.simulate import Ship
from berthjax.tuning.estimators import EstimatorConfig, estimate
from berthjax.tuning.vpm import DURATION_S, default_base, field_loss, field_mission, sample_fields, theta_from, vpm_loss

NAMES = ("z_Ao", "z_Ar", "z_Aw", "z_T")
LABELS = {"z_Ao": "A_o (obstacle)", "z_Ar": "A_r (rotor)", "z_Aw": "A_w0 (waypoint)", "z_T": "T (horizon)"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--points", type=int, default=6, help="scan points each side of the shipped set")
    ap.add_argument("--pairs", type=int, default=8, help="antithetic pairs per field, smoothed")
    ap.add_argument("--blend-pairs", type=int, default=2, help="antithetic pairs per field, blend")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=DURATION_S)
    ap.add_argument("--out", default="experiments/out/estimator_scan.json")
    ap.add_argument("--fig", default=None)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[1.0, 0.3, 0.1], help="relaxed: τ values")
    ap.add_argument("--report-only", action="store_true", help="redo the table and figure from OUT")
    ap.add_argument("--relaxed-only", action="store_true", help="add the relaxed estimator to the record in OUT")
    a = ap.parse_args(argv)
    if a.report_only or a.relaxed_only:
        with open(a.out) as fh:
            rec = json.load(fh)
        if a.relaxed_only:
            f = rec["fields"]
            rec["relaxed"] = _relaxed(f["seed"], f["batch"], f["duration_s"], a.temperatures)
            with open(a.out, "w") as fh:
                json.dump(rec, fh, indent=1)
        _report(rec, a.fig)
        return 0

    ship = Ship.default()
    base = default_base(ship)
    fm = field_mission(ship, a.duration)
    n = int(round(a.duration / 0.1))
    fields, _ = sample_fields(jax.random.PRNGKey(a.seed), a.batch)
    th0 = theta_from(base)
    h = a.step
    t_start = time.perf_counter()

    loss = jax.jit(lambda th: vpm_loss(th, base, fm, fields, n)[0])
    scans = {}
    l0 = float(loss(th0))
    offsets = h * np.arange(-a.points, a.points + 1)
    for name in NAMES:
        vals = []
        for d in offsets:
            vals.append(l0 if d == 0 else float(loss(th0.replace(**{name: getattr(th0, name) + jnp.float32(d)}))))
        scans[name] = vals
        print(f"scan {name}: {np.round(vals, 3).tolist()}  ({time.perf_counter() - t_start:.0f} s)", file=sys.stderr, flush=True)
    mid = a.points
    fd = {k: (v[mid + 1] - v[mid - 1]) / (2 * h) for k, v in scans.items()}
    fd3 = {k: (v[mid + 3] - v[mid - 3]) / (6 * h) if a.points >= 3 else None for k, v in scans.items()}
    w3 = slice(max(mid - 3, 0), mid + 4)  # least-squares slope over ±3 steps: the trend at the step's scale
    ls3 = {k: float(np.polyfit(offsets[w3], np.asarray(v)[w3], 1)[0]) for k, v in scans.items()}

    per = partial(field_loss, base=base, fm=fm, n_steps=n)
    out_est = {}
    for kind, pairs, reps in (("ad", 1, 1), ("smoothed", a.pairs, a.repeats), ("blend", a.blend_pairs, a.repeats)):
        cfg = EstimatorConfig(kind, sigma=h, sigma_final=h, pairs=pairs)
        bl = (lambda t, f: vpm_loss(t, base, fm, f, n)) if kind == "ad" else None
        f = jax.jit(lambda th, key: estimate(cfg, per, th, fields, key, jnp.float32(h), batch_loss=bl))
        runs = []
        for r in range(reps):
            t0 = time.perf_counter()
            e = f(th0, jax.random.PRNGKey(1000 + r))
            g = {k: float(getattr(e.grad, k)) for k in NAMES}
            runs.append({"grad": g, "alpha": float(e.alpha), "nonfinite": int(e.nonfinite), "std_zero": float(e.std_zero),
                         "std_first": float(e.std_first), "wall_s": time.perf_counter() - t0})
            print(f"{kind} #{r}: {g} α {float(e.alpha):.2f} ({runs[-1]['wall_s']:.1f} s)", file=sys.stderr, flush=True)
        out_est[kind] = {"pairs": pairs, "sigma": h, "runs": runs,
                         "mean": {k: float(np.mean([x["grad"][k] for x in runs])) for k in NAMES},
                         "sd": {k: float(np.std([x["grad"][k] for x in runs], ddof=1)) if reps > 1 else 0.0 for k in NAMES},
                         "sign_agrees": {k: int(sum(np.sign(x["grad"][k]) == np.sign(fd[k]) for x in runs)) for k in NAMES},
                         "wall_s_warm_median": float(np.median([x["wall_s"] for x in runs[1:]] or [runs[0]["wall_s"]]))}

    rec_relaxed = _relaxed(a.seed, a.batch, a.duration, a.temperatures)
    rec = {"machine": f"{platform.machine()} {os.cpu_count()} cores, jax {jax.__version__} {jax.default_backend()}",
           "point": {k: float(getattr(base, k)) for k in ("A_o", "A_r", "A_w0", "horizon")},
           "fields": {"seed": a.seed, "batch": a.batch, "duration_s": a.duration}, "step": h, "offsets": offsets.tolist(),
           "loss_at_point": l0, "scans": scans, "fd_slope": fd, "fd_slope_3h": fd3, "ls_slope_3h": ls3, "estimators": out_est,
           "relaxed": rec_relaxed, "wall_s": time.perf_counter() - t_start}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(rec, fh, indent=1)
    _report(rec, a.fig)
    return 0


def _relaxed(seed: int, batch: int, duration: float, temperatures) -> dict:
    """The relaxed estimator at each τ: the batch-mean gradient through the relaxed loop, the relaxed
    loss, and the wall time of the (warm) call."""
    from berthjax.tuning.vpm import relaxed_field_loss

    ship = Ship.default()
    base = default_base(ship)
    fm = field_mission(ship, duration)
    n = int(round(duration / 0.1))
    fields, _ = sample_fields(jax.random.PRNGKey(seed), batch)
    th0 = theta_from(base)
    cfg = EstimatorConfig("relaxed")
    per = partial(field_loss, base=base, fm=fm, n_steps=n)
    rel = partial(relaxed_field_loss, base=base, fm=fm, n_steps=n)
    f = jax.jit(lambda th, tau: estimate(cfg, per, th, fields, None, tau, relaxed_loss=rel))
    soft = jax.jit(lambda th, tau: jnp.mean(jax.vmap(lambda fl: rel(th, fl, tau)[0])(fields)))
    out = {}
    for tau in temperatures:
        t0 = time.perf_counter()
        e = f(th0, jnp.float32(tau))
        g = {k: float(getattr(e.grad, k)) for k in NAMES}
        wall = time.perf_counter() - t0
        out[f"{tau:g}"] = {"tau": tau, "grad": g, "nonfinite": int(e.nonfinite), "hard_loss": float(e.value),
                           "relaxed_loss": float(soft(th0, jnp.float32(tau))), "wall_s": wall}
        print(f"relaxed τ {tau:g}: {g} ({wall:.1f} s)", file=sys.stderr, flush=True)
    return out


def _report(rec, fig):
    _table(rec)
    if fig:
        _figure(rec, fig)


def _table(rec):
    est = rec["estimators"]
    print(f"{'parameter':<18}{'FD (h)':>9}{'FD (3h)':>9}{'LS ±3h':>9}{'AD':>10}{'smoothed':>18}{'blend':>18}{'α':>6}")
    for k in NAMES:
        s, b = est["smoothed"], est["blend"]
        rx = "".join(f"{r['grad'][k]:>10.3f}" for r in rec.get("relaxed", {}).values())
        print(f"{LABELS[k]:<18}{rec['fd_slope'][k]:>9.3f}{rec['fd_slope_3h'][k]:>9.3f}{rec['ls_slope_3h'][k]:>9.3f}"
              f"{est['ad']['mean'][k]:>10.3f}{s['mean'][k]:>10.3f} ± {s['sd'][k]:<5.3f}{b['mean'][k]:>10.3f} ± {b['sd'][k]:<5.3f}"
              f"{np.mean([x['alpha'] for x in b['runs']]):>6.2f}{rx}")
    if rec.get("relaxed"):
        print("relaxed columns: τ = " + ", ".join(rec["relaxed"]) + "; relaxed loss at the point: "
              + ", ".join(f"{r['relaxed_loss']:.3f}" for r in rec["relaxed"].values()) + f" (hard {rec['loss_at_point']:.3f})")


def _figure(rec, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    off = np.asarray(rec["offsets"])
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), sharey=True)
    l0 = rec["loss_at_point"]
    span = np.array([off[0], off[-1]]) * 0.6
    styles = {"fd": ("k", "--", "FD at the step h"), "ls": ("k", ":", "LS slope ±3h"), "ad": ("tab:red", "-", "AD"),
              "smoothed": ("tab:blue", "-", "smoothed"), "blend": ("tab:green", "-", "blend")}
    relaxed = rec.get("relaxed", {})
    for i, tau in enumerate(relaxed):
        styles[f"relaxed {tau}"] = (("tab:purple", "tab:orange", "tab:brown", "tab:pink")[i % 4], "-.", f"relaxed τ={tau}")
    allv = np.concatenate([np.asarray(v) for v in rec["scans"].values()])
    pad = 0.25 * (allv.max() - allv.min())
    for ax, k in zip(axes, NAMES):
        ax.plot(off, rec["scans"][k], "o-", color="0.5", ms=3, label="hard loss")
        slopes = {"fd": rec["fd_slope"][k], "ls": rec["ls_slope_3h"][k], "ad": rec["estimators"]["ad"]["mean"][k],
                  "smoothed": rec["estimators"]["smoothed"]["mean"][k], "blend": rec["estimators"]["blend"]["mean"][k]}
        slopes.update({f"relaxed {tau}": r["grad"][k] for tau, r in relaxed.items()})
        for name, s in slopes.items():
            c, ls, lab = styles[name]
            ax.plot(span, l0 + s * span, color=c, ls=ls, lw=1.5, label=f"{lab}: {s:+.3g}")
        ax.set_ylim(allv.min() - pad, allv.max() + pad)  # AD's tangent may leave the frame: its slope is in the legend
        ax.set_title(LABELS[k], fontsize=10)
        ax.set_xlabel("Δ logit from the shipped set")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, loc="upper left")
    axes[0].set_ylabel("training loss (8 fields, 2,400 s, TA)")
    fig.suptitle("VPM loss one parameter at a time around the mission's default set; tangents: each estimator's slope", fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
