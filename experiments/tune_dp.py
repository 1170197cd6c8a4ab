"""DP heading coupling fixed by gradient: tune, compare with grid and random search at equal wall time,
evaluate on the thesis's two steps and on a held-out set, and plot before/after.

    python experiments/tune_dp.py [--steps 150] [--batch 16] [--seed 0]

Writes experiments/out/dp_tuned.toml (for ``berthjax run ... --gains``), experiments/out/tune_dp.json
and docs/tune_dp.png.  Starting point: the pole-placed gains (ω = 0.05 rad/s) and the thesis's
reference model; baseline for the table: the thesis's Table 8.4 gains.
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

from berthjax.dp import DPGains
from berthjax.environment import Environment
from berthjax.mission import MissionGains
from berthjax.plotting import _plt
from berthjax.reference_model import RefModelParams
from berthjax.scenario_file import gains_to_toml
from berthjax.simulate import Ship
from berthjax.tuning.dp import (DPTuneConfig, dp_loss, dp_rollout, evaluate_steps, grid_search, random_search, sample_batch,
                       theta_from, to_gains, tune_dp)

OUT = os.path.join(os.path.dirname(__file__), "out")
DOCS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    os.makedirs(OUT, exist_ok=True)
    ship = Ship.default()
    theta0 = theta_from(DPGains.pole_placement(ship.vessel, 0.05), RefModelParams.thesis())
    thesis = theta_from(DPGains.thesis_with_ta().replace(Ki=jnp.full(3, 1e-9)), RefModelParams.thesis())

    # --- gradient tuning (iterates kept for the fixed-batch comparison) --------------------------
    iterates = []
    cfg = DPTuneConfig(steps=a.steps, batch=a.batch, seed=a.seed)
    t0 = time.perf_counter()

    def keep(k, loss, rec):
        if k % 10 == 0 or k == 1:
            iterates.append((rec["wall_s"], k, theta_holder[0]))
        print(f"  step {k:4d} loss {loss:.3f} max|ψ−ψ_d| {rec['max_heading_dev_deg']:.3f}° ({rec['wall_s']:.0f} s)", flush=True)

    theta_holder = [theta0]
    theta, history = tune_dp(ship, theta0, cfg, progress=keep, on_step=lambda k, th: theta_holder.__setitem__(0, th))
    wall_adam = time.perf_counter() - t0
    print(f"gradient tuning: {a.steps} steps × {a.batch} rollouts of 600 s in {wall_adam:.0f} s")

    # --- equal-wall-time comparison on one fixed evaluation batch ---------------------------------
    ft, fe = sample_batch(jax.random.PRNGKey(999), a.batch)
    n = 6000
    f = jax.jit(lambda th: dp_loss(th, ship, ft, fe, n)[0])
    adam_trace = [(w, k * a.batch, float(f(th))) for (w, k, th) in iterates]
    best, adam_best = np.inf, []
    for w, r, l in adam_trace:
        best = min(best, l)
        adam_best.append((w, r, best))
    print("grid search …", flush=True)
    grid = grid_search(ship, theta0, ft, fe, n, levels=(0.25, 0.5, 1.0, 2.0, 4.0), budget_s=wall_adam)
    print("random search …", flush=True)
    rnd = random_search(ship, theta0, ft, fe, n, jax.random.PRNGKey(a.seed + 7), spread=1.5, budget_s=wall_adam)
    comparison = {
        "adam": {"wall_s": [x[0] for x in adam_best], "rollouts": [x[1] for x in adam_best], "best_loss": [x[2] for x in adam_best]},
        "grid": {"wall_s": [x[0] for x in grid], "rollouts": [(i + 1) * a.batch for i in range(len(grid))], "best_loss": [x[1] for x in grid]},
        "random": {"wall_s": [x[0] for x in rnd], "rollouts": [(i + 1) * a.batch for i in range(len(rnd))], "best_loss": [x[1] for x in rnd]},
    }
    for k_, v in comparison.items():
        print(f"  {k_:6s}: best fixed-batch loss {v['best_loss'][-1]:.3f} after {v['rollouts'][-1]} rollouts, {v['wall_s'][-1]:.0f} s")

    # --- evaluation ----------------------------------------------------------------------------------
    named_t = jnp.array([[0.0, 100.0, 0.0], [0.0, 100.0, math.radians(10.0)]])
    calm2 = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]).astype(jnp.float32), Environment.calm())
    ht, he = sample_batch(jax.random.PRNGKey(12345), 100)
    ht2, he2 = sample_batch(jax.random.PRNGKey(54321), 100, sway=(30.0, 200.0), heading_deg=(-20.0, 20.0), current=(0.0, 0.5),
                            wind=(0.0, 15.0))
    table = {}
    for name, th in (("thesis Table 8.4", thesis), ("pole placement (start)", theta0), ("tuned", theta)):
        m = evaluate_steps(th, ship, named_t, calm2)
        h = evaluate_steps(th, ship, ht, he)
        h2 = evaluate_steps(th, ship, ht2, he2)
        table[name] = {"named": {k: v.tolist() for k, v in m.items()},
                       "held_out_max": {k: float(np.max(v)) for k, v in h.items()},
                       "held_out_p95": {k: float(np.percentile(v, 95)) for k, v in h.items()},
                       "wider_max": {k: float(np.max(v)) for k, v in h2.items()}}
        print(f"{name}: 0°/10° steps max|ψ−ψ_d| {m['max_heading_dev_deg'][0]:.3f}/{m['max_heading_dev_deg'][1]:.3f}°, "
              f"final {m['final_pos_err_m'][0]:.3f}/{m['final_pos_err_m'][1]:.3f} m, "
              f"{m['final_heading_err_deg'][0]:.3f}/{m['final_heading_err_deg'][1]:.3f}°, "
              f"|v| near {m['max_sway_speed_near_m_s'][0]:.3f}/{m['max_sway_speed_near_m_s'][1]:.3f} m/s, "
              f"settled {m['settling_s'][0]:.0f}/{m['settling_s'][1]:.0f} s; held-out max|ψ−ψ_d| {np.max(h['max_heading_dev_deg']):.3f}°")
    dp, ref = to_gains(theta)
    g = MissionGains.default(ship).replace(dp=dp, ref=ref)
    with open(os.path.join(OUT, "dp_tuned.toml"), "w") as fh:
        fh.write(gains_to_toml(g, f"experiments/tune_dp.py --steps {a.steps} --batch {a.batch} --seed {a.seed}"))
    with open(os.path.join(OUT, "tune_dp.json"), "w") as fh:
        json.dump({"history": history, "comparison": comparison, "table": table, "wall_adam_s": wall_adam}, fh, indent=1)

    # --- figure -------------------------------------------------------------------------------------
    plt = _plt()
    fig, axs = plt.subplots(2, 2, figsize=(13, 8))
    t = np.arange(1, 12001) * 0.1
    for name, th, ls in (("thesis Table 8.4", thesis, ":"), ("pole placement", theta0, "--"), ("tuned", theta, "-")):
        gg, rr = to_gains(th)
        eta, nu, eta_d = jax.device_get(dp_rollout(ship, gg, rr, named_t[1], Environment.calm(), 12000, checkpoint=False))
        axs[0, 0].plot(t, np.degrees((eta[:, 2] - eta_d[:, 2] + np.pi) % (2 * np.pi) - np.pi), ls, label=name)
        axs[0, 1].plot(t, eta[:, 1], ls, label=name)
    axs[0, 0].set_ylabel("ψ − ψ_d [deg] (100 m, 10° step, TA)")
    axs[0, 1].set_ylabel("east [m]")
    for ax in axs[0]:
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axs[1, 0].semilogy([h["step"] for h in history], [math.expm1(h["loss"]) + 1e-6 for h in history], lw=1)
    axs[1, 0].set_xlabel("Adam step")
    axs[1, 0].set_ylabel("batch loss (random batch per step)")
    axs[1, 0].grid(alpha=0.3)
    for k_, v in comparison.items():
        axs[1, 1].step(v["wall_s"], v["best_loss"], where="post", label=f"{k_} ({v['rollouts'][-1]} rollouts)")
    axs[1, 1].set_xlabel("wall time [s] (2 CPU cores)")
    axs[1, 1].set_ylabel("best loss on a fixed batch")
    axs[1, 1].legend(fontsize=8)
    axs[1, 1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(DOCS, "tune_dp.png"), dpi=90)
    return 0


if __name__ == "__main__":
    sys.exit(main())
