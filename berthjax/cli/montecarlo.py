"""``berthjax montecarlo``: randomised robustness studies (missions or encounters) → mc.json, samples CSV, worst cases, figure."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from ..montecarlo_spec import LARGE_BLOCK, LARGE_BLOCK_FROM, SMALL_BLOCK, default_block
from .common import UserError, _check_outputs, _json_clean, _json_writer, _resolve_scenario, _set_cpu_devices, _write_rows_csv, _write_together


def _montecarlo_encounters(args: argparse.Namespace) -> int:
    """`berthjax montecarlo encounters`: random single-ship encounters (berthjax.traffic_mc)."""
    for opt, what in (("gains", "--gains"), ("duration", "--duration"), ("random_obstacles", "--random-obstacles"),
                      ("random_polygons", "--random-polygons")):
        if getattr(args, opt) is not None:
            raise UserError(f"{what} does not apply to 'montecarlo encounters'")
    _set_cpu_devices(args.devices)
    import jax

    from ..batching import device_mesh
    from ..scenario_file import MissionSpec, spec_to_toml
    from ..simulate import Ship
    from ..traffic_mc import run_encounter_mc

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
    from .. import plotting

    return _emit_montecarlo(args, out, line, lambda tmp: _write_rows_csv(tmp, per), f"{stem}-worst" if stem else None, files,
                            lambda tmp: plotting.plot_encounter_mc(out, per, tmp, float(ship.vessel.L)))


def _emit_montecarlo(args: argparse.Namespace, out: dict, line: str, write_csv, worst_dir, files, plot) -> int:
    """The summary line, mc.json (or stdout), OUT_samples.csv, the worst-case files and the figure."""
    print(line, file=sys.stderr if args.out is None else sys.stdout)
    if args.out is None:
        print(json.dumps(out, indent=2))
    outputs, dirs = [], []
    if args.out is not None:
        outputs += [(args.out, _json_writer(out)), (f"{os.path.splitext(args.out)[0]}_samples.csv", write_csv)]
        if files:
            dirs.append((worst_dir, files))
    if args.plot is not None:
        outputs.append((args.plot, plot))
    _write_together(outputs, dirs)  # mc.json, the table, the worst cases and the figure: all or none
    return 0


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
              f"{p['duration']:.0f} s  running {p['running']:4d}  ({p['elapsed']:.1f} s elapsed, "
              f"{'ETA %.0f s' % (p['elapsed'] / frac * (1 - frac)) if 0.02 <= frac < 1 else ('done' if frac >= 1 else 'ETA …')})", end=end, file=sys.stderr, flush=True)
        self.drawn = True

    def close(self) -> None:
        if self.drawn and sys.stderr.isatty():
            print(file=sys.stderr)


MAX_SAMPLES = 10_000_000
"""The largest study one command runs (per-sample results are kept in memory: ~10² bytes each)."""


def cmd_montecarlo(args: argparse.Namespace) -> int:
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise UserError(f"--samples must be from 1 to {MAX_SAMPLES:,}, got {args.samples:,}")
    if args.chunk is not None and args.chunk < 1:
        raise UserError(f"--chunk must be >= 1, got {args.chunk}")
    if args.block is not None and not 1 <= args.block <= 4096:  # before planning, like the other flags
        raise UserError(f"--block must be from 1 to 4096, got {args.block}")
    from ..scenario_file import ScenarioError, check_guidance_every, check_seed

    try:
        check_seed("--seed", args.seed)
        if args.guidance_every is not None:
            check_guidance_every("--guidance-every", args.guidance_every, "it")
    except ScenarioError as e:
        raise UserError(str(e)) from None
    if args.worst < 0:
        raise UserError(f"--worst must be >= 0, got {args.worst}")
    from ..montecarlo_spec import MAX_RANDOM_OBSTACLES

    if args.random_obstacles is not None and not 0 <= args.random_obstacles <= MAX_RANDOM_OBSTACLES:
        raise UserError(f"--random-obstacles must be from 0 to {MAX_RANDOM_OBSTACLES}, got {args.random_obstacles}")
    if args.random_polygons is not None and not 0.0 <= args.random_polygons <= 1.0:  # NaN fails too
        raise UserError(f"--random-polygons is the fraction of the random obstacles that are polygons, from 0 to 1, got {args.random_polygons}")
    _check_outputs(args, ("out", "plot"), inputs=(args.scenario, args.gains))
    if args.resume and args.scenario == "encounters":
        raise UserError("--resume applies to mission studies ('montecarlo encounters' keeps no journal)")
    _check_study_outputs(args.out, args.resume)
    if args.scenario == "encounters":
        return _montecarlo_encounters(args)
    kind, target = _resolve_scenario(args.scenario)
    if kind != "mission":
        raise UserError(f"montecarlo runs mission scenario files; '{target}' is a built-in (see 'berthjax scenarios')")
    if args.gains is not None:  # a file or a shipped gains file's name, checked before any work
        from ..scenario_file import ScenarioError, resolve_gains

        try:
            args.gains = resolve_gains(args.gains)
        except ScenarioError as e:
            raise UserError(str(e)) from None
    _set_cpu_devices(args.devices)
    import numpy as np

    from ..maps import MapError
    from ..mission import MissionGains
    from ..batching import device_mesh
    from ..montecarlo import MonteCarloSpec, run_montecarlo, sample_spec, summarise, worst_samples
    from ..planner import PlanError
    from ..runner import prepare
    from ..scenario_file import ScenarioError, check_duration, load_gains, load_scenario, spec_to_toml

    try:
        spec = load_scenario(target)
        if spec.traffic and spec.map is None:
            raise UserError(f"{spec.path} is an open-water encounter file ([[traffic]], no map): 'berthjax run' it, or study "
                            "random encounters with 'berthjax montecarlo encounters'")
        if args.duration is not None:
            spec.duration = check_duration("--duration", "duration", args.duration, spec.dt)
        if args.random_polygons is not None:  # before prepare(): the world then has polygon slots (kept in the worst cases)
            spec.montecarlo = dict(spec.montecarlo, random_polygons=float(args.random_polygons))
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
    if args.random_obstacles is not None:
        from dataclasses import replace as _replace

        mc = _replace(mc, random_obstacles=int(args.random_obstacles))
    if args.random_polygons is not None and args.random_polygons > 0 and mc.random_obstacles == 0:
        raise UserError("--random-polygons F is the fraction of the random obstacles that are polygons: it needs --random-obstacles N "
                        "(or random_obstacles in the scenario's [montecarlo] table)")
    from ..montecarlo import field_source

    try:
        fields = field_source(prep, mc)
    except ValueError as e:
        raise UserError(str(e)) from None
    ideal = True if args.no_ta else (not spec.thrust_allocation)
    import jax

    mesh = device_mesh()
    bar = _MCProgress(f"montecarlo {spec.name}")
    block = args.block if args.block is not None else default_block(args.samples)
    n_dev = 1 if mesh is None else int(mesh.devices.size)  # one device (--devices 1, a one-core host): no mesh
    chunk = args.chunk if args.chunk is not None else max(256, 2 * block * n_dev)
    journal = _journal_path(args.out)
    from ..mc_journal import JournalError

    try:
        res = run_montecarlo(prep, mc, args.samples, seed=args.seed, chunk=chunk, mesh=mesh, ideal=ideal, progress=bar,
                             block=block, journal=journal, resume=args.resume)
    except JournalError as e:
        raise UserError(str(e)) from None
    bar.close()
    out = summarise(res, mc, spec, ideal)
    out["device_kind"] = f"{len(jax.devices())} x {jax.devices()[0].device_kind}"
    worst = worst_samples(res, args.worst)
    start_xy, berth_xy, L = prep.plan_points[0], prep.berth_final[:2], float(ship.vessel.L)
    out["worst_cases"] = []
    from ..mission import OUTCOMES as names
    stem = os.path.splitext(args.out)[0] if args.out else None
    worst_dir = f"{stem}-worst" if stem else None
    files = []
    for rank, i in enumerate(worst, 1):
        s = sample_spec(spec, mc, args.seed, i, start_xy, berth_xy, L, res.block, prep.start_pose.speed, fields)
        if mc.random_obstacles:  # the replayed sample draws nothing: its field is in the file
            s.montecarlo = {k: v for k, v in s.montecarlo.items() if k != "random_obstacles"}
        fname = f"worst-{rank:02d}-sample-{i:06d}.toml"
        entry = {"sample": i, "status": names[int(res.status[i])],
                 **({"passable": bool(res.passable[i])} if res.passable is not None else {}),
                 **({"stop_reason": res.stop_reasons[i]} if res.stop_reasons and res.stop_reasons[i] else {}),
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
    from .. import plotting

    rc = _emit_montecarlo(args, out, line, lambda tmp: _write_samples_csv(tmp, res), worst_dir, files,
                          lambda tmp: plotting.plot_montecarlo(prep, res, out, tmp))
    if journal is not None and os.path.exists(journal):
        os.remove(journal)  # the study's own progress file: its results are in mc.json now
    return rc


def _journal_path(out: str | None) -> str | None:
    """OUT.journal.jsonl: the chunk journal of a study written to OUT (berthjax.mc_journal)."""
    return None if out is None else f"{os.path.splitext(out)[0]}.journal.jsonl"


def _check_study_outputs(out: str | None, resume: bool = False) -> None:
    """Before any work: OUT_samples.csv must not be a directory, and OUT-worst/ must be a directory
    of earlier worst-case files or not exist — a file there, or a folder holding anything else, is
    the user's and is never replaced.  OUT.journal.jsonl (the chunk journal) must exist to
    ``--resume`` and must not without it (an interrupted study is never overwritten unasked)."""
    if out is None:
        if resume:
            raise UserError("--resume needs --out: the journal of the study to resume lies beside its mc.json")
        return
    journal = _journal_path(out)
    if os.path.isdir(journal):
        raise UserError(f"--out {out!r}: {journal!r} (the study's journal) is a directory")
    if resume and not os.path.isfile(journal):
        raise UserError(f"--resume: no journal {journal!r} (an interrupted study with --out {out!r} leaves one)")
    if not resume and os.path.exists(journal):
        raise UserError(f"--out {out!r}: {journal!r} is the journal of an interrupted study: --resume to finish it, "
                        "or remove it to start afresh")
    stem = os.path.splitext(out)[0]
    csv, worst = f"{stem}_samples.csv", f"{stem}-worst"
    if os.path.isdir(csv):
        raise UserError(f"--out {out!r}: {csv!r} (the samples table) is a directory")
    if os.path.exists(worst):
        if not os.path.isdir(worst):
            raise UserError(f"--out {out!r}: {worst!r} (the worst-case folder) exists and is not a folder")
        other = sorted(n for n in os.listdir(worst) if not (n.startswith("worst-") and n.endswith(".toml")))
        if other:
            raise UserError(f"--out {out!r}: {worst!r} holds files this study did not write ({other[0]!r}, …); "
                            "move them or choose another --out")


def _write_samples_csv(path: str, res) -> None:
    import numpy as np

    from ..mission import OUTCOMES as names
    cols = sorted(res.params) + sorted(res.metrics)
    with open(path, "w") as f:
        f.write("sample,status," + ",".join(cols) + "\n")
        for i in range(res.samples):
            vals = [res.params[c][i] if c in res.params else res.metrics[c][i] for c in cols]
            f.write(f"{i},{names[int(res.status[i])]}," + ",".join("" if not np.isfinite(v) else repr(float(v)) for v in vals) + "\n")


def register(sub) -> None:
    """Add ``berthjax montecarlo`` and its flags to the subcommand parsers."""
    mc = sub.add_parser("montecarlo", help="randomised robustness study of a mission scenario (vectorised, sharded)")
    mc.add_argument("scenario", help="mission scenario .toml file or a shipped one (see 'berthjax scenarios'), "
                                     "or 'encounters': random single-ship encounters (traffic, COLREGS)")
    mc.add_argument("--samples", type=int, required=True, help="number of randomised missions")
    mc.add_argument("--seed", type=int, default=0, help="PRNG seed (same seed: same samples, same mc.json)")
    mc.add_argument("--resume", action="store_true",
                    help="finish an interrupted study: the chunks in OUT.journal.jsonl (written as a study runs, removed "
                         "when it ends) are read back, the rest run; the same mc.json as one uninterrupted run")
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
    mc.add_argument("--random-obstacles", type=int, metavar="N",
                    help="add a random field of 1..N unforeseen circles (20-80 m, within 120 m of the route) to every sample and "
                         "judge each sample passable or not (the [montecarlo] random_obstacles)")
    mc.add_argument("--random-polygons", type=float, metavar="F",
                    help="the fraction F (0-1) of those random obstacles that are convex polygons of 3-6 vertices instead of "
                         "circles (the [montecarlo] random_polygons; default 0)")
    mc.add_argument("--gains", help="gains TOML file")
    mc.add_argument("--worst", type=int, default=5, help="write this many worst cases as scenario files (default 5)")
    mc.add_argument("--out", help="write mc.json here (and OUT_samples.csv, OUT-worst/*.toml); default: print it")
    mc.add_argument("--plot", help="write the outcome figure (PNG) here")
    mc.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on stderr")
    mc.set_defaults(func=cmd_montecarlo)
