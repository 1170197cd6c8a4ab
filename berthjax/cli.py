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
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file normal permissions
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
    from .scenarios import SCENARIOS, run_scenario
    from .simulate import Ship

    if args.scenario not in SCENARIOS:
        raise UserError(f"unknown scenario '{args.scenario}' (known: {', '.join(sorted(SCENARIOS))})")
    for opt in ("out", "plot"):
        _check_output(getattr(args, opt), opt)
    ship = Ship.default()
    t0 = time.perf_counter()
    res = run_scenario(args.scenario, ideal=args.no_ta)
    wall = time.perf_counter() - t0
    metrics = {k: v for k, v in res.items() if k != "trajectory"}
    metrics["wall_time_s"] = wall
    out = _result_json(metrics)
    mode = "ideal actuators" if args.no_ta else "with thrust allocation"
    summary = ", ".join(f"{k} = {out[k]:.3g}" for k in ("turning_radius_m", "max_heading_deviation_deg",
                        "berth_position_error_m", "berth_heading_error_deg", "time_to_berth_s", "cross_track_rms_m",
                        "cross_track_steady_m", "min_clearance_m") if out.get(k) is not None)
    print(f"{args.scenario} ({mode}): {out['status']}; {summary}", file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    else:
        _atomic_write(args.out, lambda tmp: open(tmp, "w").write(json.dumps(out, indent=2) + "\n"))
    if args.plot is not None:
        from . import plotting

        L, B = float(ship.vessel.L), float(ship.vessel.B)
        if args.scenario == "turning-circle":
            _atomic_write(args.plot, lambda tmp: plotting.plot_turning_circle(res, tmp, L, B))
        elif args.scenario.startswith(("pf-", "vpm-")):
            _atomic_write(args.plot, lambda tmp: plotting.plot_path_following(res, tmp, L, B, title=f"{args.scenario}, {mode}"))
        else:
            _atomic_write(args.plot, lambda tmp: plotting.plot_dp(res, tmp, L, B, title=f"{args.scenario}, {mode}"))
    return 0 if out["status"] != "diverged" else 1


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import SCENARIOS

    for name, (desc, _) in SCENARIOS.items():
        print(f"{name:20s} {desc}")
    return 0


def _parse_floats(text: str, n: tuple[int, ...], flag: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"{flag} expects comma-separated numbers, got '{text}'") from None
    if len(vals) not in n or not all(math.isfinite(v) for v in vals):
        raise UserError(f"{flag} expects {' or '.join(map(str, n))} finite numbers, got '{text}'")
    return vals


def cmd_plan(args: argparse.Namespace) -> int:
    from .maps import MapError, Pose, load_map
    from .planner import PlanError, PlannerOptions, plan

    for opt in ("out", "plot"):
        _check_output(getattr(args, opt), opt)
    try:
        m = load_map(args.map)
        start = None
        if args.start is not None:
            v = _parse_floats(args.start, (2, 3), "--start")
            start = Pose(v[0], v[1], v[2] if len(v) == 3 else (m.start.heading_deg if m.start else 0.0))
        goal = tuple(_parse_floats(args.goal, (2,), "--goal")) if args.goal is not None else None
        if args.connect is not None and args.connect < 1:
            raise UserError(f"--connect must be >= 1, got {args.connect}")
        opts = PlannerOptions.for_map(m, connect=args.connect, proximity=args.proximity, turn_penalty=args.turn_penalty,
                                      heading_aware=True if args.heading_aware else None, min_turn_radius=args.min_turn_radius,
                                      safety_margin=args.margin)
        res = plan(m, start, goal, opts)
    except (MapError, PlanError) as e:
        raise UserError(str(e)) from None
    out = _json_clean(res.to_json())
    print(f"plan on {m.name}: {res.length_m:.0f} m, cost {res.cost:.1f}, {res.nodes_expanded} nodes expanded, "
          f"search {res.runtime_s:.3f} s, cost map {res.costmap_s:.3f} s, min clearance {res.min_clearance_m:.1f} m, "
          f"min radius {res.min_turn_radius_m:.0f} m" + ("" if res.smooth_ok else "  WARNING: smoothed path leaves free space"),
          file=sys.stderr)
    if not res.smooth_ok:
        print("berthjax: warning: the smoothed path could not be kept inside the dilated free space", file=sys.stderr)
    if args.out is None:
        print(json.dumps(out))
    else:
        _atomic_write(args.out, lambda tmp: open(tmp, "w").write(json.dumps(out, indent=1) + "\n"))
    if args.plot is not None:
        from .plotting import plot_plan

        _atomic_write(args.plot, lambda tmp: plot_plan(m, res, tmp))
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
    pl = sub.add_parser("plan", help="plan a path on a harbour map (A* with the thesis's augmentations)")
    pl.add_argument("map", help="map TOML file or a shipped map name (rijeka, port)")
    pl.add_argument("--start", help="N,E[,HDG] start pose in m (and deg); default the map's [start]")
    pl.add_argument("--goal", help="N,E goal in m; default the berth's approach point P_b^i")
    pl.add_argument("--connect", type=int, help="connecting distance k (default 8)")
    pl.add_argument("--proximity", choices=("none", "inverse", "exp"), help="proximity weighting: eq. 4.1 (inverse) or 4.2 (exp, default)")
    pl.add_argument("--turn-penalty", type=float, help="r in r·θ² (m/rad²); 0 disables")
    pl.add_argument("--heading-aware", action="store_true", help="exact search over cell × heading (slower)")
    pl.add_argument("--min-turn-radius", type=float, help="minimum turning radius for the heading-aware search (m)")
    pl.add_argument("--margin", type=float, help="obstacle dilation / safety margin (m)")
    pl.add_argument("--out", help="write plan.json here (default: print it)")
    pl.add_argument("--plot", help="write a figure (PNG) here")
    pl.set_defaults(func=cmd_plan)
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
