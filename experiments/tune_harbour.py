"""The harbour-avoidance tuners side by side at equal wall time (issue 21, items 2–3): Adam on the
smoothed (zeroth-order) estimate, random search and CMA-ES, tuning the gradient MPC's cost
(:mod:`berthjax.tuning.harbour`) through whole missions on the same training fields of a shipped
port, the same loss, several seeds; each method's best set then flown on held-out fields of the
same port and of the mirrored port (evaluation only).

    python experiments/tune_harbour.py [--seeds 0 1 2 3 4] [--scenario demo] [--weather weather] [--batch 8]
        [--budget 200] [--heldout 16] [--methods smoothed random cma] [--out docs/tune_harbour/report.json]
        [--fig docs/tune_harbour/compare.png]

Per seed the batch shape is compiled once before the clock starts (the default cost flown on the
training fields: the start's loss), so every method is timed warm on the same compiled program;
each stops at the first batch that ends past ``--budget`` s.  Adam's iterates are its candidates (a
perturbed point is never picked); the searches' every candidate is.  Plain AD is not in the
comparison: the loop (a host loop between 30 s segments, with the MPC's own optimisation and its
engage / pause / resume / stop decisions) has no derivative in these parameters.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax
import numpy as np

from berthjax.field_missions import field_set
from berthjax.tuning.harbour import HarbourTuneConfig, candidate_losses, default_z, evaluate, tune_harbour

HELD_OUT_SEED = 10_000
COLORS = {"smoothed": "C0", "random": "C1", "cma": "C2"}
LABELS = {"smoothed": "Adam, smoothed estimate", "random": "random search", "cma": "CMA-ES"}


def _summary(ev: dict) -> dict:
    return {"loss": float(ev["loss"].mean()), "berthed": int(ev["berthed"].sum()), "passable": int(ev["passable"].sum()),
            "fields": int(len(ev["loss"])), "collisions": int((ev["clearance_m"] <= 0).sum()),
            "clearance_min_m": float(ev["clearance_m"].min()), "clearance_p1_m": float(np.percentile(ev["clearance_m"], 1)),
            "missed": int((ev["passable"] & ~ev["berthed"]).sum()), "detour_median_m": float(np.median(ev["detour_m"])),
            "time_median_s": float(np.median(ev["t_end_s"][ev["berthed"]])) if ev["berthed"].any() else None,
            "per_field": {k: np.asarray(ev[k]).tolist() for k in ("status", "clearance_m", "detour_m", "t_end_s", "loss")},
            "statuses": {s: int((ev["status"] == s).sum()) for s in sorted(set(ev["status"].tolist()))}, "wall_s": ev["wall_s"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--scenario", default="demo")
    ap.add_argument("--weather", default="weather")
    ap.add_argument("--batch", type=int, default=8, help="training fields")
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--budget", type=float, default=200.0, help="seconds per method and seed (warm)")
    ap.add_argument("--max-batches", type=int, default=100)
    ap.add_argument("--heldout", type=int, default=16, help="held-out fields on the port and on the mirrored port")
    ap.add_argument("--methods", nargs="+", default=["smoothed", "random", "cma"])
    ap.add_argument("--out", default=os.path.join("docs", "tune_harbour", "report.json"))
    ap.add_argument("--fig", default=os.path.join("docs", "tune_harbour", "compare.png"))
    ap.add_argument("--figure-only", action="store_true", help="redraw --fig from the --out report, flying nothing")
    a = ap.parse_args(argv)
    if a.figure_only:
        with open(a.out) as f:
            figure(json.load(f), a.fig)
        return 0
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    report = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}", "argv": sys.argv[1:],
              "scenario": a.scenario, "weather": a.weather, "batch": a.batch, "pairs": a.pairs, "budget_s": a.budget, "seeds": {}}
    t_all = time.perf_counter()
    for seed in a.seeds:
        fs = field_set(a.scenario, a.batch, seed, weather=a.weather)
        held = field_set(a.scenario, a.heldout, HELD_OUT_SEED + seed, weather=a.weather) if a.heldout else None
        mirr = field_set(a.scenario, a.heldout, HELD_OUT_SEED + seed, mirror=True, weather=a.weather) if a.heldout else None
        z0 = default_z(float(fs.prep.ship.vessel.L))
        t0 = time.perf_counter()
        L0, _ = candidate_losses(fs, np.repeat(z0[None], 1 + 2 * a.pairs, 0), list(range(a.batch)))  # compiles the batch shape
        rec = {"start_loss": float(L0[0].mean()), "compile_and_start_s": time.perf_counter() - t0,
               "passable": int(fs.passable.sum()), "methods": {}}
        print(f"seed {seed}: start loss {rec['start_loss']:.3f} ({rec['compile_and_start_s']:.0f} s, compile included)", flush=True)
        picks = {"default": None}
        for meth in a.methods:
            cfg = HarbourTuneConfig(method=meth, batches=a.max_batches, budget_s=a.budget, fields=tuple(range(a.batch)), pairs=a.pairs,
                                    seed=seed)
            best, hist = tune_harbour(fs, cfg, progress=lambda k, l, r: print(
                f"  {meth:8s} batch {k:2d}  loss {l:.3f}  best {r['best_loss']:.3f}  {r['wall_s']:.0f} s", flush=True))
            picks[meth] = best
            rec["methods"][meth] = {"best": {k: float(v) for k, v in best.items()}, "best_training_loss": min(r["best_loss"] for r in hist),
                                    "batches": len(hist), "wall_s": hist[-1]["wall_s"],
                                    "nonfinite": int(sum(r.get("nonfinite", 0) for r in hist)),
                                    "trace": [{"wall_s": r["wall_s"], "best_loss": r["best_loss"], "losses": r["losses"]} for r in hist]}
        if a.heldout:
            for name, ov in picks.items():
                out = {}
                for tag, s in (("heldout", held), ("mirrored", mirr)):
                    out[tag] = _summary(evaluate(s, ov))
                (rec["methods"].setdefault(name, {}) if name != "default" else rec.setdefault("default", {})).update(out)
                print(f"  {name:8s} held out {out['heldout']['loss']:.3f} ({out['heldout']['collisions']} coll, "
                      f"{out['heldout']['missed']} missed)  mirrored {out['mirrored']['loss']:.3f} ({out['mirrored']['collisions']} coll, "
                      f"{out['mirrored']['missed']} missed)", flush=True)
        report["seeds"][str(seed)] = rec
        report["wall_s"] = time.perf_counter() - t_all
        with open(a.out, "w") as f:
            json.dump(report, f, indent=1)
        if a.fig:
            figure(report, a.fig)
    return 0


def figure(report: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = sorted(report["seeds"], key=int)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1, 1.25]})
    styles = ["-", "--", ":", "-.", (0, (5, 1))]
    for j, s in enumerate(seeds):
        r = report["seeds"][s]
        for meth, m in r["methods"].items():
            if "trace" not in m:
                continue
            t = [0.0] + [p["wall_s"] for p in m["trace"]]
            b = [r["start_loss"] if meth == "smoothed" else m["trace"][0]["best_loss"]] + [p["best_loss"] for p in m["trace"]]
            ax.step(t, b, where="post", color=COLORS.get(meth, "k"), ls=styles[j % len(styles)], alpha=0.8,
                    label=f"{LABELS.get(meth, meth)}, seed {s}")
    ax.set_xlabel("wall time (s, warm; one batch = 40 missions)")
    ax.set_ylabel("best training loss (mean over the training fields)")
    ax.set_ylim(1.0, None)
    ax.set_title(f"{report['scenario']} port ({report['weather']}): {report['batch']} training fields per seed", fontsize=10)
    ax.legend(fontsize=6, ncol=3, loc="upper right")
    names = ["default"] + [m for m in ("smoothed", "random", "cma") if any(m in report["seeds"][s]["methods"] for s in seeds)]
    w = 0.8 / len(names)
    for j, name in enumerate(names):
        for tag, hatch in (("heldout", None), ("mirrored", "//")):
            vals = []
            for s in seeds:
                r = report["seeds"][s]
                src = r.get("default", {}) if name == "default" else r["methods"].get(name, {})
                vals.append(src.get(tag, {}).get("loss", np.nan))
            x = np.arange(len(seeds)) - 0.4 + j * w + (0.0 if tag == "heldout" else w / 2)
            bx.bar(x, vals, w / 2, align="edge", color=COLORS.get(name, "0.6"), hatch=hatch, alpha=0.85,
                   label=LABELS.get(name, "default cost") + ("" if tag == "heldout" else ", mirrored port"))
    bx.set_xticks(np.arange(len(seeds)))
    bx.set_xticklabels([f"seed {s}" for s in seeds])
    bx.set_ylabel("held-out loss (mean over 16 fields)")
    bx.set_ylim(1.0, None)
    bx.set_title("each pick on held-out fields: the port (plain), the mirrored port (hatched)", fontsize=10)
    handles, labels = bx.get_legend_handles_labels()
    seen = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    bx.legend(seen.values(), seen.keys(), fontsize=7, loc="upper left", ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
