"""``berthjax demo``: the main job — plan and fly the whole mission on the shipped port, write result.json, figures, GIF."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from .run import _mission
from .common import UserError, _atomic_write, _result_json, _Progress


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
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise UserError(f"--out-dir: cannot create {out_dir} (parent not writable)")
    if args.duration is not None:  # before the banner: a bad flag is one line
        from ..scenario_file import ScenarioError, check_duration, load_scenario

        try:
            check_duration("--duration", "duration", args.duration, load_scenario(shipped[DEMO_SCENARIO]).dt)
        except ScenarioError as e:
            raise UserError(str(e)) from None
    t0 = time.perf_counter()
    print("berthjax demo: planning on the shipped port, then the whole mission (transit with unforeseen obstacles, "
          "approach, DP berthing) with thrust allocation", file=sys.stderr)
    prep, res = _mission(shipped[DEMO_SCENARIO], False, None, _Progress("  mission", enabled=True), args.duration)
    sim_wall = time.perf_counter() - t0
    os.makedirs(out_dir, exist_ok=True)
    metrics = {k: v for k, v in res.items() if k != "trajectory"}
    out = _result_json(metrics)
    files = {"result.json": lambda tmp: open(tmp, "w").write(json.dumps(out, indent=2) + "\n"),
             "mission.png": lambda tmp: plotting.plot_mission(prep, res, tmp),
             "berthing.png": lambda tmp: plotting.plot_berthing(prep, res, tmp)}
    if not args.no_animation:
        files["mission.gif"] = lambda tmp: plotting.animate_mission(prep, res, tmp)
    for name, writer in files.items():
        print(f"  writing {os.path.join(out_dir, name)}", file=sys.stderr, flush=True)
        _atomic_write(os.path.join(out_dir, name), writer)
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

    w = max(len(r[0]) for r in rows)
    print(f"\nberthjax demo — {prep.spec.name} on {prep.harbour.name if prep.harbour else 'open water'}")
    for k, v in rows:
        print(f"  {k:<{w}}  {fmt(v)}")
    print(f"  outputs in {os.path.abspath(out_dir)}/")
    return 0 if out["status"] == "berthed" else 1


def register(sub) -> None:
    """Add ``berthjax demo`` and its flags to the subcommand parsers."""
    d = sub.add_parser("demo", help="the main job: plan and run the whole berthing mission on the shipped port")
    d.add_argument("--out-dir", default="berthjax-out", help="output directory (default ./berthjax-out)")
    d.add_argument("--no-animation", action="store_true", help="skip the GIF")
    d.add_argument("--duration", type=float, help="stop the mission after this many simulated seconds (default: the "
                   "scenario's 5400 s; a shorter one ends 'timeout', exit status 1)")
    d.set_defaults(func=cmd_demo)
