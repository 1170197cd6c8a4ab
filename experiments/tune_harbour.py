"""The harbour-avoidance tuners side by side at equal wall time (issue 21, items 2–3): Adam on the
smoothed (zeroth-order) estimate, random search and CMA-ES, tuning the gradient MPC's cost
(:mod:`berthjax.tuning.harbour`) through whole missions on the same training fields of a shipped
port, the same loss, several seeds; each method's best set then flown on held-out fields of the
same port and of the mirrored port (evaluation only).

    python experiments/tune_harbour.py [--seeds 0 1 2 3 4] [--scenario demo[,kiel]] [--weather weather] [--batch 8]
        [--budget 200] [--heldout 16] [--methods smoothed random cma] [--land-weight 10]
        [--out docs/tune_harbour/report.json] [--fig docs/tune_harbour/compare.png]

With several missions (``--scenario demo,kiel``) each candidate flies ``--batch`` fields of each, and
the held-out sets are ``--heldout`` fields of each mission and of each mirrored mission.
``--land-weight 0`` is the loss of the first comparison (``docs/tune_harbour/report.json``, flown
before the land term existed).  ``--match-batches REPORT`` gives each method and seed the number
of batches it had in an earlier report instead of a wall-time budget: equal evaluations, and a
comparison with that report's other methods that does not depend on how fast the machine is today.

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


def _finite_or_none(v):
    """JSON-safe: a float array's +inf (a mission never in transit) becomes None."""
    a = np.asarray(v)
    if a.dtype.kind != "f":
        return a.tolist()
    out = [float(x) if np.isfinite(x) else None for x in a.reshape(-1)]
    return out[0] if a.ndim == 0 else out


def _summary(ev: dict) -> dict:
    return {"loss": float(ev["loss"].mean()), "berthed": int(ev["berthed"].sum()), "passable": int(ev["passable"].sum()),
            "fields": int(len(ev["loss"])), "collisions": int((ev["clearance_m"] <= 0).sum()),
            "collided": int((ev["status"] == "collided").sum()),
            "land_clearance_min_m": _finite_or_none(ev["land_clearance_m"].min()) if "land_clearance_m" in ev else None,
            "clearance_min_m": float(ev["clearance_m"].min()), "clearance_p1_m": float(np.percentile(ev["clearance_m"], 1)),
            "missed": int((ev["passable"] & ~ev["berthed"]).sum()), "detour_median_m": float(np.median(ev["detour_m"])),
            "time_median_s": float(np.median(ev["t_end_s"][ev["berthed"]])) if ev["berthed"].any() else None,
            "per_field": {k: _finite_or_none(ev[k]) for k in ("status", "clearance_m", "land_clearance_m", "detour_m", "t_end_s", "loss")
                          if k in ev},
            "statuses": {s: int((ev["status"] == s).sum()) for s in sorted(set(ev["status"].tolist()))}, "wall_s": ev["wall_s"]}


def _read_report(ap, flag: str, path: str) -> dict:
    """A report of this script (JSON with ``seeds``), or the parser's one-line error (exit 2)."""
    try:
        with open(path) as f:
            rep = json.load(f)
    except (OSError, ValueError) as e:
        ap.error(f"{flag} {path}: cannot be read as a report ({e.__class__.__name__})")
    if not isinstance(rep, dict) or not isinstance(rep.get("seeds"), dict):
        ap.error(f"{flag} {path}: not a report of experiments/tune_harbour.py (no 'seeds')")
    return rep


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
    ap.add_argument("--land-weight", type=float, default=HarbourTuneConfig.land_weight,
                    help="the loss's land-clearance term (0: the first comparison's loss)")
    ap.add_argument("--out", default=os.path.join("docs", "tune_harbour", "report.json"))
    ap.add_argument("--fig", default=os.path.join("docs", "tune_harbour", "compare.png"))
    ap.add_argument("--match-batches", metavar="REPORT", help="give each method and seed exactly the number of batches it "
                                                               "had in REPORT (equal evaluations; no wall-time budget)")
    ap.add_argument("--figure-only", action="store_true", help="redraw --fig from the --out report, flying nothing")
    ap.add_argument("--merge", metavar="REPORT", help="--figure-only: draw REPORT's methods beside the --out report's (same "
                                                       "seeds and fields; the methods --out lacks)")
    ap.add_argument("--x", choices=("wall", "batches"), default="wall", help="--figure-only: the training curves against wall "
                                                                           "time (default) or batches")
    ap.add_argument("--write-picks", metavar="DIR", help="write every pick of the --out report as DIR/<method>_seed<s>.toml "
                                                         "(a gains file with its [gmpc] table), flying nothing")
    a = ap.parse_args(argv)
    if not (np.isfinite(a.land_weight) and a.land_weight >= 0):
        ap.error(f"--land-weight {a.land_weight}: must be a finite number ≥ 0")
    if a.figure_only or a.write_picks:
        report = _read_report(ap, "--out", a.out)
        if a.figure_only:
            if a.merge:
                other = _read_report(ap, "--merge", a.merge)
                for sd, r in report["seeds"].items():
                    for meth, m in other["seeds"].get(sd, {}).get("methods", {}).items():
                        r["methods"].setdefault(meth, m)
            figure(report, a.fig, x=a.x)
        if a.write_picks:
            write_picks(report, a.write_picks)
        return 0
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    report = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}", "argv": sys.argv[1:],
              "scenario": a.scenario, "weather": a.weather, "batch": a.batch, "pairs": a.pairs, "budget_s": a.budget,
              "land_weight": a.land_weight, "seeds": {}}
    matched = None
    if a.match_batches:
        matched = _read_report(ap, "--match-batches", a.match_batches)
        missing = [f"seed {sd} {m}" for sd in a.seeds for m in a.methods
                   if "batches" not in matched["seeds"].get(str(sd), {}).get("methods", {}).get(m, {})]
        if missing:
            ap.error(f"--match-batches {a.match_batches}: no batch count for {', '.join(missing)}")
        report["matched_batches"] = a.match_batches
    t_all = time.perf_counter()
    for seed in a.seeds:
        scens = a.scenario.split(",")
        fs = [field_set(sc, a.batch, seed, weather=a.weather) for sc in scens]
        held = [field_set(sc, a.heldout, HELD_OUT_SEED + seed, weather=a.weather) for sc in scens] if a.heldout else None
        mirr = [field_set(sc, a.heldout, HELD_OUT_SEED + seed, mirror=True, weather=a.weather) for sc in scens] if a.heldout else None
        z0 = default_z(float(fs[0].prep.ship.vessel.L))
        t0 = time.perf_counter()
        L0, _ = candidate_losses(fs, np.repeat(z0[None], 1 + 2 * a.pairs, 0), list(range(a.batch)), a.land_weight)  # compiles
        rec = {"start_loss": float(L0[0].mean()), "compile_and_start_s": time.perf_counter() - t0,
               "passable": int(sum(f.passable.sum() for f in fs)), "methods": {}}
        print(f"seed {seed}: start loss {rec['start_loss']:.3f} ({rec['compile_and_start_s']:.0f} s, compile included)", flush=True)
        picks = {"default": None}
        for meth in a.methods:
            batches, budget = a.max_batches, a.budget
            if matched is not None:
                batches, budget = int(matched["seeds"][str(seed)]["methods"][meth]["batches"]), None
            cfg = HarbourTuneConfig(method=meth, batches=batches, budget_s=budget, fields=tuple(range(a.batch)), pairs=a.pairs,
                                    seed=seed, land_weight=a.land_weight)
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
                    out[tag] = _summary(evaluate(s, ov, land_weight=a.land_weight))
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


def write_picks(report: dict, folder: str) -> None:
    """Each method's pick per seed as a gains file: the mission's defaults with the pick's ``[gmpc]``."""
    from berthjax.mission import MissionGains
    from berthjax.scenario_file import gains_to_toml
    from berthjax.simulate import Ship

    os.makedirs(folder, exist_ok=True)
    base = MissionGains.default(Ship.default())
    for seed, r in sorted(report["seeds"].items(), key=lambda kv: int(kv[0])):
        for meth, m in r["methods"].items():
            if "best" not in m:
                continue
            held = ", ".join(f"{t} {m[t]['loss']:.3f}" for t in ("heldout", "mirrored") if t in m)
            comment = (f"python experiments/tune_harbour.py {' '.join(report['argv'])}: the {meth} pick of seed {seed} on "
                       f"{report['scenario']} ({report['weather']})\n(training loss {m['best_training_loss']:.3f}; held-out loss {held})"
                       "\nfly it with a scenario whose avoidance = \"gmpc\": berthjax run FILE --gains THIS")
            path = os.path.join(folder, f"{meth}_seed{seed}.toml")
            with open(path, "w") as f:
                f.write(gains_to_toml(base.replace(gmpc={k: float(v) for k, v in m["best"].items()}), comment))
            print(f"wrote {path}")


def figure(report: dict, path: str, x: str = "wall") -> None:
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
            t = [0.0] + [p["wall_s"] for p in m["trace"]] if x == "wall" else list(range(len(m["trace"]) + 1))
            b = [r["start_loss"] if meth == "smoothed" else m["trace"][0]["best_loss"]] + [p["best_loss"] for p in m["trace"]]
            ax.step(t, b, where="post", color=COLORS.get(meth, "k"), ls=styles[j % len(styles)], alpha=0.8,
                    label=f"{LABELS.get(meth, meth)}, seed {s}")
    nsc = len(report["scenario"].split(","))
    per = report["batch"] * nsc * (1 + 2 * report["pairs"])
    ax.set_xlabel(f"wall time (s, warm; one batch = {per} missions)" if x == "wall" else f"batches of {per} missions")
    ax.set_ylabel("best training loss (mean over the training fields)")
    lo = min([p["best_loss"] for r in report["seeds"].values() for m in r["methods"].values() for p in m.get("trace", [])] + [1.0])
    ax.set_ylim(lo - 0.05, None)
    ports = report["scenario"].replace(",", " and ")
    ax.set_title(f"{ports} ({report['weather']}): {report['batch']} training fields per seed"
                 + (" and port" if "," in report["scenario"] else ""), fontsize=10)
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
    nh = report["seeds"][seeds[0]].get("default", {}).get("heldout", {}).get("fields", 16)
    bx.set_ylabel(f"held-out loss (mean over {nh} fields)")
    bx.set_ylim(0.5 if "," in report["scenario"] else 1.0, None)
    bx.set_title("each pick on held-out fields: as trained (plain), mirrored east–west (hatched)", fontsize=10)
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
