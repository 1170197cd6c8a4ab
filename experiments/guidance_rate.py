"""Multi-rate guidance against the thesis's single-rate loop: every shipped mission scenario run
with the guidance every step (``guidance_every = 1``) and at 1 Hz (``guidance_every = 10``,
set-points held for ten 0.1 s steps), thrust allocation on, and the outcomes side by side.

    python experiments/guidance_rate.py [--every 1 10] [--out experiments/out/guidance_rate.json]

What it shows: whether holding the guidance's set-points between ticks changes how a mission ends
(status, time to berth, berth errors, clearance, cross-track error, time under the VPM).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

from berthjax.runner import prepare, run_mission
from berthjax.scenario_file import load_scenario, shipped_scenarios

KEYS = ("status", "duration_s", "time_to_berth_s", "berth_position_error_m", "berth_heading_error_deg",
        "max_heading_deviation_deg", "min_clearance_m", "cross_track_rms_m", "vpm_active_s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, nargs="+", default=[1, 10], help="guidance periods to compare (steps)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "guidance_rate.json"))
    args = ap.parse_args()
    rows = []
    for name, path in sorted(shipped_scenarios().items()):
        spec = load_scenario(path)
        for every in args.every:
            s = replace(spec, mission=dict(spec.mission, guidance_every=every))
            t0 = time.perf_counter()
            r = run_mission(prepare(s), record=False)
            row = {"scenario": name, "guidance_every": every, **{k: r.get(k) for k in KEYS},
                   "wall_s": round(time.perf_counter() - t0, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"rows": rows}, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
