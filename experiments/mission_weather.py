"""Mission robustness to weather: every shipped mission scenario in calm and in current 0.3 m/s +
wind 10 m/s from N directions, thrust allocation on, as one ``vmap`` batch per scenario.

    python experiments/mission_weather.py [--directions 8] [--out experiments/out/mission_weather.json]

Current directions and wind directions are swept together (wind from the direction the current flows
towards + 135°, so they are neither aligned nor opposed), plus the calm case.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax import mission as M
from berthjax.environment import Environment
from berthjax.runner import batch_world, expand, prepare
from berthjax.scenario_file import load_scenario, shipped_scenarios


def batch_run(prep, envs: list, ideal: bool = False):
    """All weather cases of one prepared mission as one batch (berthjax.mission.simulate_batch)."""
    n = int(round(prep.spec.duration / prep.spec.dt))
    world = batch_world([prep.world.replace(env=e) for e in envs])
    (x, m, _), _ = M.simulate_batch(prep.ship, world, prep.gains, prep.params, expand(prep.x0, len(envs)),
                                    expand(prep.m0, len(envs)), n_steps=n, dt=jnp.float32(prep.spec.dt), ideal=ideal)
    return jax.device_get((x, m))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--directions", type=int, default=8)
    ap.add_argument("--scenarios", nargs="*", default=None)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "mission_weather.json"))
    a = ap.parse_args(argv)
    names = a.scenarios or list(shipped_scenarios())
    cases = [(0.0, 0.0, 0.0, 0.0)] + [(0.3, d, 10.0, (d + 135.0) % 360.0) for d in np.linspace(0, 360, a.directions, endpoint=False)]
    envs = [Environment.from_degrees(*c) for c in cases]
    report = {"cases": [dict(current_speed=c[0], current_towards_deg=c[1], wind_speed=c[2], wind_from_deg=c[3]) for c in cases],
              "scenarios": {}}
    for name in names:
        prep = prepare(load_scenario(shipped_scenarios()[name]))
        t0 = time.perf_counter()
        x, m = batch_run(prep, envs)
        wall = time.perf_counter() - t0
        rows = []
        for i in range(len(cases)):
            st = M.STATUSES[int(m.status[i])] if int(m.status[i]) != M.RUNNING else "timeout"
            b = prep.berth_final
            rows.append({"status": st, "min_clearance_m": float(m.min_clearance[i]),
                         "time_to_berth_s": float(m.t_berth[i]) if st == "berthed" else None,
                         "max_heading_deviation_deg": float(np.degrees(m.max_heading_dev[i])),
                         "berth_position_error_m": float(np.hypot(x.eta[i, 0] - b[0], x.eta[i, 1] - b[1]))})
        ok = sum(r["status"] == "berthed" for r in rows)
        report["scenarios"][name] = {"berthed": ok, "cases": len(rows), "wall_s": wall, "rows": rows}
        print(f"{name}: {ok}/{len(rows)} berthed ({wall:.1f} s for the batch)", flush=True)
        for c, r in zip(cases, rows):
            print(f"   current {c[0]:.1f} m/s → {c[1]:5.1f}°, wind {c[2]:4.1f} m/s from {c[3]:5.1f}°: {r['status']:8s} "
                  f"clearance {r['min_clearance_m']:7.1f} m, berth t {r['time_to_berth_s'] or float('nan'):6.0f} s, "
                  f"max |ψ−ψ_d| {r['max_heading_deviation_deg']:.2f}°")
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
