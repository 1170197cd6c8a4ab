"""Command-line interface: a thin layer over the library.

Every user error (unknown scenario, unwritable output, bad flag) is one line on
stderr and exit status 2; outputs are written atomically (temp file + rename),
so a failed run leaves no half-written file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from typing import Callable

SCENARIOS: dict[str, str] = {
    "turning-circle": "seed §8.2.2: maximum yaw moment at 4 m/s, speed held; reports turning_radius_m (seed: ~1500 m)",
}


class UserError(Exception):
    """An error in what the user asked for: reported in one line, exit status 2."""


def _atomic_write(path: str, writer: Callable[[str], None]) -> None:
    directory = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(directory):
        raise UserError(f"output directory does not exist: {directory}")
    suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".berthjax-", suffix=suffix)
    os.close(fd)
    try:
        writer(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def _check_output(path: str | None, opt: str) -> None:
    """Fail before any work if an output path cannot be written."""
    if path is None:
        return
    if os.path.isdir(path):
        raise UserError(f"--{opt} {path} is a directory, not a file")
    directory = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(directory):
        raise UserError(f"--{opt}: output directory does not exist: {directory}")
    if not os.access(directory, os.W_OK):
        raise UserError(f"--{opt}: output directory is not writable: {directory}")


def _json_clean(obj):
    if isinstance(obj, dict):
        return {k: _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _result_json(metrics: dict) -> dict:
    """The common result.json fields; numbers this run cannot produce are null."""
    base = {
        "status": None,
        "collided": None,
        "min_clearance_m": None,
        "duration_s": None,
        "cross_track_rms_m": None,
        "cross_track_max_m": None,
        "max_heading_deviation_deg": None,
        "berth_position_error_m": None,
        "berth_heading_error_deg": None,
        "time_to_berth_s": None,
        "turning_radius_m": None,
    }
    base.update(metrics)
    return _json_clean(base)


def cmd_run(args: argparse.Namespace) -> int:
    if args.scenario not in SCENARIOS:
        raise UserError(f"unknown scenario '{args.scenario}' (known: {', '.join(sorted(SCENARIOS))})")
    for opt in ("out", "plot"):
        _check_output(getattr(args, opt), opt)
    from .manoeuvres import turning_circle
    from .simulate import Ship

    ship = Ship.default()
    t0 = time.perf_counter()
    res = turning_circle(ship, ideal=args.no_ta)
    wall = time.perf_counter() - t0
    metrics = {k: v for k, v in res.items() if k != "trajectory"}
    metrics["scenario"] = args.scenario
    metrics["collided"] = False
    metrics["wall_time_s"] = wall
    out = _result_json(metrics)
    R = out["turning_radius_m"]
    print(f"turning-circle ({'ideal actuators' if args.no_ta else 'with thrust allocation'}): "
          f"R = {R:.0f} m" if R is not None else "turning-circle: diverged", file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    else:
        _atomic_write(args.out, lambda tmp: open(tmp, "w").write(json.dumps(out, indent=2) + "\n"))
    if args.plot is not None:
        from .plotting import plot_turning_circle

        _atomic_write(args.plot, lambda tmp: plot_turning_circle(res, tmp, float(ship.vessel.L), float(ship.vessel.B)))
    return 0 if out["status"] != "diverged" else 1


def cmd_scenarios(args: argparse.Namespace) -> int:
    for name, desc in SCENARIOS.items():
        print(f"{name:18s} {desc}")
    return 0


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's own convention too)
        raise UserError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="berthjax", description="Differentiable simulator and auto-tuner for automated berthing.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("run", help="run a built-in scenario")
    r.add_argument("scenario", help="scenario name (see 'berthjax scenarios')")
    r.add_argument("--no-ta", action="store_true", help="ideal actuators instead of thrust allocation")
    r.add_argument("--out", help="write result.json here (default: print it)")
    r.add_argument("--plot", help="write a figure (PNG) here")
    r.set_defaults(func=cmd_run)
    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.set_defaults(func=cmd_scenarios)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        return args.func(args)
    except UserError as e:
        print(f"berthjax: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # invalid parameters from the library
        print(f"berthjax: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("berthjax: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
