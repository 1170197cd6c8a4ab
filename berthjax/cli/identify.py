"""``berthjax identify LOG.csv …``: fit the ship's parameters to logged manoeuvres → a ship file
(``[ship]`` table), a report and a figure."""

from __future__ import annotations

import argparse
import json
import math
import sys

from .common import UserError, _check_outputs, _json_clean, _text_writer, _write_together


def cmd_identify(args: argparse.Namespace) -> int:
    from ..scenario_file import ScenarioError
    from ..ship_parameters import DEFAULT_PARAMS, PARAMETERS, check_names
    from ..shooting import IdentifyOptions
    from ..shiplog import LogError, read_log

    _check_outputs(args, ("out", "plot", "report"), inputs=(*args.logs, args.ship, *(args.validate or ())))
    try:
        names = check_names(args.params.split(",")) if args.params is not None else DEFAULT_PARAMS
        opts = IdentifyOptions(dt=args.dt, segment_s=args.segment, use=args.use, max_iter=args.max_iter).check()
    except ValueError as e:
        raise UserError(str(e)) from None
    try:
        logs = [read_log(p) for p in args.logs]
        held = [read_log(p) for p in (args.validate or [])]
    except LogError as e:
        raise UserError(str(e)) from None
    from ..ship_parameters import DEFAULT_SPEC
    from ..ship_spec import load_ship_file, ship_table

    try:
        base = load_ship_file(args.ship) if args.ship else DEFAULT_SPEC
        ship = base.build(args.ship or "ship")
    except ScenarioError as e:
        raise UserError(str(e)) from None
    from ..identify import identify, predict

    n = sum(len(lg) for lg in logs)
    if not args.quiet:
        print(f"identify: {', '.join(names)} from {len(logs)} log(s), {n} samples; compiling the model …", file=sys.stderr, flush=True)

    def progress(it, cost, lam):
        if not args.quiet:
            print(f"identify: iteration {it:2d}  cost {cost:.6g}  (LM damping {lam:.1e})", file=sys.stderr, flush=True)

    try:
        res = identify(logs, names, ship, base, opts, progress=progress)
    except ValueError as e:
        raise UserError(str(e)) from None
    validation, val_json = [], []
    for lg in held:
        cur = (res.estimate.get("current_north", 0.0), res.estimate.get("current_east", 0.0))
        t, eta_fit = predict(lg, res.ship, opts, cur)
        _, eta_nom = predict(lg, ship, opts)
        validation.append((lg, t, eta_fit, eta_nom))
        ok = math.isfinite
        err = lambda e: [math.hypot(a - b, c - d) for a, b, c, d in zip(e[:, 0], lg.eta[:, 0], e[:, 1], lg.eta[:, 1])]  # noqa: E731
        ef, en = [x for x in err(eta_fit) if ok(x)], [x for x in err(eta_nom) if ok(x)]
        val_json.append({"log": lg.name, "rms_position_error_fitted_m": math.sqrt(sum(x * x for x in ef) / len(ef)),
                         "rms_position_error_nominal_m": math.sqrt(sum(x * x for x in en) / len(en))})
    if not args.quiet:
        print(f"identify: {res.iterations} iterations, {'converged' if res.converged else 'NOT converged'}, "
              f"{res.runtime_s:.1f} s (compile {res.compile_s:.1f} s); residual RMS north {res.rms['north']:.3f} m, "
              f"east {res.rms['east']:.3f} m, heading {math.degrees(res.rms['heading']):.3f} deg", file=sys.stderr)
        for k in names:
            p = PARAMETERS[k]
            se = res.se_rel[k]
            spread = f"±{100 * se:.2f} %" if p.log_scaled else f"±{se:.4f} m/s"
            ratio = f" ({res.estimate[k] / res.nominal[k]:.4f} × nominal)" if p.log_scaled else ""
            flag = "" if res.identified[k] else f"  NOT IDENTIFIED: {res.advice[k]}"
            print(f"  {k:18s} {res.estimate[k]:.5g} {p.unit}{ratio} {spread}{flag}", file=sys.stderr)
        for v in val_json:
            print(f"  validation {v['log']}: RMS position error {v['rms_position_error_fitted_m']:.2f} m fitted, "
                  f"{v['rms_position_error_nominal_m']:.2f} m nominal", file=sys.stderr)
    report = _json_clean({**res.to_json(), "logs": [lg.name for lg in logs], "validation": val_json})
    head = "".join(f"# {k} = {res.estimate[k]:.6g} {PARAMETERS[k].unit}, "
                   f"{'relative ' if PARAMETERS[k].log_scaled else ''}standard error {res.se_rel[k]:.3g}"
                   f"{'' if res.identified[k] else ' (NOT identified)'}\n" for k in names)
    text = f"# identified by berthjax identify from {', '.join(lg.name for lg in logs)}\n" + head + ship_table(res.spec)
    if "current_north" in names or "current_east" in names:
        text += (f"\n[water]\ncurrent_north = {res.estimate.get('current_north', 0.0)!r}\n"
                 f"current_east = {res.estimate.get('current_east', 0.0)!r}\n")
    if args.out is None:
        print(text, end="")
    files = [(args.out, _text_writer(text))] if args.out is not None else []
    if args.report is not None:
        files.append((args.report, _text_writer(json.dumps(report, indent=1) + "\n")))
    if args.plot is not None:
        from ..identify_plot import plot_identification

        files.append((args.plot, lambda tmp: plot_identification(res, logs, tmp, validation)))
    _write_together(files)  # the ship file, its report and its figure: all or none
    return 0


def register(sub) -> None:
    """Add ``berthjax identify`` and its flags to the subcommand parsers."""
    from ..ship_parameters import DEFAULT_PARAMS, PARAMETERS

    p = sub.add_parser("identify", help="fit the ship's parameters to logged manoeuvres (system identification)")
    p.add_argument("logs", nargs="+", help="manoeuvring logs (CSV; see berthjax.shiplog for the columns)")
    p.add_argument("--params", help=f"comma-separated parameters to fit (default {','.join(DEFAULT_PARAMS)}; "
                                    f"known: {', '.join(PARAMETERS)})")
    p.add_argument("--ship", help="the nominal ship (TOML file with a [ship] table; default the seed's ship)")
    p.add_argument("--out", help="write the fitted ship file here (default: print it)")
    p.add_argument("--plot", help="write the fit figure here (PNG/PDF/SVG)")
    p.add_argument("--report", help="write the fit report (JSON: estimates, standard errors, correlations) here")
    p.add_argument("--validate", nargs="+", help="held-out logs: predicted from their first state with the fitted ship")
    p.add_argument("--use", choices=("auto", "commands", "feedback"), default="auto",
                   help="drive the model with the logged set-points (through the actuator model) or the feedback")
    p.add_argument("--segment", type=float, default=120.0, help="multiple-shooting segment length, s (default 120)")
    p.add_argument("--dt", type=float, default=0.1, help="model time step, s (default 0.1)")
    p.add_argument("--max-iter", type=int, default=40, help="Levenberg–Marquardt iterations at most (default 40)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_identify)
