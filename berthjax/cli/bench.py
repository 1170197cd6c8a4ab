"""``berthjax bench``: the benchmark suite (berthjax.bench) → bench.json."""

from __future__ import annotations

import argparse

from .common import _check_count, _check_output, _json_clean, _write_json, _set_cpu_devices

MAX_REPEATS = 100
"""Timed repeats per case at most (the median of 100 is already steady; more only takes longer)."""


def cmd_bench(args: argparse.Namespace) -> int:
    _check_output(args.out, "out")
    _check_count("--repeats", args.repeats, 1, MAX_REPEATS)
    _set_cpu_devices(args.devices)
    import jax

    jax.config.update("jax_enable_compilation_cache", False)  # compile times are measured, not read from a cache
    from ..bench import run_benchmarks

    res = run_benchmarks(repeats=args.repeats, quick=args.quick, log=lambda line: print(line, flush=True))
    t = res["targets"]
    m4 = t['mission_vessel_steps_per_s_at_4096']
    print(f"targets: mission at batch 4096 {m4['blocks_of_256'] / 1e6:.3f} M/s in blocks of 256 ({m4['blocks_of_32'] / 1e6:.3f} "
          f"in blocks of 32, plain vmap {m4['plain_vmap'] / 1e6:.3f}) vs 2 M/s; gradient/forward "
          f"{t['gradient_over_forward']['measured']:.2f} vs 4; compile {t['mission_compile_s']['measured']:.1f} s vs 20 s; "
          f"10,000 × 30 min missions ≈ {t['missions_10000x30min_estimate_s']['measured']:.0f} s vs 180 s")
    if args.out:
        _write_json(args.out, _json_clean(res))
    return 0


def register(sub) -> None:
    """Add ``berthjax bench`` and its flags to the subcommand parsers."""
    b = sub.add_parser("bench", help="benchmarks: plant, full mission step, numpy baseline, gradient cost, compile, profile")
    b.add_argument("--out", help="write bench.json here")
    b.add_argument("--repeats", type=int, default=3, help="timed repeats per case (median; default 3)")
    b.add_argument("--devices", type=int, help="CPU only: split the host into this many JAX devices (default: cores, ≤ 8)")
    b.add_argument("--quick", action="store_true", help="tiny horizons and batches (checks the command, numbers meaningless)")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on stderr")
    b.set_defaults(func=cmd_bench)
