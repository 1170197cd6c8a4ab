"""The seed's calibration: turning circle at 4 m/s with the maximum yaw moment.

Runs four cases side by side and writes a figure and a markdown table:

* default model, with thrust allocation and with ideal actuators;
* "no cap": the same ship with a tunnel thruster that keeps its full side
  force at speed (η_t ≡ 1), with and without allocation — what the turning
  circle would be if the yaw moment at 4 m/s were not capped by the tunnel.

    python experiments/turning_circle.py [--outdir experiments/out]
"""

from __future__ import annotations

import argparse
import json
import os

import jax.numpy as jnp
import numpy as np

import berthjax as bj
from berthjax.manoeuvres import turning_circle


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--outdir", default="experiments/out")
    args = ap.parse_args()
    os.makedirs(args.outdir, exist_ok=True)
    ship = bj.Ship.default()
    nocap = ship.replace(thrusters=ship.thrusters.replace(tun_u_half=jnp.float32(1e6)))
    cases = {
        "default, with TA": (ship, False),
        "default, ideal actuators": (ship, True),
        "no cap (tunnel fully effective), with TA": (nocap, False),
        "no cap (tunnel fully effective), ideal": (nocap, True),
    }
    results = {}
    for name, (s, ideal) in cases.items():
        results[name] = turning_circle(s, ideal=ideal)
        print(f"{name:45s} R = {results[name]['turning_radius_m']:7.0f} m   N = {results[name]['steady_yaw_moment_Nm'] / 1e6:6.1f} MN·m")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7))
    for k, (name, r) in enumerate(results.items()):
        eta = r["trajectory"]["eta"]
        ax.plot(eta[:, 1], eta[:, 0], ls="-" if "TA" in name else "--", color=f"C{k // 2}", lw=1.3,
                label=f"{name}: R = {r['turning_radius_m']:.0f} m")
    th = np.linspace(0, 2 * np.pi, 200)
    ax.plot(1500 + 1500 * np.cos(th), 1500 * np.sin(th), ":", color="k", lw=0.8, label="seed: R = 1500 m")
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Turning circle at 4 m/s, maximum yaw moment, speed held")
    fig.tight_layout()
    png = os.path.join(args.outdir, "turning_circle.png")
    fig.savefig(png, dpi=110)

    lines = ["| case | R (circle fit) [m] | U/r [m] | steady N [MN·m] | drift [deg] |", "|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['turning_radius_m']:.0f} | {r['radius_from_yaw_rate_m']:.0f} | "
                     f"{r['steady_yaw_moment_Nm'] / 1e6:.1f} | {r['drift_angle_deg']:.1f} |")
    md = os.path.join(args.outdir, "turning_circle.md")
    with open(md, "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(args.outdir, "turning_circle.json"), "w") as f:
        json.dump({k: {kk: vv for kk, vv in v.items() if kk != "trajectory"} for k, v in results.items()}, f, indent=2)
    print("\n".join(lines))
    print(f"wrote {png}, {md}")


if __name__ == "__main__":
    main()
