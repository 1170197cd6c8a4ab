"""Unforeseen-obstacle robustness: random obstacle fields on the planned path of each shipped mission,
calm and in 0.3 m/s current + 10 m/s wind, thrust allocation on, one batch per case.

    python experiments/mission_obstacles.py [--fields 32] [--seed 0] [--mirror]

Each field has 1–3 circles (radius 20–80 m) centred within ±120 m of a random point on the middle
80 % of the planned path, none overlapping land or within 400 m of the start or of P_b^i.  With
``--mirror`` the harbour is mirrored east–west (an "unseen" layout: nothing tuned on it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax import mission as M
from berthjax.environment import Environment
from berthjax.land import sample_sdf
from berthjax.runner import MAX_CIRCLES, batch_world, expand, prepare
from berthjax.scenario_file import load_scenario, shipped_scenarios


def random_fields(prep, n, rng):
    pts = prep.plan_points
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    fields = []
    while len(fields) < n:
        k = int(rng.integers(1, 4))
        circles = []
        for _ in range(200):
            if len(circles) == k:
                break
            sq = rng.uniform(0.1, 0.9) * s[-1]
            i = int(np.searchsorted(s, sq))
            c = pts[min(i, len(pts) - 1)] + rng.uniform(-120, 120, 2)
            r = float(rng.uniform(20, 80))
            if float(sample_sdf(prep.world.land, jnp.float32(c[0]), jnp.float32(c[1]))) < r + 60.0:
                continue
            if min(np.hypot(*(c - pts[0])), np.hypot(*(c - prep.berth_initial[:2]))) < 400.0 + r:
                continue
            circles.append((float(c[0]), float(c[1]), r))
        if len(circles) == k:
            fields.append(circles)
    return fields


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mirror", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "mission_obstacles.json"))
    a = ap.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    report = {}
    for name, path in shipped_scenarios().items():
        spec = load_scenario(path)
        spec.circles = []
        harbour = None
        if a.mirror:
            from berthjax.maps import load_map

            harbour = load_map(spec.map).mirrored()
        prep = prepare(spec, harbour=harbour)
        fields = random_fields(prep, a.fields, rng)
        for wname, env in (("calm", Environment.calm()), ("weather", Environment.from_degrees(0.3, 45.0, 10.0, 200.0))):
            worlds = []
            for f in fields:
                c = prep.world.circles
                cen = np.array(c.centres)
                rad = np.array(c.radii)
                msk = np.zeros(MAX_CIRCLES, bool)
                for j, (n_, e_, r_) in enumerate(f):
                    cen[j], rad[j], msk[j] = (n_, e_), r_, True
                worlds.append(prep.world.replace(circles=c.replace(centres=jnp.asarray(cen), radii=jnp.asarray(rad),
                                                                    mask=jnp.asarray(msk)), env=env))
            n = int(round(spec.duration / spec.dt))
            t0 = time.perf_counter()
            (x, m, _), _ = jax.device_get(M.simulate_batch(prep.ship, batch_world(worlds), prep.gains, prep.params,
                                                           expand(prep.x0, len(worlds)), expand(prep.m0, len(worlds)),
                                                           n_steps=n, dt=jnp.float32(spec.dt)))
            wall = time.perf_counter() - t0
            st = [M.STATUSES[int(v)] if int(v) != M.RUNNING else "timeout" for v in m.status]
            counts = {k: st.count(k) for k in sorted(set(st))}
            key = f"{name}{' (mirrored)' if a.mirror else ''} / {wname}"
            report[key] = {"counts": counts, "fields": len(fields), "wall_s": wall,
                           "min_clearance_p5_m": float(np.percentile(np.asarray(m.min_clearance), 5)),
                           "failures": [{"field": fields[i], "status": st[i]} for i in range(len(st)) if st[i] != "berthed"]}
            print(f"{key}: {counts} over {len(fields)} random fields ({wall:.0f} s)", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out if not a.mirror else a.out.replace(".json", "_mirrored.json"), "w") as f:
        json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
