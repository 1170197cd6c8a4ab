"""The detour round a single unforeseen obstacle on a straight leg: the largest cross-track deviation
of the ship's track from its planned route, against the harbour-avoidance target r + B + 150 m.

    python experiments/detour.py [--radii 20,40,60,80] [--offsets -40,0,40] [--weather calm,weather] [--out F.json]

A straight channel 1,300 m wide and 6 km long (land either side; the berth on its east bank at the
far end): the route planned before the mission is one straight leg from the start to the approach.
One circular obstacle of radius r is put on that leg 2.5 km from the start (the sensor sees it
1.5 km ahead, after ~1 km), its centre ``offset`` m to the side of the route (+ = east); every
(r, offset) is one mission, all flown as one batch through the mission's default avoidance (the
re-planner, :func:`berthjax.replan.run_batch`: re-plan round what the sensor saw, check ahead,
slow or stop), thrust allocation on, calm and in 0.3 m/s current + 10 m/s wind
(``mission_obstacles.WEATHER``).  The deviation is the track's largest distance from the planned
route before it comes within 300 m of P_b^i (``mission_obstacles._detours``), the clearance the
hull's smallest distance to the obstacle.

Writes experiments/out/detour.json: per weather and mission r, offset, outcome, deviation, target,
clearance, re-plans; and prints a table.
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mission_obstacles as MO  # noqa: E402  (the same field worlds, weather and measures as the random fields)

from berthjax import mission as M  # noqa: E402
from berthjax.maps import HarbourMap, Pose  # noqa: E402
from berthjax.obstacle_fields import ObstacleField  # noqa: E402
from berthjax.planner import PlannerOptions  # noqa: E402
from berthjax.replan import run_batch  # noqa: E402
from berthjax.runner import batch_world, expand, prepare  # noqa: E402
from berthjax.scenario_file import MissionSpec  # noqa: E402

RES = 10.0
LENGTH, WEST, EAST = 6000.0, 100.0, 1400.0
AHEAD = 2500.0  # the obstacle's distance along the leg from the start (m)


def straight_channel() -> HarbourMap:
    """Open water between east = WEST and east = EAST (m), land either side; start at the south end
    on the centre line heading north at 4 m/s, the berth on the east bank 600 m short of the north end."""
    H, W = int(LENGTH / RES), int((EAST + WEST) / RES)
    free = np.zeros((H, W), bool)
    cols = (np.arange(W) + 0.5) * RES
    free[:, (cols > WEST) & (cols < EAST)] = True
    return HarbourMap(free, RES, (0.0, 0.0), Pose(300.0, 750.0, 0.0, 4.0), Pose(LENGTH - 600.0, EAST - 20.0, 0.0, 0.0),
                      name="straight channel")


def on_leg(route: np.ndarray, s: float, offset: float) -> tuple[float, float]:
    """The point ``s`` m along the polyline ``route`` (M, 2), moved ``offset`` m to its right (east for a north-going leg)."""
    seg = np.diff(route, axis=0)
    ls = np.hypot(seg[:, 0], seg[:, 1])
    k = int(np.searchsorted(np.cumsum(ls), s))
    k = min(k, len(seg) - 1)
    t = (s - (np.cumsum(ls)[k] - ls[k])) / ls[k]
    p = route[k] + t * seg[k]
    d = seg[k] / ls[k]
    right = np.array([-d[1], d[0]])  # NED: a right turn of the direction (n, e) is (−e, n)
    return float(p[0] + offset * right[0]), float(p[1] + offset * right[1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radii", default="20,40,60,80")
    ap.add_argument("--offsets", default="-40,0,40")
    ap.add_argument("--weather", default="calm,weather")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "detour.json"))
    a = ap.parse_args(argv)
    try:
        radii = [float(v) for v in a.radii.split(",")]
        offsets = [float(v) for v in a.offsets.split(",")]
    except ValueError:
        ap.error(f"--radii / --offsets: comma-separated numbers (m), got {a.radii!r} / {a.offsets!r}")
    if not all(5.0 <= r <= 200.0 for r in radii):
        ap.error(f"--radii: each between 5 and 200 m, got {a.radii!r}")
    if not all(abs(o) <= 200.0 for o in offsets):
        ap.error(f"--offsets: each within ±200 m of the route, got {a.offsets!r}")
    weathers = [w for w in a.weather.split(",") if w]
    if not weathers or set(weathers) - set(MO.WEATHER):
        ap.error(f"--weather: a comma-separated list of {', '.join(MO.WEATHER)}, got {a.weather!r}")

    hm = straight_channel()
    spec = MissionSpec(name="detour", duration=4000.0)  # obstacle slots (masked), filled per mission (mission_obstacles.field_world)
    prep = prepare(spec, harbour=hm)
    B = float(prep.ship.vessel.B)
    opts = PlannerOptions.for_map(hm, ship_beam=B)
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    route = np.asarray(prep.plan_points)
    cases = [(r, o) for r in radii for o in offsets]
    fields = [ObstacleField(circles=(on_leg(route, AHEAD, o) + (r,),)) for r, o in cases]
    n = int(round(spec.duration / spec.dt))
    report = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}",
              "channel_m": {"length": LENGTH, "west": WEST, "east": EAST}, "obstacle_along_leg_m": AHEAD, "beam_m": B, "weather": {}}
    print(f"{'weather':8s} {'r':>4s} {'offset':>6s}  {'outcome':9s} {'deviation':>9s} {'target':>7s} {'clearance':>9s}  re-plans")
    for wname in weathers:
        worlds = [MO.field_world(prep.world, f, MO.WEATHER[wname]) for f in fields]
        x0, m0 = expand(prep.x0, len(worlds)), expand(prep.m0, len(worlds))
        t0 = time.perf_counter()
        (_, m, _), recs, log = run_batch(prep.ship, batch_world(worlds), prep.gains, prep.params, x0, m0, n, float(spec.dt), hm, goal, opts,
                                         record=True)
        wall = time.perf_counter() - t0
        m = jax.device_get(m)
        dev = MO._detours(prep, recs)
        clear = MO._obstacle_clearance(prep, worlds, recs)
        rows = []
        for i, (r, o) in enumerate(cases):
            st = M.outcome(int(m.status[i]))
            target = r + B + 150.0
            rows.append({"radius_m": r, "offset_m": o, "status": st, "deviation_m": float(dev[i]), "target_m": target,
                         "met": bool(dev[i] <= target), "obstacle_clearance_m": float(clear[i]), "replans": int(log.replans[i]),
                         "reason": log.reasons[i]})
            print(f"{wname:8s} {r:4.0f} {o:6.0f}  {st:9s} {dev[i]:7.0f} m {target:5.0f} m {clear[i]:7.0f} m  {int(log.replans[i])}")
        met = sum(row["met"] and row["status"] == "berthed" for row in rows)
        report["weather"][wname] = {"wall_s": wall, "berthed_within_target": met, "missions": len(rows), "missions_detail": rows,
                                    "largest_excess_m": max(row["deviation_m"] - row["target_m"] for row in rows)}
        print(f"{wname}: {met}/{len(rows)} berthed with the deviation within r + B + 150 m "
              f"(largest excess {report['weather'][wname]['largest_excess_m']:+.0f} m); {wall:.0f} s", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
