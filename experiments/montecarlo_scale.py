"""Monte-Carlo at scale: peak memory stays bounded by the chunk, not by the number of samples.

Runs ``berthjax montecarlo`` (as a subprocess, so its peak RSS is its own) on the shipped demo
harbour with a short horizon, for 1,000 and for 100,000 samples with the same chunk, and
reports runtime, vessel-steps/s and peak RSS of each side by side.  The horizon is short (the
point is memory: what grows with the number of samples is only the per-sample outcome arrays);
full-length throughput is in ``berthjax bench`` and in the demo study of the README.

    python experiments/montecarlo_scale.py [--samples 1000 100000] [--duration 2] [--chunk 1024]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile


def run(samples: int, duration: float, chunk: int, block: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "mc.json")
        cmd = ["/usr/bin/time", "-v", sys.executable, "-m", "berthjax.cli", "montecarlo", "demo", "--samples", str(samples),
               "--duration", str(duration), "--chunk", str(chunk), "--block", str(block), "--worst", "0", "--out", out]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(p.stderr[-2000:])
        res = json.load(open(out))
    rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", p.stderr).group(1)
    return {"samples": samples, "duration_s": duration, "chunk": chunk, "block": block, "runtime_s": res["runtime_s"],
            "vessel_steps_per_s": res["vessel_steps_per_s"], "peak_rss_gb": rss_kb / 1e6, "process_wall": wall,
            "success_rate": res["success_rate"], "devices": res["devices"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, nargs="+", default=[1000, 100000])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--chunk", type=int, default=1024)
    ap.add_argument("--block", type=int, default=32)
    ap.add_argument("--out", default="experiments/out/montecarlo_scale.json")
    args = ap.parse_args()
    rows = []
    for n in args.samples:
        r = run(n, args.duration, args.chunk, args.block)
        rows.append(r)
        print(f"{n:7d} samples × {args.duration:.0f} s: {r['runtime_s']:.1f} s in the study ({r['process_wall']} process), "
              f"{r['vessel_steps_per_s'] / 1e3:.1f} k vessel-steps/s, peak RSS {r['peak_rss_gb']:.2f} GB", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(rows, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
