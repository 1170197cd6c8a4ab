"""``berthjax demo``: the main job — plan and fly the whole mission on the shipped port, write result.json, figures, GIF."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from .run import _mission
from .common import UserError, _check_distinct, _check_output, _result_json, _Progress, _write_together


DEMO_SCENARIO = "demo"


def cmd_demo(args: argparse.Namespace) -> int:
    from .. import plotting
    from ..scenario_file import shipped_scenarios

    shipped = shipped_scenarios()
    if DEMO_SCENARIO not in shipped:
        raise UserError(f"the demo scenario '{DEMO_SCENARIO}' is not among the shipped scenarios (berthjax.shipped): "
                        "a broken install? reinstall berthjax")
    out_dir = args.out_dir
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UserError(f"--out-dir {out_dir} exists and is not a directory")
    parent = os.path.dirname(os.path.abspath(out_dir)) or "."
    if not os.path.isdir(parent):
        raise UserError(f"--out-dir: cannot create {out_dir}: its parent folder {parent} does not exist")
    if not os.path.isdir(out_dir) and not os.access(parent, os.W_OK):
        raise UserError(f"--out-dir: cannot create {out_dir}: its parent folder {parent} is not writable")
    outputs = {"out": args.out or os.path.join(out_dir, "result.json"), "plot": args.plot or os.path.join(out_dir, "mission.png"),
               "animate": None if args.no_animation else (args.animate or os.path.join(out_dir, "mission.gif"))}
    for opt in ("out", "plot", "animate"):
        if getattr(args, opt) is not None:  # the defaults' folder is created below
            _check_output(getattr(args, opt), opt)
    stem, ext = os.path.splitext(outputs["plot"])
    outputs["berthing"] = stem.replace("mission", "berthing") + ext if os.path.basename(stem) == "mission" else stem + "-berthing" + ext
    # four files, four names (--out x.png --plot x.png would write one over the other)
    _check_distinct({f"the {what} output": path for what, path in outputs.items()})
    if args.gains is not None:
        from ..scenario_file import ScenarioError, resolve_gains

        try:
            args.gains = resolve_gains(args.gains)
        except ScenarioError as e:
            raise UserError(str(e)) from None
    if args.duration is not None:  # before the banner: a bad flag is one line
        from ..scenario_file import ScenarioError, check_duration, load_scenario

        try:
            check_duration("--duration", "duration", args.duration, load_scenario(shipped[DEMO_SCENARIO]).dt)
        except ScenarioError as e:
            raise UserError(str(e)) from None
    t0 = time.perf_counter()
    say = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, file=sys.stderr, **k))  # noqa: E731
    say("berthjax demo: planning on the shipped port, then the whole mission (transit with unforeseen obstacles, "
        "approach, DP berthing) " + ("with ideal actuators" if args.no_ta else "with thrust allocation"))
    prep, res = _mission(shipped[DEMO_SCENARIO], args.no_ta, args.gains,
                         None if args.quiet else _Progress("  mission", enabled=True), args.duration)
    sim_wall = time.perf_counter() - t0
    metrics = {k: v for k, v in res.items() if k not in ("trajectory", "route")}
    out = _result_json(metrics)
    files = {outputs["out"]: lambda tmp: open(tmp, "w").write(json.dumps(out, indent=2) + "\n"),
             outputs["plot"]: lambda tmp: plotting.plot_mission(prep, res, tmp),
             outputs["berthing"]: lambda tmp: plotting.plot_berthing(prep, res, tmp)}
    gif_bar = None if args.quiet else _Progress("  writing the GIF", enabled=True, unit="frames")
    if outputs["animate"] is not None:
        files[outputs["animate"]] = lambda tmp: plotting.animate_mission(prep, res, tmp, progress=gif_bar)
    if any(os.path.dirname(os.path.abspath(p)) == os.path.abspath(out_dir) for p in files):
        os.makedirs(out_dir, exist_ok=True)
    _write_together(list(files.items()), say=lambda line: say(line, flush=True))
    if gif_bar is not None:
        gif_bar.close()
    total = time.perf_counter() - t0
    rows = [("status", out["status"]), ("collided", out["collided"]),
            ("min hull clearance [m]", out["min_clearance_m"]),
            ("berth position error [m]", out["berth_position_error_m"]),
            ("berth heading error [deg]", out["berth_heading_error_deg"]),
            ("max |psi - psi_d| in DP [deg]", out["max_heading_deviation_deg"]),
            ("time to berth [s]", out["time_to_berth_s"]),
            ("cross-track rms / max [m]", (out["cross_track_rms_m"], out["cross_track_max_m"])),
            ("planned path [m]", out.get("path_length_m"))]
    for ph, v in (out.get("phase_times_s") or {}).items():
        rows.append((f"phase {ph} [s]", v))
    rows += [("simulation wall time [s]", sim_wall), ("total wall time [s]", total)]

    def fmt(v):
        if isinstance(v, tuple):
            return " / ".join(fmt(x) for x in v)
        if isinstance(v, float):
            return f"{v:.2f}"
        return "-" if v is None else str(v)

    if args.quiet:
        return 0 if out["status"] == "berthed" else 1
    w = max(len(r[0]) for r in rows)
    print(f"\nberthjax demo — {prep.spec.name} on {prep.harbour.name if prep.harbour else 'open water'}")
    for k, v in rows:
        print(f"  {k:<{w}}  {fmt(v)}")
    print(f"  outputs: {', '.join(os.path.abspath(p) for p in files)}")
    return 0 if out["status"] == "berthed" else 1


def register(sub) -> None:
    """Add ``berthjax demo`` and its flags to the subcommand parsers."""
    d = sub.add_parser("demo", help="the main job: plan and run the whole berthing mission on the shipped port")
    d.add_argument("--out-dir", default="berthjax-out", help="output directory for the outputs not given below (default ./berthjax-out)")
    d.add_argument("--out", help="result.json path (default OUT_DIR/result.json)")
    d.add_argument("--plot", help="mission figure (PNG/PDF/SVG; default OUT_DIR/mission.png; the berthing figure goes beside it)")
    d.add_argument("--animate", help="animation (GIF; default OUT_DIR/mission.gif)")
    d.add_argument("--no-animation", action="store_true", help="skip the GIF")
    d.add_argument("--no-ta", action="store_true", help="ideal actuators instead of thrust allocation (the thesis's 'without TA')")
    d.add_argument("--gains", help="gains TOML file (from 'berthjax tune') or a shipped gains file's name")
    d.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    d.add_argument("--duration", type=float, help="stop the mission after this many simulated seconds (default: the "
                   "scenario's 5400 s; a shorter one ends 'timeout', exit status 1)")
    d.set_defaults(func=cmd_demo)
