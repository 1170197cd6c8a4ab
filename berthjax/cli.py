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


def _resolve_scenario(name: str) -> tuple[str, str]:
    """('builtin', name) for a thesis scenario, ('mission', path) for a scenario file or a shipped one."""
    from .scenario_file import shipped_scenarios
    from .scenarios import SCENARIOS

    if name in SCENARIOS:
        return "builtin", name
    shipped = shipped_scenarios()
    if name in shipped:
        return "mission", shipped[name]
    if name.endswith(".toml") or os.path.exists(name):
        if not os.path.isfile(name):
            raise UserError(f"scenario file not found: {name}")
        return "mission", name
    known = sorted(SCENARIOS) + sorted(shipped)
    raise UserError(f"unknown scenario '{name}' (known: {', '.join(known)}; or a scenario .toml file)")


class _Progress:
    """A one-line progress bar on stderr (only drawn on a terminal or when forced)."""

    def __init__(self, label: str, enabled: bool | None = None):
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.drawn = False

    def __call__(self, t: float, total: float, phase: str) -> None:
        if not self.enabled:
            return
        frac = min(1.0, t / total) if total > 0 else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        end = "\r" if sys.stderr.isatty() else "\n"
        print(f"{self.label} [{bar}] t = {t:5.0f}/{total:.0f} s  {phase:9s} ({time.perf_counter() - self.t0:4.1f} s wall)",
              end=end, file=sys.stderr, flush=True)
        self.drawn = True

    def close(self) -> None:
        if self.drawn and sys.stderr.isatty():
            print(file=sys.stderr)


def _mission(path: str, no_ta: bool, gains_file: str | None, progress: _Progress | None, duration: float | None = None):
    """Load, prepare and run a mission scenario file (``duration`` overrides its own, s); user errors
    become UserError."""
    from .maps import MapError
    from .mission import MissionGains
    from .planner import PlanError
    from .runner import prepare, run_mission
    from .scenario_file import ScenarioError, check_duration, load_gains, load_scenario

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
    ideal = True if no_ta else (not spec.thrust_allocation)
    res = run_mission(prep, ideal=ideal, progress=progress)
    if progress is not None:
        progress.close()
    return prep, res


def _write_json(path: str, out: dict) -> None:
    _atomic_write(path, lambda tmp: open(tmp, "w").write(json.dumps(out, indent=2) + "\n"))


def _summary(name: str, mode: str, out: dict) -> str:
    keys = ("turning_radius_m", "max_heading_deviation_deg", "berth_position_error_m", "berth_heading_error_deg",
            "time_to_berth_s", "cross_track_rms_m", "cross_track_steady_m", "min_clearance_m", "min_cpa_m")
    summary = ", ".join(f"{k} = {out[k]:.3g}" for k in keys if isinstance(out.get(k), (int, float)) and out.get(k) is not None)
    if isinstance(out.get("compliant"), bool):
        summary += f", COLREGS-compliant = {out['compliant']}"
    return f"{name} ({mode}): {out['status']}; {summary}"


def cmd_run(args: argparse.Namespace) -> int:
    kind, target = _resolve_scenario(args.scenario)
    for opt in ("out", "plot", "animate"):
        _check_output(getattr(args, opt), opt)
    if args.gains is not None and not os.path.isfile(args.gains):
        raise UserError(f"gains file not found: {args.gains}")
    mode = "ideal actuators" if args.no_ta else "with thrust allocation"
    if kind == "mission":
        enc = _encounter_file(target)
        if enc is not None:
            return _run_encounter_file(enc, args)
        prep, res = _mission(target, args.no_ta, args.gains, _Progress(prep_label(target)))
        metrics = {k: v for k, v in res.items() if k != "trajectory"}
        out = _result_json(metrics)
        print(_summary(prep.spec.name, mode, out), file=sys.stderr if args.out is None else sys.stdout)
        if args.out is None:
            print(json.dumps(out, indent=2))
        else:
            _write_json(args.out, out)
        from . import plotting

        if args.plot is not None:
            _atomic_write(args.plot, lambda tmp: plotting.plot_mission(prep, res, tmp))
        if args.animate is not None:
            _atomic_write(args.animate, lambda tmp: plotting.animate_mission(prep, res, tmp))
        return 0 if out["status"] != "diverged" else 1
    if args.gains is not None and not target.startswith(("dp-step", "pf-", "vpm-")):
        raise UserError(f"--gains applies to mission scenarios and the dp-step, pf-* and vpm-* built-ins, not to '{target}'")
    if args.animate is not None:
        raise UserError(f"--animate applies to mission scenarios (scenario files), not to the built-in '{target}'")
    from .scenarios import dp_step, run_scenario
    from .simulate import Ship

    ship = Ship.default()
    t0 = time.perf_counter()
    if args.gains is not None:
        from .mission import MissionGains
        from .scenario_file import ScenarioError, load_gains

        try:
            g = load_gains(args.gains, MissionGains.default(ship))
        except ScenarioError as e:
            raise UserError(str(e)) from None
        if target.startswith("pf-"):
            res = run_scenario(target, ideal=args.no_ta, los=g.los)
        elif target.startswith("vpm-"):
            res = run_scenario(target, ideal=args.no_ta, los=g.los, vpm=g.vpm)
        else:
            res = dp_step(ship, ideal=args.no_ta, heading_step_deg=10.0 if target.endswith("10deg") else 0.0, gains=g.dp,
                          ref_params=g.ref)
        res["scenario"] = target
        res["gains_file"] = args.gains
    else:
        res = run_scenario(target, ideal=args.no_ta)
    wall = time.perf_counter() - t0
    metrics = {k: v for k, v in res.items() if k != "trajectory"}
    metrics["wall_time_s"] = wall
    out = _result_json(metrics)
    print(_summary(target, mode, out), file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    else:
        _write_json(args.out, out)
    if args.plot is not None:
        from . import plotting

        L, B = float(ship.vessel.L), float(ship.vessel.B)
        if target == "turning-circle":
            _atomic_write(args.plot, lambda tmp: plotting.plot_turning_circle(res, tmp, L, B))
        elif target.startswith(("encounter-", "imazu-")):
            _atomic_write(args.plot, lambda tmp: plotting.plot_encounter(res, tmp, L, B, title=f"{target}, {mode}"))
        elif target.startswith(("pf-", "vpm-")):
            _atomic_write(args.plot, lambda tmp: plotting.plot_path_following(res, tmp, L, B, title=f"{target}, {mode}"))
        else:
            _atomic_write(args.plot, lambda tmp: plotting.plot_dp(res, tmp, L, B, title=f"{target}, {mode}"))
    return 0 if out["status"] != "diverged" else 1


def _encounter_file(path: str):
    """The scenario if it is an open-water encounter file ([[traffic]], no map), else None (a mission)."""
    from .scenario_file import ScenarioError, load_scenario

    try:
        spec = load_scenario(path)
    except ScenarioError as e:
        raise UserError(str(e)) from None
    if not spec.traffic or spec.map is not None:
        return None  # a mission (with or without traffic)
    return spec


def _run_encounter_file(spec, args: argparse.Namespace) -> int:
    from .encounter import encounter

    for opt, what in (("gains", "--gains"), ("animate", "--animate")):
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
    metrics = {k: v for k, v in res.items() if k != "trajectory"}
    metrics.update(scenario=spec.name, wall_time_s=time.perf_counter() - t0)
    out = _result_json(metrics)
    cpa = out.get("min_cpa_m")
    print(f"{spec.name} ({mode}): {out['status']}; min_cpa_m = {cpa:.3g}, compliant = {out['compliant']}" if cpa is not None
          else f"{spec.name} ({mode}): {out['status']}", file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    else:
        _write_json(args.out, out)
    if args.plot is not None:
        from . import plotting

        _atomic_write(args.plot, lambda tmp: plotting.plot_encounter(res, tmp, float(ship.vessel.L), float(ship.vessel.B),
                                                                     title=f"{spec.name}, {mode}"))
    return 0 if out["status"] != "diverged" else 1


def _montecarlo_encounters(args: argparse.Namespace) -> int:
    """`berthjax montecarlo encounters`: random single-ship encounters (berthjax.traffic_mc)."""
    for opt, what in (("gains", "--gains"), ("duration", "--duration")):
        if getattr(args, opt) is not None:
            raise UserError(f"{what} does not apply to 'montecarlo encounters'")
    _set_cpu_devices(args.devices)
    import jax

    from .montecarlo import device_mesh
    from .scenario_file import MissionSpec, spec_to_toml
    from .simulate import Ship
    from .traffic_mc import run_encounter_mc

    ship = Ship.default()
    t_last = [0.0]

    def progress(done, total):
        if sys.stderr.isatty() or time.perf_counter() - t_last[0] > 30.0:
            t_last[0] = time.perf_counter()
            print(f"  encounters: {done}/{total}", file=sys.stderr, flush=True)

    if args.no_ta:
        raise UserError("--no-ta does not apply to 'montecarlo encounters' (they run with thrust allocation)")
    out = run_encounter_mc(args.samples, seed=args.seed, chunk=256 if args.chunk is None else args.chunk, mesh=device_mesh(), ship_length=float(ship.vessel.L),
                           worst=args.worst, progress=progress)
    out["device_kind"] = f"{len(jax.devices())} x {jax.devices()[0].device_kind}"
    per = out.pop("per_sample")
    stem = os.path.splitext(args.out)[0] if args.out else None
    files = []
    for rank, w in enumerate(out["worst_cases"], 1):
        fname = f"worst-{rank:02d}-sample-{w['sample']:06d}.toml"
        spec = MissionSpec(name=f"encounter-mc-seed{args.seed}-sample{w['sample']}", duration=2100.0, traffic=[w["target"]],
                           start={"north": 0.0, "east": 0.0, "heading_deg": 0.0, "speed": 4.0})
        note = (f"Monte-Carlo worst case {rank} of random single-ship encounters (seed {args.seed}, sample {w['sample']}): "
                f"{w['status']}, CPA {w['min_cpa_m']:.0f} m\nreplay: berthjax run {fname}")
        if stem:
            w["file"] = os.path.join(os.path.basename(f"{stem}-worst"), fname)
            files.append((fname, spec_to_toml(spec, comment=note)))
    out = _json_clean(out)
    line = (f"encounters: {args.samples} samples, success {100 * out['success_rate']:.2f} % (collision-free "
            f"{100 * out['collision_free_rate']:.2f} %, CPA >= L {100 * out['cpa_at_least_L_rate']:.2f} %, compliant "
            f"{100 * out['compliant_rate']:.2f} %), {out['runtime_s']:.1f} s, {out['vessel_steps_per_s']:.3g} vessel-steps/s on "
            f"{out['device_kind']}")
    from . import plotting

    return _emit_montecarlo(args, out, line, lambda tmp: _write_rows_csv(tmp, per), f"{stem}-worst" if stem else None, files,
                            lambda tmp: plotting.plot_encounter_mc(out, per, tmp, float(ship.vessel.L)))


def _emit_montecarlo(args: argparse.Namespace, out: dict, line: str, write_csv, worst_dir, files, plot) -> int:
    """The summary line, mc.json (or stdout), OUT_samples.csv, the worst-case files and the figure."""
    print(line, file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    else:
        _write_json(args.out, out)
        _atomic_write(f"{os.path.splitext(args.out)[0]}_samples.csv", write_csv)
        if files:
            _write_dir(worst_dir, files)
    if args.plot is not None:
        _atomic_write(args.plot, plot)
    return 0


def _write_rows_csv(path: str, cols: dict) -> None:
    names = list(cols)
    with open(path, "w") as f:
        f.write("sample," + ",".join(names) + "\n")
        for i in range(len(cols[names[0]])):
            f.write(f"{i}," + ",".join(str(cols[k][i]) for k in names) + "\n")


def prep_label(path: str) -> str:
    return os.path.splitext(os.path.basename(path))[0]


DEMO_SCENARIO = "demo"


def cmd_demo(args: argparse.Namespace) -> int:
    from . import plotting
    from .scenario_file import shipped_scenarios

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


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import SCENARIOS

    from .scenario_file import shipped_scenarios

    for name, (desc, _) in SCENARIOS.items():
        print(f"{name:20s} {desc}")
    for name, path in shipped_scenarios().items():
        desc = "mission scenario file"
        try:
            import tomllib

            with open(path, "rb") as f:
                desc = tomllib.load(f).get("description", desc)
        except (OSError, ValueError):
            pass
        print(f"{name:20s} {desc} ({os.path.relpath(path)})")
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


def cmd_tune(args: argparse.Namespace) -> int:
    _check_output(args.out, "out")
    if args.what == "pathfollow":
        return _tune_pathfollow(args)
    if args.what == "vpm":
        return _tune_vpm(args)
    if args.method != "adam":
        raise UserError(f"--method {args.method} applies to 'tune vpm' only")
    args.steps = 150 if args.steps is None else args.steps
    args.batch = 16 if args.batch is None else args.batch
    if args.steps < 1 or args.batch < 1:
        raise UserError("--steps and --batch must be >= 1")
    import math as _m

    from .dp import DPGains
    from .mission import MissionGains
    from .reference_model import RefModelParams
    from .scenario_file import gains_to_toml
    from .simulate import Ship

    try:
        from berthjax.tuning.dp import DPTuneConfig, evaluate_steps, theta_from, to_gains, tune_dp
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    import jax
    import jax.numpy as jnp

    from .environment import Environment

    ship = Ship.default()
    ckpt = args.checkpoint or (args.out + ".ckpt.json")
    if args.resume and not os.path.isfile(ckpt):
        raise UserError(f"--resume: no checkpoint at {ckpt}")
    cfg = DPTuneConfig(steps=args.steps, batch=args.batch, seed=args.seed, checkpoint_path=ckpt)
    theta0 = theta_from(DPGains.pole_placement(ship.vessel, 0.05), RefModelParams.thesis())
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def progress(k, loss, rec):
        bar = "#" * int(30 * k / args.steps) + "-" * (30 - int(30 * k / args.steps))
        print(f"tune dp [{bar}] {k}/{args.steps} loss {loss:.3f}  max |psi - psi_d| {rec['max_heading_dev_deg']:.3f} deg  "
              f"({time.perf_counter() - t0:.0f} s)", end="\r" if tty else "\n", file=sys.stderr, flush=True)

    theta, history = tune_dp(ship, theta0, cfg, resume=args.resume, progress=progress)
    if tty:
        print(file=sys.stderr)
    targets = jnp.array([[0.0, 100.0, 0.0], [0.0, 100.0, _m.radians(10.0)]])
    calm = jax.tree_util.tree_map(lambda a: jnp.stack([a, a]).astype(jnp.float32), Environment.calm())
    m = evaluate_steps(theta, ship, targets, calm)
    dp, ref = to_gains(theta)
    g = MissionGains.default(ship).replace(dp=dp, ref=ref)
    comment = (f"berthjax tune dp --steps {args.steps} --batch {args.batch} --seed {args.seed}: "
               f"{time.perf_counter() - t0:.0f} s, final loss {history[-1]['loss']:.4f}\n"
               f"dp-step-100m-0deg / 10deg with TA: max |psi - psi_d| {m['max_heading_dev_deg'][0]:.3f} / "
               f"{m['max_heading_dev_deg'][1]:.3f} deg, settled {m['settling_s'][0]:.0f} / {m['settling_s'][1]:.0f} s")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def _tune_pathfollow(args: argparse.Namespace) -> int:
    if args.batch is not None:
        raise UserError("--batch does not apply to 'tune pathfollow' (it tunes on the thesis's three paths)")
    if args.resume:
        raise UserError("--resume does not apply to 'tune pathfollow' (a run is a handful of steps)")
    steps = 6 if args.steps is None else args.steps
    if steps < 1:
        raise UserError("--steps must be >= 1")
    try:
        from berthjax.tuning.pathfollow import evaluate, thesis_cases, tune_pathfollow
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    from .low_level import LowLevelGains
    from .mission import MissionGains
    from .scenario_file import gains_to_toml
    from .simulate import Ship

    ship = Ship.default()
    cases = thesis_cases()
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def progress(k, loss, rec):
        bar = "#" * int(30 * (k + 1) / steps) + "-" * (30 - int(30 * (k + 1) / steps))
        los = rec["los"]
        print(f"tune pathfollow [{bar}] {k + 1}/{steps} loss {loss:.3f}  Σe² circle {rec['sum_e2']['pf-circle']:.3g} m²  "
              f"Δ {los['delta']:.0f} m K1 {los['K1']:.4f} kκ {los['k_kappa']:.2f}  ({time.perf_counter() - t0:.0f} s)",
              end="\r" if tty else "\n", file=sys.stderr, flush=True)

    los, hist = tune_pathfollow(ship, steps=steps, cases=cases, on_step=progress)
    if tty:
        print(file=sys.stderr)
    ev = evaluate(los, ship, LowLevelGains.thesis(ship), cases)
    g = MissionGains.default(ship).replace(los=los)
    comment = (f"berthjax tune pathfollow --steps {steps}: {time.perf_counter() - t0:.0f} s, {steps * len(cases)} rollouts; "
               f"Δ = {float(los.delta):.1f} m, K1 = {float(los.K1):.5f}, k_kappa = {float(los.k_kappa):.3f}\n"
               + ", ".join(f"{c.name} Σe² {ev[c.name]['sum_e2']:.4g} m²" for c in cases)
               + f"; pf-circle steady mean |e| {ev['pf-circle']['steady_abs_e_m']:.2f} m (with TA)")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def _tune_vpm(args: argparse.Namespace) -> int:
    steps = 12 if args.steps is None else args.steps
    batch = 8 if args.batch is None else args.batch
    if steps < 1 or batch < 1:
        raise UserError("--steps and --batch must be >= 1")
    try:
        from berthjax.tuning.vpm import BOUNDS, VPMTuneConfig, evaluate_fields, sample_fields, tune_vpm
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    import jax
    import numpy as np

    from .mission import MissionGains
    from .scenario_file import gains_to_toml
    from .simulate import Ship

    ckpt = args.checkpoint or (args.out + ".ckpt.json")
    if args.resume and args.method != "adam":
        raise UserError("--resume applies to --method adam (a random search is reproducible from its seed)")
    if args.resume and not os.path.isfile(ckpt):
        raise UserError(f"--resume: no checkpoint at {ckpt}")
    cfg = VPMTuneConfig(steps=steps, batch=batch, seed=args.seed, checkpoint_path=ckpt)
    ship = Ship.default()
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()
    if args.method == "random":
        return _tune_vpm_random(args, cfg, ship, t0, tty)

    def progress(k, loss, rec):
        bar = "#" * int(30 * k / steps) + "-" * (30 - int(30 * k / steps))
        p = rec["params"]
        print(f"tune vpm [{bar}] {k}/{steps} loss {loss:.3f}  collisions {rec['collisions']}/{batch}  max dev {rec['max_dev_m']:.0f} m  "
              f"A_o {p['A_o']:.0f} A_r {p['A_r']:.0f} A_w0 {p['A_w0']:.3f} T {p['horizon']:.2f}  ({time.perf_counter() - t0:.0f} s)",
              end="\r" if tty else "\n", file=sys.stderr, flush=True)

    try:
        vpm, hist = tune_vpm(cfg, ship, resume=args.resume, progress=progress)
    except ValueError as e:  # a checkpoint of another tuner
        raise UserError(str(e)) from None
    if tty:
        print(file=sys.stderr)
    fields, _ = sample_fields(jax.random.PRNGKey(10_000 + args.seed), 64)  # held out: never a training key
    ev = evaluate_fields(vpm, fields, ship)
    g = MissionGains.default(ship).replace(vpm=vpm)
    comment = (f"berthjax tune vpm --steps {steps} --batch {batch} --seed {args.seed}: {time.perf_counter() - t0:.0f} s, "
               f"{steps * batch} rollouts; " + ", ".join(f"{k} = {float(getattr(vpm, k)):.4g}" for k in BOUNDS)
               + f"\n64 held-out random fields (with TA): {int(ev['collided'].sum())} collisions, "
               f"max deviation p50 {np.median(ev['max_dev_m']):.0f} m / max {ev['max_dev_m'].max():.0f} m")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def _tune_vpm_random(args, cfg, ship, t0, tty) -> int:
    """Random search with --steps draws on --batch training fields (the method that won at equal
    wall time in experiments/tune_vpm.py)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from berthjax.tuning.vpm import BOUNDS, evaluate_fields, random_search, sample_fields

    from .mission import MissionGains
    from .scenario_file import gains_to_toml
    from .vpm import VPMParams

    fields, _ = sample_fields(jax.random.PRNGKey(cfg.seed), cfg.batch)

    def progress(k, loss, rec, best):
        bar = "#" * int(30 * k / cfg.steps) + "-" * (30 - int(30 * k / cfg.steps))
        print(f"tune vpm (random) [{bar}] {k}/{cfg.steps} loss {loss:.3f}  best {rec['best_loss']:.3f}  "
              f"({time.perf_counter() - t0:.0f} s)", end="\r" if tty else "\n", file=sys.stderr, flush=True)

    best, trace = random_search(fields, float("inf"), seed=cfg.seed, ship=ship, pass_margin=cfg.pass_margin, max_evals=cfg.steps,
                                progress=progress)
    if tty:
        print(file=sys.stderr)
    vpm = VPMParams.thesis(pass_margin=cfg.pass_margin).replace(**{k: jnp.float32(v) for k, v in best.items()})
    held, _ = sample_fields(jax.random.PRNGKey(10_000 + cfg.seed), 64)
    ev = evaluate_fields(vpm, held, ship)
    g = MissionGains.default(ship).replace(vpm=vpm)
    comment = (f"berthjax tune vpm --method random --steps {cfg.steps} --batch {cfg.batch} --seed {cfg.seed}: "
               f"{time.perf_counter() - t0:.0f} s, {cfg.steps * cfg.batch} rollouts, best training loss {trace[-1]['best_loss']:.3f}; "
               + ", ".join(f"{k} = {float(getattr(vpm, k)):.4g}" for k in BOUNDS)
               + f"\n64 held-out random fields (with TA): {int(ev['collided'].sum())} collisions, "
               f"max deviation p50 {np.median(ev['max_dev_m']):.0f} m / max {ev['max_dev_m'].max():.0f} m")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def _set_cpu_devices(n: int | None) -> None:
    """Split the host CPU into ``n`` JAX devices (default: one per core, at most 8) so that
    sharded batches use every core; must run before JAX starts its backend.  A user's own
    ``XLA_FLAGS=--xla_force_host_platform_device_count`` wins."""
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    import jax

    n = min(8, os.cpu_count() or 1) if n is None else n
    if n < 1:
        raise UserError(f"--devices must be >= 1, got {n}")
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except (RuntimeError, AttributeError, ValueError):
        pass  # backend already up (library use) or an older jax: keep its devices


class _MCProgress:
    def __init__(self, label: str, enabled: bool | None = None):
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.drawn = False

    def __call__(self, p: dict) -> None:
        if not self.enabled:
            return
        done = p["chunk_start"] + p["chunk_size"] * min(1.0, p["t"] / p["duration"])
        frac = done / p["samples"]
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        end = "\r" if sys.stderr.isatty() else "\n"
        print(f"{self.label} [{bar}] samples {p['chunk_start']}+{p['chunk_size']}/{p['samples']}  t = {p['t']:5.0f}/"
              f"{p['duration']:.0f} s  running {p['running']:4d}  ({p['elapsed']:.1f} s wall)", end=end, file=sys.stderr, flush=True)
        self.drawn = True

    def close(self) -> None:
        if self.drawn and sys.stderr.isatty():
            print(file=sys.stderr)


SMALL_BLOCK, LARGE_BLOCK, LARGE_BLOCK_FROM = 32, 256, 4096


def default_block(samples: int) -> int:
    """``montecarlo``'s default block: 32 missions side by side, 256 for studies of 4,096 samples
    or more.  A block of 256 runs ~2× the vessel-steps per core of a block of 32 on XLA:CPU (each
    of the step's ~400 kernels then has 256 missions to work on; ``berthjax bench``), but a study
    pads to whole blocks per device and a worst case replays as a padded block, so small
    studies keep the small block.  Depends on the sample count only — never on the chunk or the
    device count, which must not change the results."""
    return LARGE_BLOCK if samples >= LARGE_BLOCK_FROM else SMALL_BLOCK


def cmd_montecarlo(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise UserError(f"--samples must be >= 1, got {args.samples}")
    if args.chunk is not None and args.chunk < 1:
        raise UserError(f"--chunk must be >= 1, got {args.chunk}")
    if args.block is not None and not 1 <= args.block <= 4096:  # before planning, like the other flags
        raise UserError(f"--block must be from 1 to 4096, got {args.block}")
    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    if args.worst < 0:
        raise UserError(f"--worst must be >= 0, got {args.worst}")
    if args.guidance_every is not None:
        from .scenario_file import GUIDANCE_SEGMENT

        if not (args.guidance_every >= 1 and GUIDANCE_SEGMENT % args.guidance_every == 0):
            raise UserError(f"--guidance-every must be a whole number of steps >= 1 that divides {GUIDANCE_SEGMENT}, "
                            f"got {args.guidance_every}")
    for opt in ("out", "plot"):
        _check_output(getattr(args, opt), opt)
    if args.scenario == "encounters":
        return _montecarlo_encounters(args)
    kind, target = _resolve_scenario(args.scenario)
    if kind != "mission":
        raise UserError(f"montecarlo runs mission scenario files; '{target}' is a built-in (see 'berthjax scenarios')")
    if args.gains is not None and not os.path.isfile(args.gains):
        raise UserError(f"gains file not found: {args.gains}")
    _set_cpu_devices(args.devices)
    import numpy as np

    from .maps import MapError
    from .mission import MissionGains
    from .montecarlo import MonteCarloSpec, device_mesh, run_montecarlo, sample_spec, summarise, worst_samples
    from .planner import PlanError
    from .runner import prepare
    from .scenario_file import ScenarioError, check_duration, load_gains, load_scenario, spec_to_toml

    try:
        spec = load_scenario(target)
        if args.duration is not None:
            spec.duration = check_duration("--duration", "duration", args.duration, spec.dt)
        if args.guidance_every is not None:  # written into the worst cases' [mission] too, so they replay the same
            spec.mission = dict(spec.mission, guidance_every=int(args.guidance_every))
        ship = spec.build_ship()
        gains = MissionGains.default(ship)
        if args.gains is not None:
            gains = load_gains(args.gains, gains)
        prep = prepare(spec, ship, gains)
    except (ScenarioError, MapError, PlanError) as e:
        raise UserError(str(e)) from None
    mc = MonteCarloSpec.from_table(spec.montecarlo)
    ideal = True if args.no_ta else (not spec.thrust_allocation)
    import jax

    mesh = device_mesh()
    bar = _MCProgress(f"montecarlo {spec.name}")
    block = args.block if args.block is not None else default_block(args.samples)
    chunk = args.chunk if args.chunk is not None else max(256, 2 * block * int(mesh.devices.size))
    res = run_montecarlo(prep, mc, args.samples, seed=args.seed, chunk=chunk, mesh=mesh, ideal=ideal, progress=bar,
                         block=block)
    bar.close()
    out = summarise(res, mc, spec, ideal)
    out["device_kind"] = f"{len(jax.devices())} x {jax.devices()[0].device_kind}"
    worst = worst_samples(res, args.worst)
    start_xy, berth_xy, L = prep.plan_points[0], prep.berth_final[:2], float(ship.vessel.L)
    out["worst_cases"] = []
    names = {0: "timeout", 1: "berthed", 2: "collided", 3: "diverged"}
    stem = os.path.splitext(args.out)[0] if args.out else None
    worst_dir = f"{stem}-worst" if stem else None
    files = []
    for rank, i in enumerate(worst, 1):
        s = sample_spec(spec, mc, args.seed, i, start_xy, berth_xy, L, res.block, prep.start_pose.speed)
        fname = f"worst-{rank:02d}-sample-{i:06d}.toml"
        entry = {"sample": i, "status": names[int(res.status[i])],
                 **{k: (None if not np.isfinite(v[i]) else float(v[i])) for k, v in res.metrics.items()}}
        if worst_dir:
            entry["file"] = os.path.join(os.path.basename(worst_dir), fname)
            note = (f"Monte-Carlo worst case {rank} of {spec.name} (seed {args.seed}, sample {i}): {entry['status']}\n"
                    f"replay: berthjax run {fname}" + (" --no-ta" if args.no_ta else "")
                    + (f" --gains {os.path.abspath(args.gains)}" if args.gains else ""))
            files.append((fname, spec_to_toml(s, comment=note)))
        out["worst_cases"].append(entry)
    out = _json_clean(out)
    ok = out["success_rate"]
    line = (f"{spec.name}: {args.samples} samples, success {100 * ok:.2f} % ({out['status_counts']}), "
            f"{out['runtime_s']:.1f} s, {out['vessel_steps_per_s']:.3g} vessel-steps/s on {out['device_kind']}")
    from . import plotting

    return _emit_montecarlo(args, out, line, lambda tmp: _write_samples_csv(tmp, res), worst_dir, files,
                            lambda tmp: plotting.plot_montecarlo(prep, res, out, tmp))


def _write_samples_csv(path: str, res) -> None:
    import numpy as np

    names = {0: "timeout", 1: "berthed", 2: "collided", 3: "diverged"}
    cols = sorted(res.params) + sorted(res.metrics)
    with open(path, "w") as f:
        f.write("sample,status," + ",".join(cols) + "\n")
        for i in range(res.samples):
            vals = [res.params[c][i] if c in res.params else res.metrics[c][i] for c in cols]
            f.write(f"{i},{names[int(res.status[i])]}," + ",".join("" if not np.isfinite(v) else repr(float(v)) for v in vals) + "\n")


def _write_dir(directory: str, files: list[tuple[str, str]]) -> None:
    """Write files into ``directory`` atomically: a temporary sibling directory renamed at the end."""
    import shutil

    parent = os.path.dirname(os.path.abspath(directory)) or "."
    tmp = tempfile.mkdtemp(dir=parent, prefix=".berthjax-")
    try:
        for name, text in files:
            with open(os.path.join(tmp, name), "w") as f:
                f.write(text)
        os.chmod(tmp, 0o755)
        if os.path.isdir(directory):
            shutil.rmtree(directory)
        os.replace(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def cmd_bench(args: argparse.Namespace) -> int:
    _check_output(args.out, "out")
    if args.repeats < 1:
        raise UserError(f"--repeats must be >= 1, got {args.repeats}")
    _set_cpu_devices(args.devices)
    import jax

    jax.config.update("jax_enable_compilation_cache", False)  # compile times are measured, not read from a cache
    from .bench import run_benchmarks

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


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's own convention too)
        raise UserError(message)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="berthjax", description="Differentiable simulator and auto-tuner for automated berthing.")
    p.add_argument("--version", action="version", version=f"berthjax {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("run", help="run a built-in scenario or a mission scenario file")
    r.add_argument("scenario", help="scenario name (see 'berthjax scenarios') or a scenario .toml file")
    r.add_argument("--no-ta", action="store_true", help="ideal actuators instead of thrust allocation")
    r.add_argument("--gains", help="gains TOML file (from 'berthjax tune' or by hand) for a mission scenario")
    r.add_argument("--out", help="write result.json here (default: print it)")
    r.add_argument("--plot", help="write a figure (PNG) here")
    r.add_argument("--animate", help="write an animation (GIF) of a mission here")
    r.set_defaults(func=cmd_run)
    d = sub.add_parser("demo", help="the main job: plan and run the whole berthing mission on the shipped port")
    d.add_argument("--out-dir", default="berthjax-out", help="output directory (default ./berthjax-out)")
    d.add_argument("--no-animation", action="store_true", help="skip the GIF")
    d.add_argument("--duration", type=float, help="stop the mission after this many simulated seconds (default: the "
                   "scenario's 5400 s; a shorter one ends 'timeout', exit status 1)")
    d.set_defaults(func=cmd_demo)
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
    t = sub.add_parser("tune", help="tune gains by gradient descent through the simulator (optax)")
    t.add_argument("what", choices=("dp", "vpm", "pathfollow"), help="which controller")
    t.add_argument("--steps", type=int, help="optimiser steps (default: dp 150, vpm 12, pathfollow 6)")
    t.add_argument("--batch", type=int, help="randomised scenarios per step (dp default 16, vpm 8 obstacle fields); "
                                            "pathfollow tunes on the thesis's three paths")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--method", choices=("adam", "random"), default="adam",
                   help="vpm only: Adam through the rollouts (default) or random search with --steps draws")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    t.add_argument("--checkpoint", help="checkpoint file (JSON; default OUT.ckpt.json)")
    t.add_argument("--out", required=True, help="gains TOML to write (for 'berthjax run ... --gains')")
    t.set_defaults(func=cmd_tune)
    mc = sub.add_parser("montecarlo", help="randomised robustness study of a mission scenario (vectorised, sharded)")
    mc.add_argument("scenario", help="mission scenario .toml file or a shipped one (see 'berthjax scenarios'), "
                                     "or 'encounters': random single-ship encounters (traffic, COLREGS)")
    mc.add_argument("--samples", type=int, required=True, help="number of randomised missions")
    mc.add_argument("--seed", type=int, default=0, help="PRNG seed (same seed: same samples, same mc.json)")
    mc.add_argument("--chunk", type=int, help="missions per compiled chunk (default: 256, or 2 blocks per device if more)")
    mc.add_argument("--block", type=int,
                    help=f"missions computed side by side (default {SMALL_BLOCK}, {LARGE_BLOCK} from {LARGE_BLOCK_FROM} samples on; "
                         "saved in the worst-case files so that 'berthjax run' replays them bit for bit)")
    mc.add_argument("--devices", type=int, help="CPU only: split the host into this many JAX devices (default: cores, ≤ 8)")
    mc.add_argument("--duration", type=float, help="override the scenario's duration (s)")
    mc.add_argument("--guidance-every", type=int,
                    help="multi-rate guidance: path following, VPM and speed profile once every N steps, set-points held "
                         "in between (the scenario's [mission] guidance_every; default 1 = every step, the thesis's loop)")
    mc.add_argument("--no-ta", action="store_true", help="ideal actuators instead of thrust allocation")
    mc.add_argument("--gains", help="gains TOML file")
    mc.add_argument("--worst", type=int, default=5, help="write this many worst cases as scenario files (default 5)")
    mc.add_argument("--out", help="write mc.json here (and OUT_samples.csv, OUT-worst/*.toml); default: print it")
    mc.add_argument("--plot", help="write the outcome figure (PNG) here")
    mc.set_defaults(func=cmd_montecarlo)
    b = sub.add_parser("bench", help="benchmarks: plant, full mission step, numpy baseline, gradient cost, compile, profile")
    b.add_argument("--out", help="write bench.json here")
    b.add_argument("--repeats", type=int, default=3, help="timed repeats per case (median; default 3)")
    b.add_argument("--devices", type=int, help="CPU only: split the host into this many JAX devices (default: cores, ≤ 8)")
    b.add_argument("--quick", action="store_true", help="tiny horizons and batches (checks the command, numbers meaningless)")
    b.set_defaults(func=cmd_bench)
    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.set_defaults(func=cmd_scenarios)
    return p


def main(argv: list[str] | None = None) -> int:
    from .compilation_cache import enable_compilation_cache

    # persist XLA compilations between runs (~/.cache/berthjax/jax, or $BERTHJAX_CACHE_DIR; "none"
    # disables it): a second `berthjax demo` then skips most of its compile time
    enable_compilation_cache()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            commands = ", ".join(parser._subparsers._group_actions[0].choices)  # noqa: SLF001 (argparse has no public accessor)
            print(parser.format_usage().strip(), file=sys.stderr)
            print(f"berthjax: error: a command is required ({commands}; 'berthjax COMMAND -h' for its flags)",
                  file=sys.stderr)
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
