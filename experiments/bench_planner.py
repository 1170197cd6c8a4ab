"""Planner benchmark (issue targets), measured side by side in one run.

1. All augmentations (k = 8, eq. 4.2, turn penalty) on ``rijeka``: search and
   cost-map time, medians over repeats after a warm-up (numba compiles once and
   caches), for the thesis's cell search and the exact heading-aware search.
2. Plain 8-connected A* (k = 1, no weights, no turn penalty) on a map 10×
   larger than ``rijeka`` (2360 × 5260 px, the Rijeka image scaled up), beside
   ``pyastar2d`` (C++ grid A*, optional: ``pip install pyastar2d``), same start
   and goal, same free space.

    python experiments/bench_planner.py [--repeats 5] [--out experiments/out/bench_planner.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import cv2
import numpy as np

from berthjax import astar
from berthjax.costmap import build_costmap
from berthjax.maps import load_map
from berthjax.planner import PlannerOptions, plan

THESIS = {"plain": 5.5, "k=4": 5.7, "k=8": 7.2, "eq. 4.1": 8.4, "turn": 37.2, "all": 42.8, "cost map": 13.6}


def median_time(fn, repeats):
    fn()  # warm-up (numba compile / cache load)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="experiments/out/bench_planner.json")
    args = ap.parse_args()
    m = load_map("rijeka")
    report = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}}

    for name, ha in (("cell search (default)", False), ("heading-aware", True)):
        opts = PlannerOptions.for_map(m, heading_aware=ha)
        _, res = median_time(lambda: plan(m, options=opts), 1)
        search_ts, cm_ts = [], []
        for _ in range(args.repeats if not ha else 1):
            r = plan(m, options=opts)
            search_ts.append(r.runtime_s)
            cm_ts.append(r.costmap_s)
        report[f"rijeka all augmentations, {name}"] = {
            "search_s": statistics.median(search_ts), "costmap_s": statistics.median(cm_ts), "nodes_expanded": res.nodes_expanded,
            "length_m": res.length_m, "cost": res.cost, "thesis_search_s": THESIS["all"], "thesis_costmap_s": THESIS["cost map"]}
        print(f"rijeka, all augmentations, {name:22s}: search {statistics.median(search_ts):.3f} s "
              f"(thesis {THESIS['all']} s), cost map {statistics.median(cm_ts) * 1e3:.1f} ms (thesis {THESIS['cost map']} s), "
              f"cost {res.cost:.1f}, {res.nodes_expanded} nodes", flush=True)

    # 10x map
    big = cv2.resize(m.free.astype(np.uint8), (m.shape[1] * 10, m.shape[0] * 10), interpolation=cv2.INTER_NEAREST).astype(bool)
    cm = build_costmap(big, m.resolution / 10, 1.2, "none")
    s = tuple(int(v) * 10 + 5 for v in m.to_cell(m.start.north, m.start.east))
    from berthjax.planner import approach_point

    gn, ge = approach_point(m, m.berth, 60.0)
    g = tuple(int(v) * 10 + 5 for v in m.to_cell(gn, ge))
    assert cm.free[s] and cm.free[g]
    ours_t, ours = median_time(lambda: astar.search(cm.free, cm.weight, s, g, k=1, heading_aware=False), max(1, args.repeats // 2))
    row = {"map_px": list(big.shape), "berthjax_s": ours_t, "berthjax_nodes": ours.expanded, "berthjax_cost_cells": ours.cost}
    print(f"10x map {big.shape[0]}x{big.shape[1]}, plain 8-connected: berthjax {ours_t:.3f} s ({ours.expanded} nodes)", flush=True)
    try:
        import pyastar2d

        w = np.where(cm.free, 1.0, np.inf).astype(np.float32)
        py_t, py_path = median_time(lambda: pyastar2d.astar_path(w, s, g, allow_diagonal=True), max(1, args.repeats // 2))
        row.update({"pyastar2d_s": py_t, "ratio_berthjax_over_pyastar2d": ours_t / py_t, "pyastar2d_path_cells": len(py_path)})
        print(f"   pyastar2d {py_t:.3f} s  -> berthjax / pyastar2d = {ours_t / py_t:.2f}x", flush=True)
    except ImportError:
        row["pyastar2d_s"] = None
        print("   pyastar2d not installed (pip install pyastar2d) - ratio not measured")
    report["10x map, plain 8-connected"] = row
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(report, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
