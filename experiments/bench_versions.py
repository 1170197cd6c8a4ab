"""The mission step of two versions of berthjax side by side in one process.

Exports ``berthjax/`` at a git revision (default: ca14ff2, before the CPU work of issue 7) as the
package ``berthjax_base`` into a temporary directory, imports it beside the working tree's
``berthjax``, compiles :func:`berthjax.bench.bench_mission` of each on its own copy of the
benchmark world (the shipped port with 16 obstacles), and times them interleaved — old, new,
old, new — so the ratio is measured under the same load (these machines are shared).
Vessel-steps/s are medians over the repeats; the ratio is new / old per configuration.

    python experiments/bench_versions.py [--base ca14ff2] [--repeats 3] [--rounds 2] [--out experiments/out/bench_versions.json]

``--rounds`` rounds of (base, new) per configuration, each call compiling once and timing
``--repeats`` runs; the ratio is of the medians over the rounds.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def export(rev: str, into: str) -> None:
    """``berthjax/`` at ``rev`` as ``into/berthjax_base`` (relative imports only, so renaming is enough),
    with the ``maps/`` and ``scenarios/`` of the same revision beside it (where that package looks for
    them): today's scenario files may hold tables an older reader refuses."""
    tar = subprocess.run(["git", "-C", ROOT, "archive", rev, "berthjax", "maps", "scenarios"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", into], input=tar, check=True)
    os.rename(os.path.join(into, "berthjax"), os.path.join(into, "berthjax_base"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="ca14ff2")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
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
    versions = (("base", old_bench, old_bench.bench_world(16)), ("new", new_bench, new_bench.bench_world(16)))
    configs = [(1, 2000, 8, None, 1), (1024, 100, 32, mesh, 1), (4096, 40, 32, mesh, 1), (4096, 40, 256, mesh, 1)]
    if "guidance_every" in inspect.signature(old_bench.bench_mission).parameters:  # multi-rate guidance in both
        configs.append((4096, 40, 256, mesh, 10))
    rows = []
    for batch, steps, block, m, ge in configs:
        rates = {name: [] for name, _, _ in versions}
        kw = {} if ge == 1 else {"guidance_every": ge}
        for _ in range(args.rounds):  # rounds of (base, new): each call compiles once and times `repeats` runs
            for name, mod, prep in versions:
                r = mod.bench_mission(prep, batch, steps, args.repeats, block=block, mesh=m, **kw)
                rates[name].append(r["vessel_steps_per_s"])
        row = {"batch": batch, "steps": steps, "block": block, "guidance_every": ge, "devices": 1 if m is None else int(m.devices.size),
               **{f"{k}_vessel_steps_per_s": statistics.median(v) for k, v in rates.items()},
               **{f"{k}_runs": v for k, v in rates.items()}}
        row["speedup"] = row["new_vessel_steps_per_s"] / row["base_vessel_steps_per_s"]
        rows.append(row)
        print(f"batch {batch:5d} block {block:4d} guidance every {ge:2d} devices {row['devices']}: base {row['base_vessel_steps_per_s'] / 1e3:7.1f} k/s, "
              f"new {row['new_vessel_steps_per_s'] / 1e3:7.1f} k/s, x{row['speedup']:.2f}", flush=True)
    mach = new_bench.machine()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"base": args.base, "machine": mach, "rows": rows}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
