"""The shipped DP gains against every DP target on held-out steps (issue 6's targets, issue 21's check).

The mission's default DP controller and reference model (``DPGains.tuned_with_ta()``,
``RefModelParams.tuned()``, from ``experiments/tune_dp.py``) on sway steps with thrust allocation
that the tuner never saw: ``--cases`` steps drawn from the training distribution under a held-out
key (50–150 m, ±10°, current ≤ 0.3 m/s, wind ≤ 10 m/s) and as many from a wider one (30–200 m,
±20°, current ≤ 0.5 m/s, wind ≤ 15 m/s), 1,200 s each, plus the thesis's two 100 m steps.  Per
set: the worst case and the 95th percentile of each metric against its target, and the cases that
miss one — written to ``--out`` (JSON) and printed as a table.

    python experiments/dp_heldout.py [--cases 100] [--gains FILE|NAME] [--out experiments/out/dp_heldout.json]

``--gains`` evaluates a gains file's [dp] and [ref] tables instead (a path, or the name of a shipped
one: ``dp_quay``, tuned with the loss's quay-speed hinge, ``berthjax tune dp --quay-weight``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax.dp import DPGains
from berthjax.environment import Environment
from berthjax.reference_model import RefModelParams
from berthjax.simulate import Ship
from berthjax.tuning.dp import evaluate_steps, sample_batch, theta_from

# metric: (target, "≤"), from issue 6: max |ψ − ψ_d| during the manoeuvre, final errors, sway speed
# within 5 m of the final pose, settled (0.5 m / 0.5°) within 600 s
TARGETS = {"max_heading_dev_deg": 0.5, "final_pos_err_m": 0.1, "final_heading_err_deg": 0.1, "max_sway_speed_near_m_s": 0.1,
           "settling_s": 600.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--gains", help="a gains file (or a shipped one's name) whose [dp] and [ref] to evaluate "
                                    "(default: the mission's, DPGains.tuned_with_ta / RefModelParams.tuned)")
    ap.add_argument("--out", default="experiments/out/dp_heldout.json")
    a = ap.parse_args(argv)
    if a.cases < 1:
        ap.error(f"--cases {a.cases}: at least 1")
    ship = Ship.default()
    gains, ref = DPGains.tuned_with_ta(), RefModelParams.tuned()
    if a.gains is not None:
        from berthjax.mission import MissionGains
        from berthjax.scenario_file import ScenarioError, load_gains

        try:
            mg = load_gains(a.gains, MissionGains.default(ship))
        except ScenarioError as e:
            ap.error(str(e))
        gains, ref = mg.dp, mg.ref
    if float(np.max(np.abs(np.asarray(gains.accel_ff)))) != 0.0:
        ap.error(f"{a.gains or 'the mission default'}: the gains have an acceleration feed-forward (dp.accel_ff) that the "
                 "tuner's θ does not carry")
    theta = theta_from(gains, ref)
    t0 = time.perf_counter()
    calm2 = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]).astype(jnp.float32), Environment.calm())
    sets = {
        "thesis steps (100 m, 0° / 10°, calm)": (jnp.array([[0.0, 100.0, 0.0], [0.0, 100.0, math.radians(10.0)]]), calm2),
        "held out, training distribution": sample_batch(jax.random.PRNGKey(12345), a.cases),
        "held out, wider (30–200 m, ±20°, 0.5 m/s, 15 m/s)": sample_batch(jax.random.PRNGKey(54321), a.cases, sway=(30.0, 200.0),
                                                                       heading_deg=(-20.0, 20.0), current=(0.0, 0.5),
                                                                       wind=(0.0, 15.0)),
    }
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores, jax {jax.__version__} {jax.default_backend()}",
           "gains": a.gains or "mission default (DPGains.tuned_with_ta, RefModelParams.tuned)", "targets": TARGETS, "sets": {}}
    for name, (targets, envs) in sets.items():
        m = evaluate_steps(theta, ship, targets, envs)
        rec = {}
        for k, lim in TARGETS.items():
            v = m[k]
            rec[k] = {"max": float(np.max(v)), "p95": float(np.percentile(v, 95)), "median": float(np.median(v)),
                      "misses": int(np.sum(v > lim))}
        rec["cases"] = int(len(m["settling_s"]))
        rec["all_targets"] = int(np.sum(np.all([m[k] <= lim for k, lim in TARGETS.items()], axis=0)))
        out["sets"][name] = rec
    out["wall_s"] = time.perf_counter() - t0
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print("| set | cases | max\\|ψ−ψ_d\\| ≤ 0.5° | final pos ≤ 0.1 m | final ψ ≤ 0.1° | \\|v\\| within 5 m ≤ 0.1 m/s | settled ≤ 600 s | all |")
    print("|---|---|---|---|---|---|---|---|")
    for name, rec in out["sets"].items():
        cells = [f"{rec[k]['max']:.3g} ({rec[k]['misses']} miss)" for k in TARGETS]
        print(f"| {name} | {rec['cases']} | " + " | ".join(cells) + f" | {rec['all_targets']}/{rec['cases']} |")
    print(f"({out['wall_s']:.0f} s, {out['machine']}; worst case per column)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
