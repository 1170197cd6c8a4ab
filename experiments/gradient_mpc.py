"""The gradient MPC against its sampling version, decision by decision, on one prediction and cost
(:mod:`berthjax.gradient_mpc`).

    python experiments/gradient_mpc.py [--problems 200] [--seed 0] [--repeats 5]

Random decisions on a straight path in open water: the ship at 1–4 m/s, up to 150 m off the path
and 30° off its course, 1–3 circles of 20–80 m radius 500–1500 m ahead within ±200 m of the path.
For each, three solvers on the same J: ``sample`` (the SB-MPC-style grid of constant schedules,
13 offsets × 3 speed factors), ``gradient`` (the shipped solver: 40 Adam steps from 5 starts, the
grid's best among them), ``gradient-only`` (the 4 starts without the grid's best, 100 steps).
Reported: J and the predicted hull clearance of each choice; how often the gradient solvers'
J is below the grid's; the share of decisions whose choice keeps ≥ 20 m; and the wall time of one
batched decision (all problems at once, vmapped; the median of ``--repeats`` after a warm-up), side
by side in one run.  Writes experiments/out/gradient_mpc.json and gradient_mpc.png.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax import gradient_mpc as G
from berthjax.geometry import Circles
from berthjax.land import open_water
from berthjax.path import make_path, straight_path

SPEEDS = np.array([0.5, 1.0, 2.0, 3.0, 4.0, 5.0], np.float32)
RADII = np.array([150.0, 180.0, 300.0, 800.0, 1515.0, 2200.0], np.float32)  # R(u) of the seed's ship, rounded (berthjax.capability)


def draw(rng, n):
    path = make_path(straight_path((0.0, 0.0), 0.0, 6000.0))
    out = []
    for _ in range(n):
        k = rng.integers(1, 4)
        c = np.zeros((3, 3), np.float32)
        c[:, 2] = 1.0
        n0 = rng.uniform(0.0, 500.0)
        e0 = rng.uniform(-150.0, 150.0)
        c[:k, 0] = n0 + rng.uniform(500.0, 1500.0, k)
        c[:k, 1] = rng.uniform(-200.0, 200.0, k)
        c[:k, 2] = rng.uniform(20.0, 80.0, k)
        mask = np.arange(3) < k
        out.append(G.Problem(p0=jnp.asarray([n0, e0], jnp.float32), chi0=jnp.float32(np.radians(rng.uniform(-30, 30))),
                             U0=jnp.float32(rng.uniform(1.0, 4.0)), U_d=jnp.float32(4.0), path=path, idx=jnp.int32(0), land=open_water(),
                             circles=Circles(jnp.asarray(c[:, :2]), jnp.asarray(c[:, 2]), jnp.asarray(mask)), polygons=None,
                             tg_pos=jnp.zeros((0, 2)), tg_vel=jnp.zeros((0, 2)), tg_mask=jnp.zeros((0,), bool),
                             turn_speeds=jnp.asarray(SPEEDS), turn_rates=jnp.asarray(SPEEDS / RADII), L=jnp.float32(294.0),
                             B=jnp.float32(37.9), last_offset=jnp.float32(0.0)))
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--problems", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="experiments/out/gradient_mpc.json")
    a = ap.parse_args(argv)
    if a.problems < 1 or a.repeats < 1:
        ap.error("--problems and --repeats must be whole numbers >= 1")
    p = G.GMPCParams.default()
    q = p.replace(grid_start=False, iterations=100)
    prs = draw(np.random.default_rng(a.seed), a.problems)
    warm = jnp.broadcast_to(G.nominal_theta(p), (a.problems, p.n_knots, 2))
    solvers = {
        "sample": jax.jit(jax.vmap(lambda pr: G.sample_plan(p, pr)[:2])),
        "gradient": jax.jit(jax.vmap(lambda pr, w: G.plan(p, pr, w)[:2])),
        "gradient-only": jax.jit(jax.vmap(lambda pr, w: G.plan(q, pr, w)[:2])),
    }
    clear = jax.jit(jax.vmap(lambda pr, th: G.cost_parts(p, pr, th)["min_clearance"]))
    res = {}
    for name, f in solvers.items():
        args = (prs,) if name == "sample" else (prs, warm)
        th, J = jax.block_until_ready(f(*args))
        times = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(f(*args))
            times.append(time.perf_counter() - t0)
        res[name] = {"J": np.asarray(J), "clearance": np.asarray(clear(prs, th)), "wall_s": float(np.median(times))}
        print(f"{name:14s}: median J {np.median(res[name]['J']):.3f}; ≥ 20 m predicted on {np.mean(res[name]['clearance'] >= 20):.1%}; "
              f"{res[name]['wall_s'] * 1e3 / a.problems:.2f} ms per decision (batch of {a.problems})", flush=True)
    Js = res["sample"]["J"]
    report = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, {jax.default_backend()}",
              "problems": a.problems, "seed": a.seed, "repeats": a.repeats, "solvers": {}}
    for name, r in res.items():
        report["solvers"][name] = {
            "median_J": float(np.median(r["J"])), "mean_J": float(np.mean(r["J"])),
            "below_sample_J": float(np.mean(r["J"] < Js - 1e-6)), "above_sample_J": float(np.mean(r["J"] > Js + 1e-6)),
            "median_J_ratio_to_sample": float(np.median(r["J"] / np.maximum(Js, 1e-9))),
            "clearance_ge_20m": float(np.mean(r["clearance"] >= 20.0)), "clearance_p1_m": float(np.percentile(r["clearance"], 1)),
            "wall_s_batch": r["wall_s"], "ms_per_decision": r["wall_s"] * 1e3 / a.problems}
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    tmp = a.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(report, fh, indent=1)
    os.replace(tmp, a.out)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    for name, mk in (("gradient", "o"), ("gradient-only", "x")):
        ax[0].loglog(Js, res[name]["J"], mk, ms=3, label=name)
    lo, hi = float(min(Js.min(), *(r["J"].min() for r in res.values()))), float(max(Js.max(), *(r["J"].max() for r in res.values())))
    ax[0].plot([lo, hi], [lo, hi], "k-", lw=0.8)
    ax[0].set_xlabel("J of the sampling grid's choice")
    ax[0].set_ylabel("J of the gradient solver's choice")
    ax[0].legend()
    ax[0].set_title("one cost, two solvers (below the line: gradient better)")
    for name in res:
        ax[1].hist(np.clip(res[name]["clearance"], -50, 400), bins=40, histtype="step", label=name)
    ax[1].axvline(20.0, color="k", lw=0.8)
    ax[1].set_xlabel("predicted hull clearance of the choice (m, clipped)")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(a.out.replace(".json", ".png"), dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
