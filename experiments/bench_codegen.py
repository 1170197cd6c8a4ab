"""XLA:CPU's loop emitters against its MLIR fusion emitters (berthjax.xla_cpu), side by side.

Each configuration runs in a fresh process of its own (XLA reads its flags once per process), the
two strictly alternating, ``--rounds`` times; every process compiles with the persistent cache off
and times the mission step of ``berthjax bench`` (the demo with 16 obstacles) at the batch shapes
the CLI and the Monte-Carlo study use, and, unless ``--no-gradients``, the gradients of
``berthjax bench``.  Medians over the rounds, and their ratio, in ``--out``.

    python experiments/bench_codegen.py [--rounds 2] [--no-gradients] [--out experiments/out/bench_codegen.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

MISSION_CASES = ((1, 2000, 8, 1), (1024, 100, 32, 1), (4096, 40, 256, 1), (4096, 40, 256, 10))
CONFIGS = {"loop": {}, "fusion": {"BERTHJAX_XLA_CPU": "fusion"}}


def worker(gradients: bool) -> dict:
    os.environ["BERTHJAX_CACHE_DIR"] = "none"
    from berthjax import bench
    from berthjax.batching import device_mesh
    from berthjax.xla_cpu import in_effect

    import jax

    jax.config.update("jax_enable_compilation_cache", False)
    prep = bench.bench_world(16)
    mesh = device_mesh()
    rows = {}
    for batch, steps, block, ge in MISSION_CASES:
        r = bench.bench_mission(prep, batch, steps, 3, block=block, mesh=mesh if batch >= 64 else None, guidance_every=ge)
        key = f"mission batch {batch}, blocks of {block}" + (f", guidance every {ge}" if ge > 1 else "")
        rows[key] = {"vessel_steps_per_s": r["vessel_steps_per_s"], "compile_s": r["compile_s"]}
    if gradients:
        for g in bench.bench_gradient(2000, 8, 3, prep=prep):
            rows[g["what"]] = {"forward_s": g["forward_s"], "value_and_grad_s": g["value_and_grad_s"], "compile_s": g.get("compile_s")}
    return {"loop_emitters": in_effect(), "machine": bench.machine(), "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--no-gradients", action="store_true")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "bench_codegen.json"))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(not args.no_gradients)))
        return
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    runs = {name: [] for name in CONFIGS}
    for k in range(args.rounds):
        for name, extra in CONFIGS.items():
            env = {key: v for key, v in os.environ.items() if key not in ("XLA_FLAGS", "BERTHJAX_XLA_CPU")}
            env.update(extra)
            cmd = [sys.executable, __file__, "--worker"] + (["--no-gradients"] if args.no_gradients else [])
            p = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
            if p.returncode != 0:
                sys.exit(f"bench_codegen: the {name} worker failed: {p.stderr.strip().splitlines()[-1:]}")
            res = json.loads(p.stdout.strip().splitlines()[-1])
            assert res["loop_emitters"] == (name == "loop"), res["loop_emitters"]
            runs[name].append(res)
            print(f"round {k + 1} {name}: " + "; ".join(f"{w}: " + ", ".join(f"{q} {v:.4g}" for q, v in r.items() if v is not None)
                                                     for w, r in res["rows"].items()), flush=True)
    summary = {}
    for what in runs["loop"][0]["rows"]:
        summary[what] = {}
        for q in runs["loop"][0]["rows"][what]:
            med = {n: statistics.median(r["rows"][what][q] for r in runs[n]) for n in CONFIGS if runs[n][0]["rows"][what][q] is not None}
            if len(med) == 2:
                summary[what][q] = {"loop": med["loop"], "fusion": med["fusion"], "loop_over_fusion": med["loop"] / med["fusion"]}
    out = {"rounds": args.rounds, "machine": runs["loop"][0]["machine"], "median": summary, "runs": runs}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    for what, r in summary.items():
        print(f"{what}: " + "; ".join(f"{q} loop {v['loop']:.4g} / fusion {v['fusion']:.4g} = {v['loop_over_fusion']:.2f}" for q, v in r.items()))


if __name__ == "__main__":
    main()
