"""Benchmark: vessel-steps per second of the plant (hull + thrust allocation + actuators).

Measured side by side in one run:

* JAX, float32, ``vmap`` over the batch inside one ``lax.scan``, on one CPU
  device and with the batch sharded over all host devices (this script asks
  XLA for 2 CPU devices, one per core, before importing jax);
* the same model functions executed by plain numpy, one vessel, a Python
  per-step loop (the reference a MATLAB/Python user would write).

Every vessel gets its own heading, speed and a time-varying command, so no
work can be shared across the batch.  Timings are medians over repeats after
compilation; compile time is reported separately.

    python experiments/bench_plant.py [--repeats 5] [--out experiments/out/bench_plant.json]
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P  # noqa: E402

import berthjax as bj  # noqa: E402


def command(t, x):
    """A per-vessel, time-varying command (surge hold, yaw zig-zag, sway push)."""
    return jnp.stack([
        1.5e5 + 2e4 * jnp.sin(0.01 * t + x.eta[2]),
        5e4 * jnp.sin(0.013 * t),
        1.5e7 * jnp.sin(0.005 * t + x.eta[2]),
    ])


def make_run(ship, env, n_steps):
    def one(x0):
        def ctrl(t, x, c, rep):
            return command(t, x), c

        xf, _, _ = bj.rollout(ship, x0, ctrl, jnp.float32(0.0), n_steps, env, record=False)
        return xf

    return jax.jit(jax.vmap(one))


def initial_batch(batch):
    k = np.arange(batch)
    return jax.vmap(lambda h, s: bj.PlantState.initial(heading=h, speed=s))(
        jnp.asarray((k * 0.37) % 6.28 - 3.14, jnp.float32), jnp.asarray(1.0 + (k % 7) * 0.5, jnp.float32)
    )


def time_it(fn, arg, repeats):
    out = fn(arg)
    jax.block_until_ready(out)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(arg))
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def bench_jax(ship, env, batch, n_steps, repeats, shard):
    x0 = initial_batch(batch)
    devices = jax.devices()
    if shard and len(devices) > 1 and batch % len(devices) == 0:
        sharding = NamedSharding(Mesh(np.array(devices), ("b",)), P("b"))
        x0 = jax.device_put(x0, sharding)
        ndev = len(devices)
    elif shard:
        return None
    else:
        ndev = 1
    run = make_run(ship, env, n_steps)
    t0 = time.perf_counter()
    compiled = run.lower(x0).compile()
    compile_s = time.perf_counter() - t0
    med, out = time_it(compiled, x0, repeats)
    assert np.all(np.isfinite(np.asarray(out.eta)))
    return {"batch": batch, "steps": n_steps, "devices": ndev, "seconds": med, "compile_s": compile_s,
            "vessel_steps_per_s": batch * n_steps / med}


def bench_numpy(ship, env, n_steps, repeats):
    """The numpy per-step loop of ``berthjax bench`` (default ship, the same weather)."""
    from berthjax.bench import bench_numpy as run

    r = run(n_steps, repeats)
    return {k: r[k] for k in ("batch", "steps", "devices", "seconds", "vessel_steps_per_s")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="experiments/out/bench_plant.json")
    args = ap.parse_args()
    ship = bj.Ship.default()
    env = bj.Environment.from_degrees(0.2, 45.0, 8.0, 200.0)
    rows = []
    for batch, steps in ((1, 6000), (1024, 600), (16384, 60)):
        for shard in (False, True):
            r = bench_jax(ship, env, batch, steps, args.repeats, shard)
            if r is not None:
                rows.append(r)
                print(f"jax  batch {batch:6d}  devices {r['devices']}  {r['vessel_steps_per_s'] / 1e6:8.3f} M vessel-steps/s  "
                      f"(compile {r['compile_s']:.1f} s)", flush=True)
    npr = bench_numpy(ship, env, 600, max(3, args.repeats // 2))
    print(f"numpy per-step loop, 1 vessel: {npr['vessel_steps_per_s'] / 1e3:.2f} k vessel-steps/s", flush=True)
    best = max(r["vessel_steps_per_s"] for r in rows if r["batch"] >= 1024)
    info = {
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(), "python": platform.python_version(),
                    "jax": jax.__version__, "devices": [str(d) for d in jax.devices()]},
        "dtype": "float32",
        "jax": rows,
        "numpy_loop": npr,
        "best_batch_ge_1024_vessel_steps_per_s": best,
        "speedup_vs_numpy_loop": best / npr["vessel_steps_per_s"],
    }
    print(f"best at batch >= 1024: {best / 1e6:.2f} M vessel-steps/s = {info['speedup_vs_numpy_loop']:.0f}x the numpy loop")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(info, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
