"""Adam with each gradient estimator vs random search, at equal wall time, over several seeds (VPM in the mission).

For each seed s: the training fields are ``sample_fields(PRNGKey(s), --batch)`` (the tuner's own),
the held-out fields ``sample_fields(PRNGKey(10000 + s), --heldout)`` (never a training key).  Each
method gets the same wall-clock budget on this machine, compilation included (what a user waits for):

* Adam with the exact AD gradient (``--estimator ad``),
* Adam with the randomised-smoothing estimate (``smoothed``),
* Adam with the α-order blend (``blend``),
* Adam with the smoothed estimate at a wide scale (``smoothed-wide``: σ = ``--wide-sigma`` logits
  annealed to 0.1, learning rate ``--wide-lr``), which sees structure beyond one step,
* Adam with the exact gradient through the relaxed loop (``relaxed``: the switches smoothed,
  :mod:`berthjax.relaxation`, τ = ``--temperature`` annealed to 0.1; the loss recorded the hard loop's),
* random search over the same bounds (``berthjax.tuning.vpm.random_search``),
* CMA-ES over the same bounded logits (``berthjax.tuning.vpm.cma_search``, pycma),

all on the same loss (the mission's, 2,400 s with TA) from the same start (the mission's default
VPM).  Adam's step counts are set per estimator so that each finishes near the budget (their step
costs differ: a forward rollout costs about a quarter of one with gradient); every method's
actual wall time is recorded.  Each method's pick (lowest training loss seen) is then scored on
the held-out fields.

    python experiments/estimator_compare.py --seeds 0 1 2 --budget 110 --out experiments/out/estimator_compare.json --fig docs/estimator_compare.png
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax.simulate import Ship
from berthjax.tuning.vpm import (BOUNDS, VPMTuneConfig, cma_search, default_base, evaluate_fields, random_search, sample_fields,
                                 tune_vpm)

METHODS = ("ad", "smoothed", "blend", "smoothed-wide", "relaxed", "random", "cma")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--heldout", type=int, default=64)
    ap.add_argument("--budget", type=float, default=110.0, help="wall seconds per method and seed, compile included")
    ap.add_argument("--steps", type=int, nargs=3, default=[8, 16, 3], metavar=("AD", "SMOOTHED", "BLEND"),
                    help="Adam steps per estimator (chosen to fill the budget)")
    ap.add_argument("--relaxed-steps", type=int, default=6, help="Adam steps with the relaxed estimator")
    ap.add_argument("--temperature", type=float, default=1.0, help="relaxed: τ at the start (annealed to 0.1)")
    ap.add_argument("--sigma", type=float, default=0.3)
    ap.add_argument("--pairs", type=int, nargs=2, default=[2, 1], metavar=("SMOOTHED", "BLEND"))
    ap.add_argument("--lr", type=float, default=0.1)
    ap.add_argument("--wide-sigma", type=float, default=1.5)
    ap.add_argument("--wide-lr", type=float, default=0.5)
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    ap.add_argument("--merge", help="a JSON of an earlier run (same seeds, budget, fields) whose runs of other methods join these")
    ap.add_argument("--out", default="experiments/out/estimator_compare.json")
    ap.add_argument("--fig", default=None)
    a = ap.parse_args(argv)
    ship = Ship.default()
    base = default_base(ship)
    steps = dict(zip(("ad", "smoothed", "blend"), a.steps))
    steps["smoothed-wide"] = steps["smoothed"]
    steps["relaxed"] = a.relaxed_steps
    pairs = {"ad": 2, "smoothed": a.pairs[0], "blend": a.pairs[1], "smoothed-wide": a.pairs[0], "relaxed": 2}
    runs = []
    if a.merge:
        with open(a.merge) as fh:
            old = json.load(fh)
        for k in ("seeds", "batch", "heldout", "budget"):
            if old["config"][k] != getattr(a, k):
                raise SystemExit(f"--merge {a.merge}: its {k} {old['config'][k]!r} is not this run's {getattr(a, k)!r}")
        runs = [r for r in old["runs"] if r["method"] not in a.methods]
        for r in runs:
            r["from"] = a.merge
    for seed in a.seeds:
        train, _ = sample_fields(jax.random.PRNGKey(seed), a.batch)
        held, _ = sample_fields(jax.random.PRNGKey(10_000 + seed), a.heldout)
        for m in a.methods:
            jax.clear_caches()  # every method compiles afresh, as a user's fresh `berthjax tune` does
            t0 = time.perf_counter()
            if m in ("random", "cma"):
                best, trace = (random_search if m == "random" else cma_search)(train, a.budget, seed=seed, ship=ship)
                vpm = base.replace(**{k: jnp.float32(v) for k, v in best.items()})
                curve = [(t["wall_s"], t["best_loss"]) for t in trace]
                n_evals = len(trace)
            else:
                wide = m == "smoothed-wide"
                sig, lr = (a.wide_sigma, a.wide_lr) if wide else (a.sigma, a.lr)
                cfg = VPMTuneConfig(steps=steps[m], batch=a.batch, seed=seed, lr=lr, estimator="smoothed" if wide else m, sigma=sig,
                                    sigma_final=min(0.1 if wide else 0.03, sig), pairs=pairs[m], temperature=a.temperature,
                                    temperature_final=min(0.1, a.temperature))
                vpm, hist = tune_vpm(cfg, ship)
                curve = [(h["wall_s"], float(np.min([x["loss"] for x in hist[: i + 1]]))) for i, h in enumerate(hist)]
                n_evals = len(hist)
            wall = time.perf_counter() - t0
            ev = evaluate_fields(vpm, held, ship)
            rec = {"seed": seed, "method": m, "wall_s": wall, "evaluations": n_evals, "curve": curve,
                   "best_training_loss": curve[-1][1], "heldout_loss": float(np.mean(ev["loss"])),
                   "heldout_collisions": int(ev["collided"].sum()), "heldout_fields": a.heldout,
                   "params": {k: float(getattr(vpm, k)) for k in BOUNDS}}
            if m not in ("random", "cma"):
                rec["nonfinite"] = int(sum(h["nonfinite"] for h in hist))
                rec["alpha"] = [h["alpha"] for h in hist]
            runs.append(rec)
            print(json.dumps({k: v for k, v in rec.items() if k not in ("curve", "alpha")}), flush=True)
    present = [m for m in METHODS if any(r["method"] == m for r in runs)]
    summary = {}
    for m in present:
        rs = [r for r in runs if r["method"] == m]
        summary[m] = {"heldout_loss_median": float(np.median([r["heldout_loss"] for r in rs])),
                      "heldout_loss_min": float(np.min([r["heldout_loss"] for r in rs])),
                      "heldout_loss_max": float(np.max([r["heldout_loss"] for r in rs])),
                      "collisions": [r["heldout_collisions"] for r in rs], "wall_s_median": float(np.median([r["wall_s"] for r in rs]))}
    wins = {m: sum(1 for s in a.seeds if min((r for r in runs if r["seed"] == s), key=lambda r: r["heldout_loss"])["method"] == m)
            for m in present}
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores, jax {jax.__version__} {jax.default_backend()}",
           "config": vars(a), "runs": runs, "summary": summary, "seeds_won_on_heldout": wins}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"{'method':<10}{'held-out loss median [min, max]':>34}{'collisions per seed':>24}{'wall s':>8}{'seeds won':>10}")
    for m in present:
        s = summary[m]
        print(f"{m:<10}{s['heldout_loss_median']:>14.3f} [{s['heldout_loss_min']:.3f}, {s['heldout_loss_max']:.3f}]"
              f"{str(s['collisions']):>24}{s['wall_s_median']:>8.0f}{wins[m]:>10}")
    if a.fig:
        _figure(out, a.fig)
    return 0


def _figure(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"ad": "tab:red", "smoothed": "tab:blue", "blend": "tab:green", "smoothed-wide": "tab:cyan", "relaxed": "tab:orange",
               "random": "tab:gray", "cma": "tab:purple"}
    labels = {"ad": "Adam, exact AD", "smoothed": "Adam, smoothed", "blend": "Adam, α-order blend",
              "smoothed-wide": "Adam, smoothed, wide σ", "relaxed": "Adam, relaxed loop",
              "random": "random search", "cma": "CMA-ES"}
    methods = [m for m in METHODS if any(r["method"] == m for r in out["runs"])]
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.6))
    for r in out["runs"]:
        c = np.asarray(r["curve"])
        ax[0].plot(c[:, 0], c[:, 1], color=colours[r["method"]], alpha=0.8, lw=1.2,
                   label=labels[r["method"]] if r["seed"] == out["config"]["seeds"][0] else None)
    ax[0].set(xlabel="wall time (s, compile included)", ylabel="best training loss so far", title="training fields, per seed",
              yscale="log")
    ax[0].legend(fontsize=8)
    seeds = out["config"]["seeds"]
    w = 0.8 / len(methods)
    for i, m in enumerate(methods):
        vals = [next(r["heldout_loss"] for r in out["runs"] if r["seed"] == s and r["method"] == m) for s in seeds]
        ax[1].bar(np.arange(len(seeds)) + i * w, vals, w, color=colours[m], label=labels[m])
    ax[1].set_xticks(np.arange(len(seeds)) + 0.4 - w / 2, [f"seed {s}" for s in seeds])
    ax[1].set(ylabel=f"held-out loss ({out['config']['heldout']} fields)", title="each method's pick on held-out fields", yscale="log")
    ax[1].legend(fontsize=8)
    fig.suptitle(f"VPM in the mission, equal wall time ({out['config']['budget']:.0f} s per method and seed), {out['machine']}", fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
