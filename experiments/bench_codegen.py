"""XLA:CPU's loop emitters against its MLIR fusion emitters (berthjax.xla_cpu), side by side in one process.

The same mission program (``berthjax bench``'s: the demo with 16 obstacles) is compiled twice
per case, once with each code generator — chosen per program through ``jax.jit``'s
``compiler_options`` (``xla_cpu_use_fusion_emitters``), so both live in one process — the
compilations alternating (``--compiles`` each, persistent cache off), then the two executables
run strictly alternating (``--repeats`` each).  Medians and their ratios, for the batch shapes
the CLI (one mission, a block of 8) and the Monte-Carlo study (blocks of 32 and of 256, the
guidance at 10 Hz and at 1 Hz) use.  This machine's speed drifts by up to 2× within an hour:
only the ratios of one run mean anything, and separate processes timed one after the other
(what the flag in ``XLA_FLAGS`` would need) disagreed by more than the effect.

    python experiments/bench_codegen.py [--repeats 9] [--compiles 2] [--out experiments/out/bench_codegen.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

CASES = ((1, 1000, 8, 1), (1024, 100, 32, 1), (4096, 40, 256, 1), (4096, 40, 256, 10))
"""(missions, steps, block, guidance_every) per case."""

EMITTERS = {"loop": {"xla_cpu_use_fusion_emitters": False}, "fusion": {"xla_cpu_use_fusion_emitters": True}}


def measure(repeats: int, compiles: int, log=print) -> dict:
    import jax
    import jax.numpy as jnp

    from berthjax import bench
    from berthjax.batching import device_mesh
    from berthjax.mission import simulate_batch

    jax.config.update("jax_enable_compilation_cache", False)
    prep = bench.bench_world(16)
    mesh = device_mesh()
    rows = []
    for batch, steps, block, ge in CASES:
        world, x0, m0 = bench._mission_inputs(prep, batch)
        params = prep.params.replace(guidance_every=ge)
        ms = mesh if batch >= 64 else None

        def final_eta(w, x, m, params=params, steps=steps, block=block, ms=ms):
            return simulate_batch(prep.ship, w, prep.gains, params, x, m, None, n_steps=steps, dt=jnp.float32(0.1), block=block,
                                  mesh=ms)[0][0].eta

        comp = {k: [] for k in EMITTERS}
        exe = {}
        for _ in range(compiles):
            for name, opts in EMITTERS.items():
                lowered = jax.jit(final_eta, compiler_options=opts).lower(world, x0, m0)
                t0 = time.perf_counter()
                exe[name] = lowered.compile()
                comp[name].append(time.perf_counter() - t0)
        run = {k: [] for k in EMITTERS}
        for name in EMITTERS:  # warm up
            jax.block_until_ready(exe[name](world, x0, m0))
        for _ in range(repeats):
            for name in EMITTERS:
                t0 = time.perf_counter()
                jax.block_until_ready(exe[name](world, x0, m0))
                run[name].append(time.perf_counter() - t0)
        r = {k: statistics.median(v) for k, v in run.items()}
        c = {k: statistics.median(v) for k, v in comp.items()}
        row = {"missions": batch, "steps": steps, "block": block, "guidance_every": ge,
               "vessel_steps_per_s": {k: batch * steps / v for k, v in r.items()}, "compile_s": c,
               "loop_speed_over_fusion": r["fusion"] / r["loop"], "loop_compile_over_fusion": c["loop"] / c["fusion"]}
        rows.append(row)
        log(f"{batch:5d} missions, blocks of {block:3d}, guidance every {ge:2d} steps: vessel-steps/s loop "
            f"{row['vessel_steps_per_s']['loop']:.4g} / fusion {row['vessel_steps_per_s']['fusion']:.4g} = ×{row['loop_speed_over_fusion']:.2f}; "
            f"compile loop {c['loop']:.1f} s / fusion {c['fusion']:.1f} s = ×{row['loop_compile_over_fusion']:.2f}")
    return {"machine": bench.machine(), "repeats": repeats, "compiles": compiles, "cases": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--compiles", type=int, default=2)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "bench_codegen.json"))
    args = ap.parse_args()
    if args.repeats < 1 or args.compiles < 1:
        ap.error("--repeats and --compiles must be at least 1")
    res = measure(args.repeats, args.compiles)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
