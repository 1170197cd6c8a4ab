"""Re-score the picks of a harbour-tuning comparison on larger held-out sets (issue 21, item 3).

``experiments/tune_harbour.py`` scores each method's pick on 16 held-out fields of the port and
16 of the mirrored port, where one missed passage moves a set's mean loss by 5/16 = 0.31.  This
flies the same picks (and the default cost) again on ``--heldout`` fields of each — the same draw,
so the first 16 are the report's own fields — with the report's loss, and reports per seed the mean
loss over both sets, each method's difference from the gradient tuner's pick with a paired
bootstrap 90 % interval over the fields, and which picks the interval separates:

    python experiments/tune_harbour_rescore.py docs/tune_harbour/report.json \\
        --pick smoothed=docs/tune_harbour/report_annealed.json:smoothed --drop smoothed \\
        --heldout 48 --out docs/tune_harbour/rescore48.json

``--pick NAME=REPORT:METHOD`` adds the pick of METHOD in REPORT (same seeds, same training fields)
under NAME, replacing the base report's pick of that name; ``--drop M`` leaves the base report's
method M out (before the ``--pick`` entries are added).  Nothing is tuned: the picks are fixed.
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
from berthjax.tuning.harbour import evaluate
from tune_harbour import HELD_OUT_SEED, _read_report  # this folder's script: its held-out draw and report reader


def _read(ap, path: str) -> dict:
    return _read_report(ap, "report", path)


def paired_interval(a: np.ndarray, b: np.ndarray, n_boot: int = 4000, level: float = 0.9, seed: int = 0):
    """Mean of ``a − b`` over paired fields and its percentile bootstrap interval (fields resampled
    with replacement, ``n_boot`` times); ``b = 0`` for ``a``'s own mean."""
    d = np.asarray(a, float) - np.asarray(b, float)
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(n_boot, len(d)))].mean(axis=1)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return float(d.mean()), float(lo), float(hi)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", nargs="?", help="a report of experiments/tune_harbour.py")
    ap.add_argument("--pick", action="append", default=[], metavar="NAME=REPORT:METHOD")
    ap.add_argument("--drop", action="append", default=[], metavar="METHOD")
    ap.add_argument("--gradient", default="smoothed", help="the pick the others are compared with")
    ap.add_argument("--heldout", type=int, default=48, help="held-out fields on the port and on the mirrored port")
    ap.add_argument("--seeds", type=int, nargs="*", help="default: the report's")
    ap.add_argument("--out", default=os.path.join("docs", "tune_harbour", "rescore48.json"))
    ap.add_argument("--fig", default=os.path.join("docs", "tune_harbour", "rescore48.png"))
    ap.add_argument("--figure-only", action="store_true", help="redraw --fig from the --out JSON, flying nothing")
    a = ap.parse_args(argv)
    if a.figure_only:
        figure(_read(ap, a.out), a.fig)
        print(summary(_read(ap, a.out)))
        return 0
    if a.report is None:
        ap.error("a report of experiments/tune_harbour.py is needed (or --figure-only)")
    if a.heldout < 1:
        ap.error(f"--heldout {a.heldout}: must be ≥ 1")
    base = _read(ap, a.report)
    bad = [sd for sd, r in base["seeds"].items() if not (isinstance(r, dict) and isinstance(r.get("methods"), dict))]
    if bad or not all(isinstance(base.get(k), str) for k in ("scenario", "weather")):
        ap.error(f"{a.report}: not a report of experiments/tune_harbour.py (no scenario, weather or methods per seed)")
    # per seed: name -> (the pick's parameters, the report's record of it: its 16-field scores)
    picks = {sd: {m: (r["best"], r) for m, r in s["methods"].items() if "best" in r and m not in a.drop}
             for sd, s in base["seeds"].items()}
    for spec in a.pick:
        try:
            name, rest = spec.split("=", 1)
            path, meth = rest.rsplit(":", 1)
        except ValueError:
            ap.error(f"--pick {spec}: expected NAME=REPORT:METHOD")
        other = _read(ap, path)
        for sd in picks:
            r = other["seeds"].get(sd, {}).get("methods", {}).get(meth, {})
            if "best" not in r:
                ap.error(f"--pick {spec}: {path} has no pick of {meth} for seed {sd}")
            picks[sd][name] = (r["best"], r)
    if not any(a.gradient in p or a.gradient == "default" for p in picks.values()):
        ap.error(f"--gradient {a.gradient}: no such pick in {a.report} (or --pick)")
    seeds = [str(s) for s in a.seeds] if a.seeds else sorted(picks, key=int)
    if unknown := [s for s in seeds if s not in picks]:
        ap.error(f"--seeds: {', '.join(unknown)} not in {a.report}")
    lw = float(base.get("land_weight") or 0.0)
    scens = base["scenario"].split(",")
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}", "argv": sys.argv[1:],
           "report": a.report, "heldout": a.heldout, "land_weight": lw, "gradient": a.gradient, "seeds": {}}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    t_all = time.perf_counter()
    for sd in seeds:
        seed = int(sd)
        sets = {"heldout": [field_set(sc, a.heldout, HELD_OUT_SEED + seed, weather=base["weather"]) for sc in scens],
                "mirrored": [field_set(sc, a.heldout, HELD_OUT_SEED + seed, mirror=True, weather=base["weather"]) for sc in scens]}
        rec = {}
        for name, (ov, old) in [("default", (None, base["seeds"][sd].get("default", {})))] + sorted(picks[sd].items()):
            r = {"pick": ov}
            loss = []
            for tag, s in sets.items():
                ev = evaluate(s, ov, chunk=a.heldout, land_weight=lw)
                r[tag] = {"loss": float(ev["loss"].mean()), "collided": int((ev["status"] == "collided").sum()),
                          "missed": int((ev["passable"] & ~ev["berthed"]).sum()), "passable": int(ev["passable"].sum()),
                          "clearance_min_m": float(ev["clearance_m"].min()), "per_field_loss": ev["loss"].tolist(),
                          "status": ev["status"].tolist(), "wall_s": ev["wall_s"]}
                prev = old.get(tag, {}).get("per_field", {}).get("status")
                if prev is not None:
                    r[tag]["first_fields_same_status_as_report"] = int(sum(x == y for x, y in zip(prev, ev["status"][:len(prev)])))
                loss.append(ev["loss"])
            r["_all"] = np.concatenate(loss)
            r["loss"] = float(r["_all"].mean())
            rec[name] = r
            print(f"seed {sd} {name:9s} held out {r['heldout']['loss']:.3f} ({r['heldout']['collided']} coll, "
                  f"{r['heldout']['missed']} missed)  mirrored {r['mirrored']['loss']:.3f} ({r['mirrored']['collided']} coll, "
                  f"{r['mirrored']['missed']} missed)  mean {r['loss']:.3f}  [{time.perf_counter() - t_all:.0f} s]", flush=True)
        if a.gradient in rec:
            g = rec[a.gradient]["_all"]
            for name, r in rec.items():
                if name != a.gradient:
                    d, lo, hi = paired_interval(g, r["_all"])
                    r["gradient_minus_this"] = {"mean": d, "interval_90": [lo, hi]}
        for r in rec.values():
            del r["_all"]
        out["seeds"][sd] = rec
        out["wall_s"] = time.perf_counter() - t_all
        with open(a.out + ".part", "w") as f:
            json.dump(out, f, indent=1)
        os.replace(a.out + ".part", a.out)
    print(summary(out))
    if a.fig:
        figure(out, a.fig)
    return 0


COLORS = {"default": "0.6", "smoothed": "C0", "random": "C1", "cma": "C2"}
LABELS = {"default": "default cost", "smoothed": "Adam, smoothed estimate", "random": "random search", "cma": "CMA-ES"}


def figure(out: dict, path: str) -> None:
    """Per seed, each pick's mean loss on the held-out and mirrored fields together, with its
    bootstrap 90 % interval over the fields."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = sorted(out["seeds"], key=int)
    names = [n for n in ("default", "smoothed", "random", "cma") if any(n in out["seeds"][s] for s in seeds)]
    names += sorted({n for s in seeds for n in out["seeds"][s]} - set(names))
    fig, ax = plt.subplots(figsize=(9, 4.2))
    w = 0.8 / len(names)
    for j, n in enumerate(names):
        xs = [i - 0.4 + (j + 0.5) * w for i, s in enumerate(seeds) if n in out["seeds"][s]]
        rs = [out["seeds"][s][n] for s in seeds if n in out["seeds"][s]]
        mean = np.array([r["loss"] for r in rs])
        iv = [paired_interval(np.array(r["heldout"]["per_field_loss"] + r["mirrored"]["per_field_loss"]), 0.0)[1:] for r in rs]
        lo, hi = np.array(iv).T
        ax.bar(xs, mean, w * 0.9, color=COLORS.get(n, "k"), alpha=0.85, label=LABELS.get(n, n))
        ax.errorbar(xs, mean, yerr=[mean - lo, hi - mean], fmt="none", ecolor="k", elinewidth=1, capsize=2)
    ax.set_xticks(range(len(seeds)))
    ax.set_xticklabels([f"seed {s}" for s in seeds])
    nf = out["heldout"]
    ax.set_ylabel(f"held-out loss, mean of {nf} + {nf} mirrored fields")
    ax.set_ylim(1.0, None)
    ax.set_title("each pick on the port's held-out fields and the mirrored port's: mean, bootstrap 90 % interval", fontsize=10)
    ax.legend(fontsize=8, ncol=4, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(out: dict) -> str:
    """The per-seed table: mean held-out loss of each pick, and whether the gradient pick wins."""
    g = out["gradient"]
    names = sorted({n for r in out["seeds"].values() for n in r})
    lines = ["seed  " + "  ".join(f"{n:>9s}" for n in names) + "   gradient beats all searches?"]
    wins = 0
    for sd, rec in out["seeds"].items():
        others = [n for n in rec if n not in (g, "default")]
        win = g in rec and all(rec[g]["loss"] < rec[n]["loss"] for n in others)
        sep = g in rec and all(rec[n]["gradient_minus_this"]["interval_90"][1] < 0 for n in others)
        wins += win
        lines.append(f"{sd:>4s}  " + "  ".join(f"{rec[n]['loss']:9.3f}" if n in rec else " " * 9 for n in names)
                     + f"   {'yes' if win else 'no'}{' (interval excludes 0)' if sep else ''}")
    lines.append(f"gradient pick best on {wins} of {len(out['seeds'])} seeds")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
