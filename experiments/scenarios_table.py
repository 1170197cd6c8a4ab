"""Run every built-in scenario with thrust allocation and with ideal actuators; write a
markdown table of the result.json metrics and one figure per run.

    python experiments/scenarios_table.py [--outdir experiments/out/scenarios]
"""

from __future__ import annotations

import argparse
import json
import os

from berthjax import plotting
from berthjax.cli import _json_clean
from berthjax.scenarios import SCENARIOS, run_scenario
from berthjax.simulate import Ship

COLUMNS = ["status", "collided", "min_clearance_m", "cross_track_rms_m", "cross_track_max_m", "cross_track_steady_m", "max_heading_deviation_deg",
           "berth_position_error_m", "berth_heading_error_deg", "time_to_berth_s", "turning_radius_m"]


def fmt(v):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--outdir", default="experiments/out/scenarios")
    args = ap.parse_args()
    os.makedirs(args.outdir, exist_ok=True)
    ship = Ship.default()
    L, B = float(ship.vessel.L), float(ship.vessel.B)
    lines = ["| scenario | actuators | " + " | ".join(COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    allres = {}
    for name in SCENARIOS:
        for ideal in (False, True):
            res = run_scenario(name, ideal)
            mode = "ideal" if ideal else "TA"
            metrics = _json_clean({k: v for k, v in res.items() if k != "trajectory"})
            allres[f"{name} {mode}"] = metrics
            lines.append(f"| {name} | {mode} | " + " | ".join(fmt(metrics.get(c)) for c in COLUMNS) + " |")
            print(lines[-1], flush=True)
            png = os.path.join(args.outdir, f"{name}-{mode}.png")
            if name == "turning-circle":
                plotting.plot_turning_circle(res, png, L, B)
            elif name.startswith(("pf-", "vpm-")):
                plotting.plot_path_following(res, png, L, B, title=f"{name}, {mode}")
            else:
                plotting.plot_dp(res, png, L, B, title=f"{name}, {mode}")
    with open(os.path.join(args.outdir, "scenarios.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(args.outdir, "scenarios.json"), "w") as f:
        json.dump(allres, f, indent=2)
    print(f"wrote {args.outdir}/scenarios.md")


if __name__ == "__main__":
    main()
