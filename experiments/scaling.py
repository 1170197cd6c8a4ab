"""Scaling study (issue 24): vessel-steps/s of the plant and of the full mission step — single-rate
and with the guidance at 1 Hz — against batch size, with compile time, peak memory and the
gradient/forward ratio, on whatever backend JAX runs on.  One JSON table and one log-log figure
per backend (``experiments/out/scaling_<platform>.json``, ``docs/scaling_<platform>.png``).

    python experiments/scaling.py [--max-plant 16384] [--max-mission 4096] [--steps 200] [--repeats 3]

Every row goes through the functions of :mod:`berthjax.bench` (the same programs ``berthjax
bench`` times): the plant is ``vmap`` inside one ``lax.scan``, the mission step runs through
:func:`berthjax.mission.simulate_batch` in blocks (of 256, or the batch if smaller) exactly as a
Monte-Carlo study runs it, sharded over all devices.  Peak memory is the device allocator's peak
where it reports one (GPU, TPU: ``Device.memory_stats()``), else the process's peak resident set
(CPU; a running maximum, so it is read as "at most").  Timings are medians over ``--repeats``
after compilation.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def _peak_memory_mb() -> tuple[float, str]:
    import jax

    stats = jax.devices()[0].memory_stats() if hasattr(jax.devices()[0], "memory_stats") else None
    if stats and "peak_bytes_in_use" in stats:
        return stats["peak_bytes_in_use"] / 2**20, "device peak"
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, "process peak RSS"


def _powers(lo: int, hi: int, factor: int = 4) -> list[int]:
    out, b = [], lo
    while b <= hi:
        out.append(b)
        b *= factor
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-plant", type=int, default=16384)
    ap.add_argument("--max-mission", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=200, help="steps per timed rollout (a multiple of 10)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--gradient-steps", type=int, default=600)
    args = ap.parse_args(argv)
    if args.steps % 10 or args.steps < 10:
        ap.error("--steps must be a positive multiple of 10 (the 1 Hz guidance holds 10 steps)")

    import jax

    # as berthjax montecarlo does on a CPU: one JAX device per core (the CPU backend only; GPUs and
    # TPUs are used as they come)
    jax.config.update("jax_num_cpu_devices", min(8, os.cpu_count() or 1))
    from berthjax.bench import bench_gradient, bench_mission, bench_plant, bench_world, machine
    from berthjax.montecarlo import device_mesh

    mach = machine()
    plat = mach["platform"]
    print(f"scaling on {mach['devices']} x {mach['device_kind']} ({plat}), {mach['cpu']}, {mach['cores']} cores, jax {mach['jax']}",
          flush=True)
    rows = []

    def record(row):
        mem, how = _peak_memory_mb()
        row.update(peak_memory_mb=mem, memory=how)
        rows.append(row)
        print(f"  {row['what']:<52s} batch {row['batch']:>7d}  {row['vessel_steps_per_s']:10.3g} vessel-steps/s  "
              f"compile {row.get('compile_s', 0):5.1f} s  {how} {mem:7.0f} MB", flush=True)

    n_dev = len(jax.devices())
    for b in _powers(max(1, n_dev), args.max_plant):
        record(bench_plant(b, args.steps, args.repeats))
    prep = bench_world(16)
    mesh = device_mesh()
    for b in _powers(max(8, n_dev), args.max_mission):
        blk = min(256, max(1, b // n_dev))
        for g in (1, 10):
            record(bench_mission(prep, b, args.steps, args.repeats, block=blk, mesh=mesh, guidance_every=g))
    grads = bench_gradient(args.gradient_steps, 8, args.repeats)
    for r in grads:
        print(f"  {r['what']}: {r['ratio']:.2f} x forward (batch {r['batch']}, {r['steps']} steps)", flush=True)

    out_dir = os.path.join(HERE, "out")
    os.makedirs(out_dir, exist_ok=True)
    table = {"machine": mach, "steps": args.steps, "repeats": args.repeats, "rows": rows, "gradient": grads,
             "when": time.strftime("%Y-%m-%d %H:%M:%S")}
    path = os.path.join(out_dir, f"scaling_{plat}.json")
    with open(path, "w") as f:
        json.dump(table, f, indent=1)
    fig = os.path.join(HERE, "..", "docs", f"scaling_{plat}.png")
    _figure(table, fig)
    print(f"wrote {path} and {os.path.normpath(fig)}")
    return 0


def _figure(table: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = table["machine"]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    series: dict = {}
    for r in table["rows"]:
        key = "plant + allocation" if r["what"].startswith("plant") else (
            "mission step, guidance at 1 Hz" if r.get("guidance_every", 1) > 1 else "mission step, single-rate")
        series.setdefault(key, []).append(r)
    for key, rs in series.items():
        b = [r["batch"] for r in rs]
        ax.loglog(b, [r["vessel_steps_per_s"] for r in rs], "o-", label=key)
        ax2.semilogx(b, [r["compile_s"] for r in rs], "o-", label=key)
    ax.set_xlabel("batch (vessels side by side)")
    ax.set_ylabel("vessel-steps / s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax2.set_xlabel("batch")
    ax2.set_ylabel("compile time (s)")
    ax2.grid(True, which="both", alpha=0.3)
    g = ", ".join(f"{r['ratio']:.1f}x" for r in table["gradient"])
    fig.suptitle(f"berthjax scaling on {m['devices']} x {m['device_kind']} ({m['platform']}, {m['cores']} cores, jax {m['jax']}); "
                 f"gradient/forward {g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
