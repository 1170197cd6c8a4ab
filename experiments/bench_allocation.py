"""What the redistributing thrust allocation costs: vessel-steps/s of the plant and of the full
mission step with ``Ship.allocation = "scale"`` (the default) and ``"redistribute"``
(:func:`berthjax.allocation.redistribute`), compiled in one process and timed interleaved
(medians over repeats; this machine is shared and noisy, so only the side-by-side ratio means much).

    python experiments/bench_allocation.py [--batch 1024] [--steps 2000] [--repeats 3]
        [--out experiments/out/bench_allocation.json]

The mission step is :func:`berthjax.bench.bench_world`'s demo with 16 obstacles, every mission its
own weather, blocks of 32 (as ``berthjax bench`` times it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax.bench import _mission_inputs, bench_world, machine
from berthjax.environment import Environment
from berthjax.mission import simulate_batch
from berthjax.simulate import PlantState, rollout

MODES = ("scale", "redistribute")


def _plant_program(ship, batch: int, n_steps: int):
    env = Environment.from_degrees(0.2, 45.0, 8.0, 200.0)
    k = np.arange(batch)
    x0 = jax.vmap(lambda h, s: PlantState.initial(heading=h, speed=s))(
        jnp.asarray((k * 0.37) % 6.28 - 3.14, jnp.float32), jnp.asarray(1.0 + (k % 7) * 0.5, jnp.float32))

    def command(t, x):  # hard turns at speed: the tunnel saturates, the case the modes differ in
        return jnp.stack([1.5e6 * jnp.cos(0.01 * t), 3e5 * jnp.sin(0.013 * t), 2e8 * jnp.sin(0.005 * t + x.eta[2])])

    def one(x):
        return rollout(ship, x, lambda t, x_, c, rep: (command(t, x_), c), jnp.float32(0.0), n_steps, env, record=False)[0].eta

    return jax.jit(jax.vmap(one)), (x0,)


def _mission_program(prep, ship, batch: int, n_steps: int):
    world, x0, m0 = _mission_inputs(prep, batch)
    f = jax.jit(lambda w, x, m: simulate_batch(ship, w, prep.gains, prep.params, x, m, None, n_steps=n_steps,
                                               dt=jnp.float32(0.1), block=32)[0][0].eta)
    return f, (world, x0, m0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "bench_allocation.json"))
    a = ap.parse_args(argv)
    prep = bench_world(16)
    rows = []
    for what, build in (("plant", lambda s: _plant_program(s, a.batch, a.steps)),
                        ("mission step", lambda s: _mission_program(prep, s, a.batch, a.steps))):
        progs = {}
        for mode in MODES:
            f, args = build(prep.ship.replace(allocation=mode))
            t0 = time.perf_counter()
            g = f.lower(*args).compile()
            progs[mode] = (g, args, time.perf_counter() - t0)
            jax.block_until_ready(g(*args))
        times = {m: [] for m in MODES}
        for _ in range(a.repeats):  # interleaved
            for mode in MODES:
                g, args, _ = progs[mode]
                t0 = time.perf_counter()
                jax.block_until_ready(g(*args))
                times[mode].append(time.perf_counter() - t0)
        med = {m: statistics.median(times[m]) for m in MODES}
        for mode in MODES:
            rows.append({"what": what, "allocation": mode, "batch": a.batch, "steps": a.steps, "seconds": med[mode],
                         "compile_s": progs[mode][2], "vessel_steps_per_s": a.batch * a.steps / med[mode]})
        print(f"{what}: scale {a.batch * a.steps / med['scale'] / 1e3:.0f} k/s, redistribute "
              f"{a.batch * a.steps / med['redistribute'] / 1e3:.0f} k/s; cost ratio {med['redistribute'] / med['scale']:.2f} "
              f"(compile {progs['scale'][2]:.1f} s / {progs['redistribute'][2]:.1f} s)", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump({"machine": machine(), "rows": rows}, f, indent=2)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
