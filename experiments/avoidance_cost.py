"""What the gradient MPC costs against the mission's VPM, side by side in one process.

    python experiments/avoidance_cost.py [--batch 64] [--steps 3000] [--repeats 5]

On ``berthjax bench``'s mission (the shipped demo with its obstacles topped up to 16 circles, every
mission its own weather): the scanned mission step with ``avoidance = "harbour"`` (the VPM, the
default underneath the re-planner) and with ``"gmpc"`` (the MPC's held decision in command), and
one decision of the gradient MPC and of its sampling version for the whole batch
(:func:`berthjax.mission.mpc.decide`; the demo's 30 s decision period = 300 steps).  Medians of
``--repeats`` after compilation, one after the other in the same process.  Writes
experiments/out/avoidance_cost.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

import jax
import jax.numpy as jnp
import numpy as np

from berthjax import gradient_mpc as G
from berthjax import mission as M
from berthjax.bench import _mission_inputs, _time as _median, bench_world
from berthjax.mission.mpc import decide


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="experiments/out/avoidance_cost.json")
    a = ap.parse_args(argv)
    if a.batch < 1 or a.steps < 1 or a.repeats < 1:
        ap.error("--batch, --steps and --repeats must be whole numbers >= 1")
    prep = bench_world(16)
    world, x0, m0 = _mission_inputs(prep, a.batch)
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, {jax.default_backend()}",
           "batch": a.batch, "steps": a.steps, "repeats": a.repeats}
    step_s = {}
    for av in ("harbour", "gmpc"):
        gains = prep.gains.replace(avoidance=av)
        m = m0
        if av == "gmpc":  # the MPC in command, holding a 20° offset at 0.8 of cruise speed
            m = m0.replace(mpc=M.MPCCommand(jnp.full((a.batch,), np.radians(20.0), jnp.float32), jnp.full((a.batch,), 0.8, jnp.float32),
                                            jnp.ones((a.batch,), bool)))
        f = jax.jit(lambda w, x, mm, g=gains: M.simulate_batch(prep.ship, w, g, prep.params, x, mm, None, n_steps=a.steps,
                                                                 dt=jnp.float32(0.1))[0][0].eta)
        step_s[av] = _median(lambda: f(world, x0, m), a.repeats) / (a.batch * a.steps)
        print(f"mission step, avoidance = {av!r}: {step_s[av] * 1e6:.2f} µs per mission-step", flush=True)
    p = G.GMPCParams.default(float(prep.ship.vessel.L), float(prep.gains.los.delta))
    gains = prep.gains.replace(avoidance="gmpc")
    mg = m0.replace(mpc=jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (a.batch,) + v.shape), M.MPCCommand.idle()))
    warm = jnp.broadcast_to(G.nominal_theta(p), (a.batch, p.n_knots, 2))
    kc = jnp.ones(world.circles.mask.shape, bool)
    kp = jnp.ones(world.polygons.mask.shape, bool)
    dec_s = {}
    for method in ("gradient", "sample"):
        dec_s[method] = _median(lambda mt=method: decide(prep.ship, world, prep.params, p, x0, mg, warm, kc, kp, jnp.float32(0.0),
                                                         method=mt)[0].offset, a.repeats) / a.batch
        print(f"one decision ({method}): {dec_s[method] * 1e3:.2f} ms per mission", flush=True)
    per = 300  # steps per decision at the demo's dt and the 30 s period
    out["step_us"] = {k: v * 1e6 for k, v in step_s.items()}
    out["step_ratio_gmpc_to_harbour"] = step_s["gmpc"] / step_s["harbour"]
    out["decision_ms_per_mission"] = {k: v * 1e3 for k, v in dec_s.items()}
    out["amortised_ratio_to_harbour"] = {k: (step_s["gmpc"] + v / per) / step_s["harbour"] for k, v in dec_s.items()}
    print(f"step ratio gmpc / harbour ×{out['step_ratio_gmpc_to_harbour']:.2f}; with a decision every {per} steps: "
          + ", ".join(f"{k} ×{v:.2f}" for k, v in out["amortised_ratio_to_harbour"].items()))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out + ".tmp", "w") as fh:
        json.dump(out, fh, indent=1)
    os.replace(a.out + ".tmp", a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
