"""The shipped missions' smallest hull clearance to land while in transit (the islet that
port-departure passes, the quays and piers), with each thrust allocation side by side.

    python experiments/transit_clearance.py [--scenarios port-departure,port-ferry]
        [--out experiments/out/transit_clearance.json]

Per mission and allocation (``scale``, ``redistribute``: the scenario key ``allocation``): status,
duration, the hull's smallest land clearance over the TRANSIT phase (the hull outline against the
map's signed-distance field, every 10th step), CPA to traffic, cross-track maximum, re-plans.
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import numpy as np

from berthjax import mission as M
from berthjax.mission.step import clearance_parts
from berthjax.runner import prepare, run_mission
from berthjax.scenario_file import load_scenario, shipped_scenarios


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="port-departure,port-ferry")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "transit_clearance.json"))
    a = ap.parse_args(argv)
    out = {}
    for name in a.scenarios.split(","):
        for allocation in ("scale", "redistribute"):
            spec = load_scenario(shipped_scenarios()[name])
            spec.allocation = allocation
            prep = prepare(spec)
            res = run_mission(prep)
            tr = res["trajectory"]
            eta = np.asarray(tr.x.eta)[::10]
            transit = np.asarray(tr.phase)[::10] == M.TRANSIT
            land = np.asarray(jax.vmap(lambda e: clearance_parts(prep.ship, prep.world, e)[0])(eta))
            row = {"status": res["status"], "duration_s": res["duration_s"], "land_clearance_in_transit_min_m": float(land[transit].min()),
                   "min_cpa_m": res.get("min_cpa_m"), "cross_track_max_m": res["cross_track_max_m"], "replans": res["replans"]}
            out[f"{name} / {allocation}"] = row
            print(f"{name} / {allocation}: {row}", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
