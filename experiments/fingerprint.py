"""Every shipped number at once, for refactoring: the result metrics of each built-in scenario
(chapter 8, encounters, Imazu; with and without thrust allocation) and of each shipped mission
scenario, as one JSON, and the comparison of two such files (exactly equal, within float32
rounding, or different) — so a change that should move nothing can show that it moved nothing.

    python experiments/fingerprint.py --out before.json [--only pf-,vpm-,dp-] [--no-missions] [--allocation scale]
    python experiments/fingerprint.py --compare before.json after.json

For an earlier revision, install it into a virtual environment of its own
(``git worktree add /tmp/old REV && python -m venv /tmp/venv-old && /tmp/venv-old/bin/pip install /tmp/old``)
and run its own copy of this script there: with an editable install of the working tree in the
environment, its import finder comes before ``PYTHONPATH``, so pointing ``PYTHONPATH`` at the old
tree silently runs the new code.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time


def _scalars(res: dict) -> dict:
    out = {}
    for k, v in res.items():
        if k == "trajectory" or k.endswith("wall_time_s") or k in ("runtime_s", "wall_s", "plan_s", "compile_s", "replan_s"):  # timings
            continue
        if isinstance(v, (bool, int, float, str)) or v is None:
            out[k] = v
        elif isinstance(v, dict):
            out[k] = _scalars(v)
        elif isinstance(v, (list, tuple)) and all(isinstance(x, (bool, int, float, str)) or x is None for x in v):
            out[k] = list(v)
    return out


def collect(only: list[str] | None, missions: bool, allocation: str | None = None) -> dict:
    from berthjax.scenarios import SCENARIOS, run_scenario

    out = {}
    for name in SCENARIOS:
        if only and not name.startswith(tuple(only)):
            continue
        for ideal in (False, True):
            key = f"{name}{' --no-ta' if ideal else ''}"
            t0 = time.perf_counter()
            out[key] = _scalars(run_scenario(name, ideal=ideal))
            print(f"{key:32s} {out[key].get('status')}  ({time.perf_counter() - t0:.1f} s)", flush=True)
    if missions:
        from berthjax.runner import prepare, run_mission
        from berthjax.scenario_file import load_scenario, shipped_scenarios

        for name, path in shipped_scenarios().items():
            if only and not name.startswith(tuple(only)):
                continue
            t0 = time.perf_counter()
            spec = load_scenario(path)
            if allocation is not None:  # the shipped missions flown with another allocation (their own by default)
                spec.allocation = allocation
            out[f"mission {name}"] = _scalars(run_mission(prepare(spec)))
            print(f"mission {name:24s} {out[f'mission {name}'].get('status')}  ({time.perf_counter() - t0:.1f} s)", flush=True)
    return out


def _close(a, b) -> str:
    """'equal', 'rounding' (float32-level: 1e-5 relative or 1e-4 absolute) or 'DIFFERENT'."""
    if a == b:
        return "equal"
    if isinstance(a, float) and isinstance(b, float) and math.isfinite(a) and math.isfinite(b):
        return "rounding" if abs(a - b) <= max(1e-4, 1e-5 * max(abs(a), abs(b))) else "DIFFERENT"
    return "DIFFERENT"


def compare(a: dict, b: dict) -> dict:
    counts = {"equal": 0, "rounding": 0, "DIFFERENT": 0, "missing": 0}
    rows = []

    def walk(pa, x, y):
        if isinstance(x, dict) and isinstance(y, dict):
            for k in sorted(set(x) | set(y)):
                if k not in x or k not in y:
                    counts["missing"] += 1
                    rows.append(f"{pa}.{k}: only in {'before' if k in x else 'after'}")
                else:
                    walk(f"{pa}.{k}", x[k], y[k])
            return
        if isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
            for i, (u, v) in enumerate(zip(x, y)):
                walk(f"{pa}[{i}]", u, v)
            return
        c = _close(x, y)
        counts[c] += 1
        if c != "equal":
            rows.append(f"{pa}: {x!r} -> {y!r} ({c})")

    walk("", a, b)
    return {"counts": counts, "changes": rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--only", help="comma-separated name prefixes (e.g. pf-,vpm-,dp-,demo)")
    ap.add_argument("--no-missions", action="store_true", help="leave out the shipped mission scenarios")
    ap.add_argument("--allocation", choices=("scale", "redistribute"),
                    help="fly the shipped missions with this thrust allocation (default: each scenario's own)")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    a = ap.parse_args()
    if a.compare:
        with open(a.compare[0]) as f, open(a.compare[1]) as g:
            r = compare(json.load(f), json.load(g))
        print("\n".join(r["changes"]) or "no change")
        print(r["counts"])
        return
    res = collect(a.only.split(",") if a.only else None, not a.no_missions, a.allocation)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
