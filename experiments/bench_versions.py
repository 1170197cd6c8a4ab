"""The mission step of two versions of berthjax side by side in one process.

Exports ``berthjax/`` at a git revision (default: ca14ff2, before the CPU work of issue 7), with
that revision's ``maps/`` and ``scenarios/``, as the package ``berthjax_base`` into a temporary
directory, imports it beside the working tree's ``berthjax``, and for each configuration compiles
each version's batched mission (``simulate_batch`` as :func:`berthjax.bench.bench_mission` calls it,
on its own copy of the benchmark world: the shipped port with 16 obstacles) once, then times single
runs strictly alternating — base, new, base, new, … ``--runs`` times each — so that both see the
same load (these machines are shared, and their load changes within seconds).  Reported per
version: the median and the fastest run (vessel-steps/s); the ratios new / base of both.  On a
noisy machine the ratio of the fastest runs is the steadier estimate of the cost of the code
(interference only ever slows a run down).

    python experiments/bench_versions.py [--base ca14ff2] [--runs 15] [--allocation same|as-shipped] [--out experiments/out/bench_versions.json]

The benchmark world's scenario asks for the redistributing allocation since 0d16cb9; a base
before that has only scaling, so by default (``--allocation same``) the new version runs the
scaling allocation too — the comparison is then of the code, on the same plant.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def export(rev: str, into: str) -> None:
    """``berthjax/`` at ``rev`` as ``into/berthjax_base`` (relative imports only, so renaming is enough),
    with the ``maps/`` and ``scenarios/`` of the same revision beside it (where that package looks for
    them): today's scenario files may hold tables an older reader refuses."""
    tar = subprocess.run(["git", "-C", ROOT, "archive", rev, "berthjax", "maps", "scenarios"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", into], input=tar, check=True)
    os.rename(os.path.join(into, "berthjax"), os.path.join(into, "berthjax_base"))


def compiled_mission(pkg: str, prep, batch: int, n_steps: int, block: int, mesh, guidance_every: int):
    """One version's batched mission (as its ``bench.bench_mission`` builds it), compiled and run once:
    a function that runs it again and waits for the result."""
    import jax
    import jax.numpy as jnp

    bench = importlib.import_module(pkg + ".bench")
    mission = importlib.import_module(pkg + ".mission")
    world, x0, m0 = bench._mission_inputs(prep, batch)
    params = prep.params.replace(guidance_every=guidance_every)
    f = jax.jit(lambda w, x, m: mission.simulate_batch(prep.ship, w, prep.gains, params, x, m, None, n_steps=n_steps,
                                                       dt=jnp.float32(0.1), block=block, mesh=mesh)[0][0].eta)
    g = f.lower(world, x0, m0).compile()
    jax.block_until_ready(g(world, x0, m0))
    return lambda: jax.block_until_ready(g(world, x0, m0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="ca14ff2")
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--allocation", choices=("same", "as-shipped"), default="same",
                    help="same: the new version on the base's (scaling) allocation where the base has no other; as-shipped: each as its scenario says")
    ap.add_argument("--out", default=os.path.join(ROOT, "experiments", "out", "bench_versions.json"))
    args = ap.parse_args()
    os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={min(os.cpu_count() or 1, 8)}")
    tmp = tempfile.mkdtemp(prefix="berthjax-base-")
    export(args.base, tmp)
    sys.path.insert(0, tmp)
    import berthjax.bench as new_bench
    import berthjax_base.bench as old_bench
    from berthjax.montecarlo import device_mesh

    mesh = device_mesh()
    old_prep, new_prep = old_bench.bench_world(16), new_bench.bench_world(16)
    if args.allocation == "same" and hasattr(new_prep.ship, "allocation") and not hasattr(old_prep.ship, "allocation"):
        # the base has only the scaling allocation; the shipped port now asks for redistribution
        # (more work per saturated step, on purpose: berthjax.allocation) — compare the code on the same plant
        new_prep = dataclasses.replace(new_prep, ship=new_prep.ship.replace(allocation="scale"))
    versions = (("base", "berthjax_base", old_prep), ("new", "berthjax", new_prep))
    configs = [(1, 2000, 8, None, 1), (1024, 100, 32, mesh, 1), (4096, 40, 32, mesh, 1), (4096, 40, 256, mesh, 1)]
    if "guidance_every" in inspect.signature(old_bench.bench_mission).parameters:  # multi-rate guidance in both
        configs.append((4096, 40, 256, mesh, 10))
    rows = []
    for batch, steps, block, m, ge in configs:
        runs = {name: compiled_mission(pkg, prep, batch, steps, block, m, ge) for name, pkg, prep in versions}
        secs = {name: [] for name in runs}
        for _ in range(args.runs):  # strictly alternating single runs
            for name, fn in runs.items():
                t0 = time.perf_counter()
                fn()
                secs[name].append(time.perf_counter() - t0)
        row = {"batch": batch, "steps": steps, "block": block, "guidance_every": ge, "devices": 1 if m is None else int(m.devices.size)}
        for name, ts in secs.items():
            row[f"{name}_vessel_steps_per_s"] = batch * steps / statistics.median(ts)
            row[f"{name}_best_vessel_steps_per_s"] = batch * steps / min(ts)
            row[f"{name}_run_s"] = ts
        row["speedup"] = row["new_vessel_steps_per_s"] / row["base_vessel_steps_per_s"]
        row["speedup_best"] = row["new_best_vessel_steps_per_s"] / row["base_best_vessel_steps_per_s"]
        rows.append(row)
        print(f"batch {batch:5d} block {block:4d} guidance every {ge:2d} devices {row['devices']}: median base "
              f"{row['base_vessel_steps_per_s'] / 1e3:7.1f} k/s, new {row['new_vessel_steps_per_s'] / 1e3:7.1f} k/s, x{row['speedup']:.2f};"
              f" fastest base {row['base_best_vessel_steps_per_s'] / 1e3:7.1f} k/s, new {row['new_best_vessel_steps_per_s'] / 1e3:7.1f} k/s,"
              f" x{row['speedup_best']:.2f}", flush=True)
        del runs
    mach = new_bench.machine()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"base": args.base, "allocation": args.allocation, "machine": mach, "rows": rows}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
