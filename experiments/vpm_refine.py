"""Refine the shipped VPM set for the vpm-single deviation target (issue 6): a local random
search around scenarios/gains/vpm_tuned.toml, with the course-test margin as a fifth parameter, filtered by
the three targets in order of cost — vpm-single max deviation ≤ 300 m with TA (one rollout),
no collision in the four thesis scenarios with TA, then ≥ 99 % of the same 1,000 held-out fields
as experiments/tune_vpm.py.

    python experiments/vpm_refine.py [--draws 40] [--heldout 1000] [--keep 3]

writes experiments/out/vpm_refine.json and, if a set meets all three, scenarios/gains/vpm_tuned_refined.toml.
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
from berthjax.scenario_file import gains_to_toml, load_gains  # noqa: E402
from berthjax.scenarios import run_scenario  # noqa: E402
from berthjax.simulate import Ship  # noqa: E402
from berthjax.tuning.vpm import evaluate_fields, sample_fields  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
GAINS = os.path.join(HERE, "..", "scenarios", "gains")
KEYS = ("A_o", "A_r", "A_w0", "horizon", "pass_margin")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=40)
    ap.add_argument("--heldout", type=int, default=1000)
    ap.add_argument("--keep", type=int, default=3, help="candidates passing the scenarios that go on to the held-out fields")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--validate-only", action="store_true",
                    help="only re-check the chosen set and the start on fresh fields (another key) — the choice among the "
                         "candidates used the held-out set, so its success rate there is optimistic")
    args = ap.parse_args()
    ship = Ship.default()
    g = load_gains(os.path.join(GAINS, "vpm_tuned.toml"), MissionGains.default(ship))
    if args.validate_only:
        return validate(args, ship, g)
    base = g.vpm
    start = {k: float(getattr(base, k)) for k in KEYS}
    rng = np.random.default_rng(args.seed)
    cands = [start]
    for _ in range(args.draws):
        c = {k: start[k] * float(np.exp(rng.uniform(-0.5, 0.5))) for k in KEYS[:4]}
        c["pass_margin"] = float(rng.uniform(20.0, 60.0))
        cands.append(c)
    t0 = time.perf_counter()
    rows = []
    for i, c in enumerate(cands):
        v = base.replace(**{k: jnp.float32(x) for k, x in c.items()})
        r = run_scenario("vpm-single", ideal=False, los=g.los, vpm=v)
        rows.append({"params": c, "single_dev_m": r["cross_track_max_m"], "single_clear_m": r["min_clearance_m"]})
        print(f"{i:3d} single dev {r['cross_track_max_m']:.0f} m clear {r['min_clearance_m']:.0f} m {c}", flush=True)
    ok = [r for r in rows if r["single_dev_m"] <= 300.0 and r["single_clear_m"] > 0.0]
    ok.sort(key=lambda r: r["single_dev_m"])
    passed = []
    for r in ok:
        v = base.replace(**{k: jnp.float32(x) for k, x in r["params"].items()})
        sc = {n: run_scenario(n, ideal=False, los=g.los, vpm=v) for n in ("vpm-cluster", "vpm-narrow", "vpm-planned")}
        r["scenarios"] = {n: {"status": s["status"], "min_clearance_m": s["min_clearance_m"], "max_dev_m": s["cross_track_max_m"]}
                          for n, s in sc.items()}
        good = all(s["min_clearance_m"] > 0.0 for s in sc.values())
        print("scenarios", good, r["scenarios"], flush=True)
        if good:
            passed.append(r)
        if len(passed) >= args.keep:
            break
    held, kinds = sample_fields(jax.random.PRNGKey(10_000 + 0), args.heldout)  # the tune_vpm experiment's held-out set
    best = None
    for r in passed:
        v = base.replace(**{k: jnp.float32(x) for k, x in r["params"].items()})
        ev = evaluate_fields(v, held, ship=ship)
        r["heldout_success"] = float(1.0 - ev["collided"].mean())
        r["heldout_collisions"] = int(ev["collided"].sum())
        r["heldout_max_dev_m_p50_p95"] = [float(np.percentile(ev["max_dev_m"], 50)), float(np.percentile(ev["max_dev_m"], 95))]
        print("held-out", r["heldout_success"], r["heldout_collisions"], r["params"], flush=True)
        if r["heldout_success"] >= 0.99 and (best is None or r["single_dev_m"] < best["single_dev_m"]):
            best = r
    out = {"wall_s": time.perf_counter() - t0, "start": start, "draws": rows, "passed_scenarios": passed, "best": best,
           "heldout_fields": args.heldout}
    os.makedirs(os.path.join(HERE, "out"), exist_ok=True)
    with open(os.path.join(HERE, "out", "vpm_refine.json"), "w") as f:
        json.dump(out, f, indent=1)
    if best is not None:
        v = base.replace(**{k: jnp.float32(x) for k, x in best["params"].items()})
        note = (f"VPM refined for vpm-single (experiments/vpm_refine.py): vpm-single max deviation {best['single_dev_m']:.0f} m with TA, "
                f"the four thesis scenarios without collision, {100 * best['heldout_success']:.1f} % of {args.heldout} held-out fields")
        with open(os.path.join(GAINS, "vpm_tuned_refined.toml"), "w") as f:
            f.write(gains_to_toml(g.replace(vpm=v), comment=note))
        print("best", best, flush=True)
    else:
        print("no candidate met all three targets", flush=True)


def validate(args, ship, g) -> None:
    path = os.path.join(HERE, "out", "vpm_refine.json")
    with open(path) as f:
        out = json.load(f)
    if out.get("best") is None:
        print("no chosen set to validate", flush=True)
        return
    fresh, kinds = sample_fields(jax.random.PRNGKey(20_000), args.heldout)
    val = {}
    for name, p in (("shipped (random search)", out["start"]), ("refined", out["best"]["params"])):
        v = g.vpm.replace(**{k: jnp.float32(x) for k, x in p.items()})
        t = time.perf_counter()
        ev = evaluate_fields(v, fresh, ship=ship)
        val[name] = {"success": float(1.0 - ev["collided"].mean()), "collisions": int(ev["collided"].sum()),
                     "collisions_per_kind": [int(ev["collided"][kinds == k].sum()) for k in range(4)],
                     "max_dev_m_p50_p95": [float(np.percentile(ev["max_dev_m"], 50)), float(np.percentile(ev["max_dev_m"], 95))],
                     "seconds": time.perf_counter() - t}
        print(name, val[name], flush=True)
        val[name]["no_ta"] = {n: run_scenario(n, ideal=True, los=g.los, vpm=v)["min_clearance_m"]
                              for n in ("vpm-single", "vpm-cluster", "vpm-narrow", "vpm-planned")}
        print(name, "without TA, min clearance:", val[name]["no_ta"], flush=True)
    out["fresh_validation"] = {"fields": args.heldout, "key": 20_000, **val}
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
