"""``berthjax record TRIAL``: run a sea trial on a (hidden, optionally perturbed) ship and write its
manoeuvring log (the CSV ``berthjax identify`` reads)."""

from __future__ import annotations

import argparse
import math
import sys

from .common import UserError, _check_outputs, _parse_floats, _text_writer, _write_together


def cmd_record(args: argparse.Namespace) -> int:
    from ..scenario_file import ScenarioError, check_seed
    from ..ship_parameters import TRIALS

    if args.trial not in TRIALS:
        raise UserError(f"unknown sea trial {args.trial!r} (known: {', '.join(TRIALS)})")
    _check_outputs(args, ("out", "truth_out"), inputs=(args.ship, args.true_ship))
    try:
        check_seed("--seed", args.seed)
    except ScenarioError as e:
        raise UserError(str(e)) from None
    if not (math.isfinite(args.duration) and 10 * args.log_dt <= args.duration <= 86400):
        raise UserError(f"--duration {args.duration:g} s must lie in [{10 * args.log_dt:g}, 86400] s")
    if not (math.isfinite(args.log_dt) and 0.1 <= args.log_dt <= 60 and abs(round(args.log_dt * 10) - args.log_dt * 10) < 1e-9):
        raise UserError(f"--log-dt {args.log_dt:g} s must be a multiple of 0.1 s in [0.1, 60]")
    if args.perturb is not None and not (math.isfinite(args.perturb) and 0 <= args.perturb <= 0.9):
        raise UserError(f"--perturb {args.perturb:g} must lie in [0, 0.9] (a relative change)")
    if args.perturb is not None and args.true_ship:
        raise UserError("give --true-ship or --perturb, not both")
    if not math.isfinite(args.heading):
        raise UserError(f"--heading must be finite, got {args.heading}")
    current = _parse_floats(args.current, (2,), "--current") if args.current else [0.0, 0.0]
    wind = _parse_floats(args.wind, (2,), "--wind") if args.wind else [0.0, 0.0]
    if math.hypot(*current) > 3.0:
        raise UserError(f"--current {args.current}: more than 3 m/s")
    if not 0 <= wind[0] <= 40:
        raise UserError(f"--wind speed {wind[0]:g} m/s must lie in [0, 40]")

    import jax.numpy as jnp
    import numpy as np

    from ..sea_trials import SensorNoise, TrialTruth, record
    from ..ship_parameters import DEFAULT_SPEC, apply, check_names, fitted_spec
    from ..ship_spec import ShipSpec, load_ship_file, ship_table, water_current
    from ..shiplog import write_log

    try:
        nominal_spec: ShipSpec = load_ship_file(args.ship) if args.ship else DEFAULT_SPEC
        nominal = nominal_spec.build(args.ship or "ship")
        if args.true_ship:
            true_spec = load_ship_file(args.true_ship)
            truth = TrialTruth(true_spec.build(args.true_ship), current=tuple(np.add(current, water_current(args.true_ship))))
        else:
            names = check_names(args.params.split(",")) if args.params is not None else ()
            rng = np.random.default_rng(args.seed + 7919)
            f = args.perturb or 0.0
            theta = np.array([rng.uniform(-f, f) if n.startswith("current") else math.log(rng.uniform(1 - f, 1 + f)) for n in names])
            if names:
                ship, cs, cur = apply(jnp.asarray(theta, jnp.float32), names, nominal)
                ship.validate()
                truth = TrialTruth(ship, tuple(float(c) for c in cs), tuple(float(c) + d for c, d in zip(cur, current)))
                true_spec = fitted_spec(theta, names, nominal, nominal_spec, name=f"{nominal_spec.name} (hidden truth)")
            else:
                truth, true_spec = TrialTruth(nominal, current=tuple(current)), nominal_spec
        noise = SensorNoise.none() if args.no_noise else SensorNoise()
        log = record(args.trial, truth, nominal, duration=args.duration, log_dt=args.log_dt, heading_deg=args.heading,
                     wind_speed=wind[0], wind_from_deg=wind[1], noise=noise, seed=args.seed)
    except (ScenarioError, ValueError) as e:
        raise UserError(str(e)) from None
    comments = {"noise": "none" if args.no_noise else "position 0.5 m, heading 0.2 deg, speed 0.05 m/s, yaw rate 0.02 deg/s, "
                "azimuth angle 0.5 deg, thrust 2 %"}
    files = [(args.out, lambda tmp: write_log(tmp, log, comments))]
    if args.truth_out:
        text = ship_table(true_spec) + f"\n[water]\ncurrent_north = {truth.current[0]!r}\ncurrent_east = {truth.current[1]!r}\n"
        files.append((args.truth_out, _text_writer(text)))
    _write_together(files)  # the log and its truth: both or neither
    if not args.quiet:
        print(f"record {args.trial}: {len(log)} samples over {log.duration_s:.0f} s -> {args.out}", file=sys.stderr)
    return 0


def register(sub) -> None:
    """Add ``berthjax record`` and its flags to the subcommand parsers."""
    from ..ship_parameters import TRIALS

    r = sub.add_parser("record", help="run a sea trial (turning circle, zig-zag, crash stop, DP box, sway step) and write its log")
    r.add_argument("trial", help=f"the manoeuvre: {', '.join(TRIALS)}")
    r.add_argument("--out", required=True, help="the log to write (CSV, the format of berthjax.shiplog)")
    r.add_argument("--duration", type=float, default=1800.0, help="seconds (default 1800)")
    r.add_argument("--log-dt", type=float, default=1.0, help="control and log period, s (default 1)")
    r.add_argument("--seed", type=int, default=0, help="sensor noise and --perturb draws (default 0)")
    r.add_argument("--ship", help="the nominal ship (a TOML file with a [ship] table; default the seed's ship)")
    r.add_argument("--true-ship", help="the hidden true ship (a ship file; its [water] current is added)")
    r.add_argument("--perturb", type=float, help="hide a true ship whose --params differ from nominal by up to this fraction")
    r.add_argument("--params", help="comma-separated parameters --perturb changes (see berthjax identify -h)")
    r.add_argument("--truth-out", help="write the hidden true ship here (a ship file)")
    r.add_argument("--current", help="N,E current in m/s (default 0,0)")
    r.add_argument("--wind", help="SPEED,FROM_DEG mean wind (default calm)")
    r.add_argument("--heading", type=float, default=0.0, help="initial heading, deg (default 0)")
    r.add_argument("--no-noise", action="store_true", help="log the true state without sensor noise")
    r.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    r.set_defaults(func=cmd_record)
