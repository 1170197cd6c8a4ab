"""VPM tuning over random obstacle fields, with TA: Adam vs grid search vs random search.

Side by side in one run: Table 8.2's parameters, Adam through the missions (berthjax.tuning.vpm: the mission as it flies) on a
fixed training set of fields, and the thesis's method (a grid over A_o, A_r, A_w0) and random
search on the same loss and fields for the same wall time.  Then every candidate on held-out
fields (other PRNG keys) and the tuned parameters on the four thesis scenarios
(``berthjax run vpm-… --gains``), with TA.

    python experiments/tune_vpm.py [--steps 12] [--batch 16] [--heldout 1000] [--report-only]
writes experiments/out/tune_vpm.json, scenarios/gains/vpm_tuned.toml, docs/tune_vpm.png (``--report-only``
reuses the JSON's searches and held-out numbers and redoes the scenarios, gains file and figure).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from berthjax.mission import MissionGains  # noqa: E402
from berthjax.plotting import _plt  # noqa: E402
from berthjax.scenario_file import gains_to_toml  # noqa: E402
from berthjax.scenarios import run_scenario  # noqa: E402
from berthjax.simulate import Ship  # noqa: E402
from berthjax.vpm import VPMParams  # noqa: E402
from berthjax.tuning.vpm import (BOUNDS, VPMTuneConfig, default_base, evaluate_fields, grid_search, random_search,  # noqa: E402
                                 sample_fields, tune_vpm)

KINDS = ("single", "cluster", "narrow", "on path")


def _summary(ev, kinds):
    return {"fields": int(len(ev["collided"])), "collisions": int(ev["collided"].sum()),
            "success_rate": float(1.0 - ev["collided"].mean()),
            "collisions_per_kind": {KINDS[k]: int(ev["collided"][kinds == k].sum()) for k in range(4)},
            "arrived": int(ev["arrived"].sum()), "loss_mean": float(ev["loss"].mean()),
            "max_dev_m": {q: float(np.percentile(ev["max_dev_m"], p)) for q, p in (("p50", 50), ("p95", 95), ("max", 100))},
            "min_clearance_m_p05": float(np.percentile(ev["min_clearance_m"], 5))}


def _search(args, ship) -> dict:
    """Adam, grid and random search at equal wall time on the training fields, every candidate on
    the held-out fields."""
    cfg = VPMTuneConfig(steps=args.steps, batch=args.batch, seed=args.seed)
    t0 = time.perf_counter()
    tuned, hist = tune_vpm(cfg, ship, progress=lambda k, l, r: print(f"adam {k}: loss {l:.3f} {r['params']} {r['wall_s']:.0f} s",
                                                                        flush=True))
    budget = time.perf_counter() - t0
    train, _ = sample_fields(jax.random.PRNGKey(args.seed), args.batch)
    grid_best, grid_trace = grid_search(train, budget, ship=ship)
    print("grid:", grid_best, grid_trace[-1], flush=True)
    rand_best, rand_trace = random_search(train, budget, seed=args.seed, ship=ship)
    print("random:", rand_best, rand_trace[-1], flush=True)
    start = default_base(ship, cfg.pass_margin)  # where all three searches start / are based: the mission's own VPM
    cands = {"thesis (Table 8.2)": VPMParams.thesis(), "adam": tuned,
             "grid": start.replace(**{k: jnp.float32(v) for k, v in grid_best.items()}),
             "random": start.replace(**{k: jnp.float32(v) for k, v in rand_best.items()})}
    held, kinds = sample_fields(jax.random.PRNGKey(10_000 + args.seed), args.heldout)
    kinds = np.asarray(kinds)
    heldout, done = {}, {}
    for name, v in cands.items():
        key = tuple(float(x) for x in jax.tree_util.tree_leaves(v))
        t = time.perf_counter()
        if key not in done:  # Adam's best may be its starting point
            done[key] = evaluate_fields(v, held, ship)
        heldout[name] = {**_summary(done[key], kinds), "seconds": time.perf_counter() - t,
                         "params": {k: float(getattr(v, k)) for k in (*BOUNDS, "pass_margin")}}
        print(name, json.dumps(heldout[name]), flush=True)
    train_loss = {"adam": min(h["loss"] for h in hist), "grid": grid_trace[-1]["best_loss"], "random": rand_trace[-1]["best_loss"]}
    return {"machine": os.uname().machine, "cores": os.cpu_count(), "budget_s": budget, "adam_history": hist,
            "grid_trace": grid_trace, "random_trace": rand_trace, "grid_best": grid_best, "random_best": rand_best,
            "heldout": heldout, "best_training_loss": train_loss,
            "shipped": min(train_loss, key=train_loss.get),  # chosen on the training loss, never on the held-out fields
            "config": vars(args)}


def _report(args, ship, out: dict) -> None:
    """The four thesis scenarios with TA for every candidate, the shipped gains file and the figure."""
    base = VPMParams.thesis()
    cands = {n: base.replace(**{k: jnp.float32(v) for k, v in h["params"].items()}) for n, h in out["heldout"].items()}
    scen, tracks = {}, {}
    for name in ("vpm-single", "vpm-cluster", "vpm-narrow", "vpm-planned"):
        for label, v in cands.items():
            r = run_scenario(name, ideal=False, vpm=v)
            scen[f"{name} {label}"] = {k: r[k] for k in ("status", "collided", "min_clearance_m", "cross_track_max_m", "cross_track_rms_m")}
            if name == "vpm-single":
                tracks[label] = r["trajectory"]["eta"][::50, :2]
            print(name, label, scen[f"{name} {label}"], flush=True)
    out["scenarios_with_ta"] = scen
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    pick, heldout = out["shipped"], out["heldout"]
    g = MissionGains.default(ship).replace(vpm=cands[pick])
    with open(args.gains, "w") as f:
        f.write(gains_to_toml(g, f"python experiments/tune_vpm.py --steps {args.steps} --batch {args.batch}: the {pick} search's VPM "
                                 f"parameters (lowest training loss of Adam / grid / random at equal wall time)\n"
                                 f"held-out {args.heldout} fields with TA: {heldout[pick]['collisions']} collisions "
                                 f"(Table 8.2: {heldout['thesis (Table 8.2)']['collisions']}), max deviation p50 "
                                 f"{heldout[pick]['max_dev_m']['p50']:.0f} m; vpm-single max deviation "
                                 f"{scen['vpm-single ' + pick]['cross_track_max_m']:.0f} m"))
    hist, grid_trace, rand_trace = out["adam_history"], out["grid_trace"], out["random_trace"]
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(17, 5), gridspec_kw={"width_ratios": [1.1, 1.1, 0.8]})
    ax[0].plot([h["wall_s"] for h in hist], np.minimum.accumulate([h["loss"] for h in hist]), "o-", label="Adam (gradient)")
    ax[0].plot([t["wall_s"] for t in grid_trace], [t["best_loss"] for t in grid_trace], "s-", label="grid (the thesis's method)")
    ax[0].plot([t["wall_s"] for t in rand_trace], [t["best_loss"] for t in rand_trace], "^-", label="random search")
    ax[0].set(xlabel="wall time (s, 2 CPU cores; Adam's first point includes compiling)", ylabel="best training loss",
              title=f"{args.batch} training fields, TA", yscale="log")
    ax[0].legend()
    names = list(heldout)
    w = 0.8 / len(names)
    for i, n in enumerate(names):
        ax[1].bar(np.arange(4) + i * w, [heldout[n]["collisions_per_kind"][k] for k in KINDS], w,
                  label=f"{n}: {100 * heldout[n]['success_rate']:.1f} %")
    ax[1].set_xticks(np.arange(4) + 0.4 - w / 2, KINDS)
    ax[1].set(ylabel=f"collisions of {args.heldout // 4} fields", title=f"held-out fields ({args.heldout}), TA: collisions by kind")
    ax[1].legend(fontsize=8, title="success rate")
    for label in dict.fromkeys(("thesis (Table 8.2)", "adam", pick)):
        tr = tracks[label]
        ax[2].plot(tr[:, 1], tr[:, 0], label=f"{label}: {scen['vpm-single ' + label]['cross_track_max_m']:.0f} m")
    th = np.linspace(0, 2 * np.pi, 100)
    ax[2].fill(150 * np.sin(th), 5000 + 150 * np.cos(th), color="k", alpha=0.5)
    ax[2].axvline(0, color="0.6", ls="--", lw=0.8)
    ax[2].set(xlabel="east (m)", ylabel="north (m)", title="vpm-single with TA: max deviation", xlim=(-600, 1200), ylim=(2500, 9500))
    ax[2].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(args.fig, dpi=110)
    print("wrote", args.out, args.gains, args.fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--batch", type=int, default=16, help="training fields")
    ap.add_argument("--heldout", type=int, default=1000, help="held-out fields per candidate")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="experiments/out/tune_vpm.json")
    ap.add_argument("--gains", default="scenarios/gains/vpm_tuned.toml")
    ap.add_argument("--fig", default="docs/tune_vpm.png")
    ap.add_argument("--report-only", action="store_true", help="reuse OUT's searches and held-out numbers; redo scenarios and figure")
    args = ap.parse_args()
    ship = Ship.default()
    if args.report_only:
        with open(args.out) as f:
            out = json.load(f)
    else:
        out = _search(args, ship)
    _report(args, ship, out)


if __name__ == "__main__":
    main()
