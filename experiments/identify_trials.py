"""Identification study: random hidden ships, sea trials with sensor noise, the fit, and how well it
recovers the truth — the table and figures of the identification issue.

Each trial draws a hidden true ship whose fitted parameters differ from the seed's by a factor
uniform in [0.7, 1.3], records the trials (30 minutes each, 1 Hz, noise 0.5 m position, 0.2°
heading, 0.05 m/s speed log, 0.02 °/s gyro, 0.5° azimuth and 2 % thrust feedback; set-points
exact), fits the parameters (:func:`berthjax.identify.identify`, set-points through the actuator
model) and records: the error of each estimate, whether its 95 % interval covers the truth, the
fit's wall time, and — for the fitted against the true ship — the turning radius at 4 m/s, the
crash-stop head reach and time, and the 100 m DP sway step (95 % rise time, and the largest
difference between the two sway responses over the 30 minutes as a fraction of the step).

    python experiments/identify_trials.py --trials 50 --out experiments/out/identify_trials.json
    python experiments/identify_trials.py --trials 20 --set extended --out experiments/out/identify_trials_extended.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

SETS = {
    # six hull/thruster figures from three trials (the timing target)
    "default": (("A22", "A66", "D22", "D66", "Cd2d", "tunnel_half_speed"), ("turning-circle", "zig-zag", "dp-box")),
    # nine, adding surge added mass and both efficiencies, with a crash stop as fourth trial
    "extended": (("A11", "A22", "A66", "D22", "D66", "Cd2d", "tunnel_half_speed", "azimuth_efficiency", "tunnel_efficiency"),
                 ("turning-circle", "zig-zag", "dp-box", "crash-stop")),
}


def manoeuvre_metrics(ship, cmd_scale=(1.0, 1.0, 1.0)) -> dict:
    """Turning radius (4 m/s), crash-stop head reach and DP sway-step response of a ship, noise-free."""
    from berthjax import sea_trials as st
    from berthjax.manoeuvres import turning_circle

    tc = turning_circle(ship)
    truth = st.TrialTruth(ship, tuple(cmd_scale))
    cs = st.record("crash-stop", truth, ship, duration=900.0, noise=st.SensorNoise.none())
    k0 = int(60.0 / 1.0)
    stopped = np.nonzero(cs.nu[k0:, 0] < 0.05)[0]
    k1 = k0 + (int(stopped[0]) if stopped.size else len(cs.t) - 1 - k0)
    reach = float(np.hypot(cs.eta[k1, 0] - cs.eta[k0, 0], cs.eta[k1, 1] - cs.eta[k0, 1]))
    sw = st.record("sway-step", truth, ship, duration=1800.0, noise=st.SensorNoise.none())
    half = sw.t < 900.0
    y = sw.eta[half, 1]
    rise = float(sw.t[half][np.nonzero(y >= 95.0)[0][0]]) if (y >= 95.0).any() else None
    return {"turning_radius_m": tc["turning_radius_m"], "crash_stop_reach_m": reach,
            "crash_stop_time_s": float(cs.t[k1] - cs.t[k0]), "sway_rise_95_s": rise}, sw.eta[:, 1]


def one_trial(i: int, names, trials, seed: int, metrics: bool) -> dict:
    import jax.numpy as jnp

    from berthjax import identify as idf
    from berthjax import sea_trials as st
    from berthjax import ship_parameters as sp
    from berthjax.simulate import Ship

    rng = np.random.default_rng(seed * 100003 + i)
    factors = rng.uniform(0.7, 1.3, len(names))
    theta = np.log(factors)
    nominal = Ship.default()
    ship, cs, cur = sp.apply(jnp.asarray(theta, jnp.float32), names, nominal)
    truth = st.TrialTruth(ship, tuple(float(c) for c in cs), tuple(float(c) for c in cur))
    logs = [st.record(tr, truth, nominal, duration=1800.0, seed=int(rng.integers(2**31))) for tr in trials]
    t0 = time.perf_counter()
    res = idf.identify(logs, names, nominal)
    wall = time.perf_counter() - t0
    out = {"trial": i, "wall_s": wall, "compile_s": res.compile_s, "iterations": res.iterations, "converged": res.converged,
           "parameters": {}}
    for n, f in zip(names, factors):
        est = res.estimate[n] / res.nominal[n]
        lo, hi = (c / res.nominal[n] for c in res.ci95[n])
        out["parameters"][n] = {"true_factor": float(f), "estimated_factor": float(est), "relative_error": float(est / f - 1.0),
                                "relative_se": res.se_rel[n], "covered": bool(lo <= f <= hi), "identified": res.identified[n]}
    if metrics:
        fitted_cs = tuple(float(c) for c in sp.apply(jnp.asarray(res.theta, jnp.float32), names, nominal)[1])
        (mt, yt), (mf, yf) = manoeuvre_metrics(ship, truth.cmd_scale), manoeuvre_metrics(res.ship, fitted_cs)
        out["manoeuvres"] = {k: {"true": mt[k], "fitted": mf[k],
                                 "relative_difference": (mf[k] / mt[k] - 1.0) if mt[k] and mf[k] is not None else None} for k in mt}
        # the whole DP step response: the largest difference between the two sway curves, over the step
        d = float(np.max(np.abs(yf - yt)))
        out["manoeuvres"]["sway_response_max_difference"] = {"true": 0.0, "fitted": d, "relative_difference": d / 100.0}
    return out


def summarise(rows: list[dict], names) -> dict:
    table = {}
    for n in names:
        err = np.array([abs(r["parameters"][n]["relative_error"]) for r in rows])
        cov = np.array([r["parameters"][n]["covered"] for r in rows])
        se = np.array([r["parameters"][n]["relative_se"] for r in rows])
        table[n] = {"median_abs_error": float(np.median(err)), "max_abs_error": float(err.max()),
                    "within_5pct": float(np.mean(err <= 0.05)), "coverage_95": float(cov.mean()),
                    "median_relative_se": float(np.median(se))}
    man = {}
    if rows and "manoeuvres" in rows[0]:
        for k in rows[0]["manoeuvres"]:
            d = np.array([abs(r["manoeuvres"][k]["relative_difference"]) for r in rows if r["manoeuvres"][k]["relative_difference"] is not None])
            man[k] = {"median_abs_difference": float(np.median(d)), "max_abs_difference": float(d.max()), "within_3pct": float(np.mean(d <= 0.03))}
    walls = [r["wall_s"] for r in rows]
    return {"parameters": table, "manoeuvres": man, "median_wall_s": float(np.median(walls)), "max_wall_s": float(max(walls)),
            "median_compile_s": float(np.median([r["compile_s"] for r in rows])), "all_converged": all(r["converged"] for r in rows)}


def plot(rows, names, path):
    from berthjax.plotting import _plt

    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    for k, n in enumerate(names):
        e = np.array([r["parameters"][n]["relative_error"] for r in rows]) * 100
        s = np.array([r["parameters"][n]["relative_se"] for r in rows]) * 100
        a.plot(np.full(len(e), k) + np.linspace(-0.25, 0.25, len(e)), e, ".", ms=4)
        b.plot(np.full(len(e), k) + np.linspace(-0.25, 0.25, len(e)), e / np.maximum(s, 1e-12), ".", ms=4)
    a.axhspan(-5, 5, color="0.92", zorder=0)
    a.set_xticks(range(len(names)), names, rotation=30, ha="right")
    a.set(ylabel="estimate / truth − 1 (%)", title=f"{len(rows)} hidden ships (±30 %): estimation error (band: ±5 %)")
    b.axhspan(-1.96, 1.96, color="0.92", zorder=0)
    b.set_xticks(range(len(names)), names, rotation=30, ha="right")
    b.set(ylabel="error / standard error", title="normalised error (band: the 95 % interval)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--set", choices=sorted(SETS), default="default")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--metrics-every", type=int, default=1, help="compare manoeuvres on every k-th trial (0: never)")
    ap.add_argument("--out", default="experiments/out/identify_trials.json")
    args = ap.parse_args()
    from berthjax.compilation_cache import enable_compilation_cache

    enable_compilation_cache()
    names, trials = SETS[args.set]
    rows = []
    t0 = time.perf_counter()
    for i in range(args.trials):
        rows.append(one_trial(i, names, trials, args.seed, args.metrics_every > 0 and i % args.metrics_every == 0))
        r = rows[-1]
        worst = max(abs(p["relative_error"]) for p in r["parameters"].values())
        print(f"trial {i + 1}/{args.trials}: fit {r['wall_s']:.1f} s, {r['iterations']} it, worst |error| {100 * worst:.2f} %, "
              f"covered {sum(p['covered'] for p in r['parameters'].values())}/{len(names)}  ({time.perf_counter() - t0:.0f} s)", flush=True)
    summary = summarise(rows, names)
    import jax

    out = {"set": args.set, "parameters": list(names), "trials": list(trials), "n": args.trials, "seed": args.seed,
           "machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__} ({jax.default_backend()})",
           "summary": summary, "rows": rows}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    plot(rows, names, os.path.splitext(args.out)[0] + ".png")
    print(f"{'parameter':20s} {'median |err|':>12s} {'max |err|':>10s} {'≤5 %':>6s} {'95% cover':>9s} {'median se':>9s}")
    for n, s in summary["parameters"].items():
        print(f"{n:20s} {100 * s['median_abs_error']:11.2f}% {100 * s['max_abs_error']:9.2f}% {100 * s['within_5pct']:5.0f}% "
              f"{100 * s['coverage_95']:8.0f}% {100 * s['median_relative_se']:8.2f}%")
    for k, s in summary["manoeuvres"].items():
        print(f"{k:20s} fitted vs true: median {100 * s['median_abs_difference']:.3f} %, max {100 * s['max_abs_difference']:.3f} %, "
              f"within 3 %: {100 * s['within_3pct']:.0f} %")
    print(f"fit wall time: median {summary['median_wall_s']:.1f} s, max {summary['max_wall_s']:.1f} s "
          f"(compile {summary['median_compile_s']:.1f} s median); wrote {args.out}")


if __name__ == "__main__":
    main()
