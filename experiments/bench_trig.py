"""Cost per element of the elementary functions inside a scanned, vmapped step on XLA:CPU:
``jax.numpy``'s sin, cos, arctan2 against :mod:`berthjax.trig`'s, with exp, tanh, sqrt and a
division for scale.  Each function is applied 20 times per step to a (256,) carry over 2,000
steps of ``lax.scan`` (the shape of a block of missions); the rows are medians of 5, timed
interleaved, in ns per element and call.  Writes ``experiments/out/bench_trig.json``.

    python experiments/bench_trig.py
"""

from __future__ import annotations

import json
import os
import statistics
import time

import jax
import jax.numpy as jnp

from berthjax import trig
from berthjax.bench import machine

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
B, STEPS, CALLS = 256, 2000, 20

FUNCTIONS = {
    "jnp.sin": lambda c, i: jnp.sin(c + i), "trig.sin": lambda c, i: trig.sin(c + i),
    "jnp.cos": lambda c, i: jnp.cos(c + i), "trig.cos": lambda c, i: trig.cos(c + i),
    "jnp.arctan2": lambda c, i: jnp.arctan2(c + i, 1.3), "trig.atan2": lambda c, i: trig.atan2(c + i, jnp.float32(1.3)),
    "jnp.exp": lambda c, i: jnp.exp(-c - i), "jnp.tanh": lambda c, i: jnp.tanh(c + i),
    "jnp.sqrt": lambda c, i: jnp.sqrt(c + i), "division": lambda c, i: 1.0 / (c + i),
}


def compiled(fn):
    def run(x):
        def body(c, _):
            return sum(fn(c, float(i)) for i in range(CALLS)) * (1.0 / CALLS), None

        return jax.lax.scan(body, x, None, length=STEPS)[0]

    x = jnp.linspace(0.1, 1.0, B, dtype=jnp.float32)
    return jax.jit(run).lower(x).compile(), x


def main() -> None:
    progs = {name: compiled(fn) for name, fn in FUNCTIONS.items()}
    times = {name: [] for name in progs}
    for _ in range(5):
        for name, (c, x) in progs.items():
            jax.block_until_ready(c(x))
            t0 = time.perf_counter()
            jax.block_until_ready(c(x))
            times[name].append(time.perf_counter() - t0)
    rows = [{"function": name, "ns_per_element": statistics.median(t) / (STEPS * B * CALLS) * 1e9} for name, t in times.items()]
    for r in rows:
        print(f"{r['function']:12s} {r['ns_per_element']:7.2f} ns per element")
    out = os.path.join(ROOT, "experiments", "out", "bench_trig.json")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as f:
        json.dump({"machine": machine(), "batch": B, "steps": STEPS, "calls_per_step": CALLS, "rows": rows}, f, indent=2)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
