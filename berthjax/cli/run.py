"""``berthjax run``: a built-in scenario, a mission scenario file or an encounter file → result.json, figure, animation."""

from __future__ import annotations

import argparse
import json
import sys
import time

from .common import UserError, _check_outputs, _json_writer, _write_together, _result_json, _resolve_scenario, _Progress, _summary, prep_label


def _mission(path: str, no_ta: bool, gains_file: str | None, progress: _Progress | None, duration: float | None = None,
             replan: bool | None = None, mpc_routes: bool = False):
    """Load, prepare and run a mission scenario file (``duration`` overrides its own, s); user errors
    become UserError."""
    from ..maps import MapError
    from ..mission import MissionGains
    from ..planner import PlanError
    from ..runner import prepare, run_mission
    from ..scenario_file import ScenarioError, check_duration, load_gains, load_scenario

    try:
        spec = load_scenario(path)
        if duration is not None:
            spec.duration = check_duration("--duration", "duration", duration, spec.dt)
        ship = spec.build_ship()
        gains = MissionGains.default(ship)
        if gains_file is not None:
            gains = load_gains(gains_file, gains)
        prep = prepare(spec, ship, gains)
    except (ScenarioError, MapError, PlanError) as e:
        raise UserError(str(e)) from None
    mpc_options = None
    if mpc_routes:
        from ..mission.mpc import MPCOptions

        if prep.gains.avoidance != "gmpc":
            raise UserError(f"--mpc-routes: {path} flies avoidance {prep.gains.avoidance!r}; the option is for avoidance = \"gmpc\"")
        if prep.harbour is None:
            raise UserError(f"--mpc-routes: {path} has no harbour map to plan routes on")
        mpc_options = MPCOptions.checked()
    ideal = True if no_ta else (not spec.thrust_allocation)
    if progress is not None and progress.enabled:
        print(f"{progress.label.strip()}: compiling the mission program (or loading it from the compilation cache) …",
              file=sys.stderr, flush=True)
    res = run_mission(prep, ideal=ideal, progress=progress, replan=replan, mpc_options=mpc_options)
    if progress is not None:
        progress.close()
    return prep, res


def cmd_run(args: argparse.Namespace) -> int:
    kind, target = _resolve_scenario(args.scenario)
    _check_outputs(args, ("out", "plot", "animate"), inputs=(args.scenario, args.gains))
    if args.gains is not None:  # a file or a shipped gains file's name, checked before any work
        from ..scenario_file import ScenarioError, resolve_gains

        try:
            args.gains = resolve_gains(args.gains)
        except ScenarioError as e:
            raise UserError(str(e)) from None
    mode = "ideal actuators" if args.no_ta else "with thrust allocation"
    if args.mpc_routes and kind != "mission":
        raise UserError(f"--mpc-routes: {args.scenario!r} is not a mission scenario file (the option is for avoidance = \"gmpc\")")
    if kind == "mission":
        enc = _encounter_file(target)
        if enc is not None and args.mpc_routes:
            raise UserError(f"--mpc-routes: {args.scenario!r} is an encounter file (the option is for a mission with avoidance = \"gmpc\")")
        if enc is not None:
            return _run_encounter_file(enc, args)
        prep, res = _mission(target, args.no_ta, args.gains, None if args.quiet else _Progress(prep_label(target), enabled=sys.stderr.isatty()), args.duration,
                             False if args.no_replan else None, args.mpc_routes)
        metrics = {k: v for k, v in res.items() if k not in ("trajectory", "route")}
        out = _result_json(metrics)
        if not args.quiet:
            print(_summary(prep.spec.name, mode, out), file=sys.stderr if args.out is None else sys.stdout)
        if args.out is None:
            print(json.dumps(out, indent=2))
        from .. import plotting

        files = [(args.out, _json_writer(out))] if args.out is not None else []
        if args.plot is not None:
            files.append((args.plot, lambda tmp: plotting.plot_mission(prep, res, tmp)))
        bar = None
        if args.animate is not None:
            bar = None if args.quiet else _Progress("  writing the GIF", enabled=sys.stderr.isatty(), unit="frames")
            files.append((args.animate, lambda tmp: plotting.animate_mission(prep, res, tmp, progress=bar)))
        _write_together(files)
        if bar is not None:
            bar.close()
        return 0 if out["status"] != "diverged" else 1
    if args.duration is not None:
        raise UserError(f"--duration applies to mission scenario files; the built-in '{target}' has its own (see 'berthjax scenarios')")
    from ..scenarios import accepts_gains, run_scenario
    from ..simulate import Ship

    if args.gains is not None and not accepts_gains(target):
        raise UserError(f"--gains applies to mission scenarios and the dp-step, pf-* and vpm-* built-ins, not to '{target}'")
    if args.animate is not None:
        raise UserError(f"--animate applies to mission scenarios (scenario files), not to the built-in '{target}'")
    ship = Ship.default()
    g = None
    if args.gains is not None:
        from ..mission import MissionGains
        from ..scenario_file import ScenarioError, load_gains

        try:
            g = load_gains(args.gains, MissionGains.default(ship))
        except ScenarioError as e:
            raise UserError(str(e)) from None
    t0 = time.perf_counter()
    res = run_scenario(target, ideal=args.no_ta, gains=g)
    if g is not None:
        res["gains_file"] = args.gains
    wall = time.perf_counter() - t0
    metrics = {k: v for k, v in res.items() if k not in ("trajectory", "route")}
    metrics["wall_time_s"] = wall
    out = _result_json(metrics)
    if not args.quiet:
        print(_summary(target, mode, out), file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    files = [(args.out, _json_writer(out))] if args.out is not None else []
    if args.plot is not None:
        from .. import plotting

        L, B = float(ship.vessel.L), float(ship.vessel.B)
        if target == "turning-circle":
            files.append((args.plot, lambda tmp: plotting.plot_turning_circle(res, tmp, L, B)))
        elif target.startswith(("encounter-", "imazu-")):
            files.append((args.plot, lambda tmp: plotting.plot_encounter(res, tmp, L, B, title=f"{target}, {mode}")))
        elif target.startswith(("pf-", "vpm-")):
            files.append((args.plot, lambda tmp: plotting.plot_path_following(res, tmp, L, B, title=f"{target}, {mode}")))
        else:
            files.append((args.plot, lambda tmp: plotting.plot_dp(res, tmp, L, B, title=f"{target}, {mode}")))
    _write_together(files)
    return 0 if out["status"] != "diverged" else 1


def _encounter_file(path: str):
    """The scenario if it is an open-water encounter file ([[traffic]], no map), else None (a mission)."""
    from ..scenario_file import ScenarioError, load_scenario

    try:
        spec = load_scenario(path)
    except ScenarioError as e:
        raise UserError(str(e)) from None
    if not spec.traffic or spec.map is not None:
        return None  # a mission (with or without traffic)
    return spec


def _run_encounter_file(spec, args: argparse.Namespace) -> int:
    from ..encounter import encounter

    for opt, what in (("gains", "--gains"), ("animate", "--animate"), ("duration", "--duration")):
        if getattr(args, opt) is not None:
            raise UserError(f"{what} does not apply to an encounter file ({spec.path})")
    st = spec.start or {}
    speed = float(st.get("speed", 4.0))
    if speed <= 0.0:
        raise UserError(f"{spec.path}: the own ship's start.speed must be > 0 in an encounter file, got {speed}")
    ideal = args.no_ta or not spec.thrust_allocation
    mode = "ideal actuators" if ideal else "with thrust allocation"
    t0 = time.perf_counter()
    ship = spec.build_ship()
    res = encounter(spec.traffic, duration=spec.duration, ideal=ideal, ship=ship, speed=speed, dt=spec.dt,
                    start=(float(st.get("north", 0.0)), float(st.get("east", 0.0)), float(st.get("heading_deg", 0.0))))
    metrics = {k: v for k, v in res.items() if k not in ("trajectory", "route")}
    metrics.update(scenario=spec.name, wall_time_s=time.perf_counter() - t0)
    out = _result_json(metrics)
    cpa = out.get("min_cpa_m")
    if not args.quiet:
        print(f"{spec.name} ({mode}): {out['status']}; min_cpa_m = {cpa:.3g}, compliant = {out['compliant']}" if cpa is not None
              else f"{spec.name} ({mode}): {out['status']}", file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    files = [(args.out, _json_writer(out))] if args.out is not None else []
    if args.plot is not None:
        from .. import plotting

        files.append((args.plot, lambda tmp: plotting.plot_encounter(res, tmp, float(ship.vessel.L), float(ship.vessel.B),
                                                                     title=f"{spec.name}, {mode}")))
    _write_together(files)
    return 0 if out["status"] != "diverged" else 1


def register(sub) -> None:
    """Add ``berthjax run`` and its flags to the subcommand parsers."""
    r = sub.add_parser("run", help="run a built-in scenario or a mission scenario file")
    r.add_argument("scenario", help="scenario name (see 'berthjax scenarios') or a scenario .toml file")
    r.add_argument("--no-ta", action="store_true", help="ideal actuators instead of thrust allocation")
    r.add_argument("--gains", help="gains TOML file (from 'berthjax tune' or by hand) for a mission scenario")
    r.add_argument("--out", help="write result.json here (default: print it)")
    r.add_argument("--plot", help="write a figure (PNG) here")
    r.add_argument("--animate", help="write an animation (GIF) of a mission here")
    r.add_argument("--no-replan", action="store_true",
                   help="fly the mission's VPM alone round unforeseen obstacles: no re-planning, no stop (berthjax.replan)")
    r.add_argument("--mpc-routes", action="store_true",
                   help="avoidance = \"gmpc\": the MPC with checked routes — pauses, hand-backs and engagements handed to A* "
                        "where its route flies clear ahead (berthjax.mission.mpc.MPCOptions.checked)")
    r.add_argument("--duration", type=float, help="stop a mission scenario after this many simulated seconds (default: its own)")
    r.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors (and result.json when --out is not given)")
    r.set_defaults(func=cmd_run)
