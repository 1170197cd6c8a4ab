"""The ship's turning capability R(u): the steady turning radius at full yaw moment against surge
speed, with thrust allocation — the table ``berthjax.mission.TURN_SPEEDS``/``TURN_RADII`` that the
mission's guidance limits its yaw-rate commands and bend speeds with (``MissionParams.turn_radii``).

One :func:`berthjax.manoeuvres.turning_circle` per speed (speed held by the surge PI, maximum yaw
moment through the allocation, circle fitted to the last half of a 4000 s run), printed beside the
mission's table, and beside the same ship with the redistributing allocation
(``Ship.allocation = "redistribute"``, the capability a scenario's ``[ship] allocation`` gives):

    python experiments/turning_capability.py [--out experiments/out/turning_capability.json]
"""

from __future__ import annotations

import argparse
import json
import os

import berthjax as bj
from berthjax.manoeuvres import turning_circle
from berthjax.capability import REFERENCE_TURN_RADII as TURN_RADII
from berthjax.capability import TURN_SPEEDS


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="experiments/out/turning_capability.json")
    args = ap.parse_args()
    ship = bj.Ship.default()
    redist = ship.replace(allocation="redistribute")
    rows = []
    print("| u [m/s] | R measured [m] | TURN_RADII [m] | R, redistributing [m] |\n|---|---|---|---|")
    for u, r_table in zip(TURN_SPEEDS, TURN_RADII):
        R = 0.0 if u == 0.0 else turning_circle(ship, speed=u)["turning_radius_m"]
        R2 = 0.0 if u == 0.0 else turning_circle(redist, speed=u)["turning_radius_m"]
        rows.append({"speed_m_s": u, "radius_m": R, "mission_table_m": r_table, "radius_redistribute_m": R2})
        print(f"| {u:.1f} | {R:.1f} | {r_table:.1f} | {R2:.1f} |", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(rows, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
