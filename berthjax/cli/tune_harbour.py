"""``berthjax tune harbour``: the gradient MPC's cost tuned through whole harbour missions on random
unforeseen-obstacle fields (:mod:`berthjax.tuning.harbour`) → a gains file with a ``[gmpc]`` table."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from .common import UserError, _atomic_write, _check_count, _check_output, _elapsed_eta

HELD_OUT_SEED = 10_000  # held-out fields come from seed HELD_OUT_SEED + --seed: never a training draw


def tune_harbour(args: argparse.Namespace) -> int:
    steps = 8 if args.steps is None else args.steps
    batch = 8 if args.batch is None else args.batch
    _check_count("--batch", batch, 1, 64, "training fields")
    if args.estimator not in ("ad", "smoothed") or args.temperature is not None:
        raise UserError("tune harbour: the gradient is the smoothed (zeroth-order) estimate only — the mission loop, with the MPC's "
                        "decisions between segments, has no derivative in its cost's parameters; --estimator and --temperature "
                        "do not apply")
    if args.method != "adam" and (args.sigma is not None or args.pairs is not None):
        raise UserError(f"--sigma and --pairs apply to --method adam (a {args.method} search perturbs nothing)")
    if args.pairs is not None:
        _check_count("--pairs", args.pairs, 1, 16)
    if args.sigma is not None and not (0.0 < args.sigma <= 10.0):  # NaN fails too
        raise UserError(f"--sigma {args.sigma!r}: the smoothing scale must be in (0, 10] (logit units)")
    if args.heldout is not None:
        _check_count("--heldout", args.heldout, 0, 1024)
    ckpt = args.out + ".ckpt.json" if args.checkpoint is None else args.checkpoint
    _check_output(ckpt, "checkpoint")
    if args.resume and not os.path.isfile(ckpt):
        raise UserError(f"--resume: no checkpoint at {ckpt}")
    if args.method == "cma":
        import importlib.util

        if importlib.util.find_spec("cma") is None:
            raise UserError("--method cma needs the 'cma' package: pip install 'berthjax[tune]'")
    try:
        from berthjax.tuning.harbour import HarbourTuneConfig, evaluate
        from berthjax.tuning.harbour import tune_harbour as run
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    from ..field_missions import WEATHER, field_set
    from ..mission import MissionGains
    from ..scenario_file import gains_to_toml, shipped_scenarios

    scens = (args.scenario or "demo").split(",")
    for scen in scens:
        if scen not in shipped_scenarios():
            raise UserError(f"--scenario {scen!r}: not a shipped harbour mission (one of {', '.join(sorted(shipped_scenarios()))})")
    if len(set(scens)) != len(scens):
        raise UserError(f"--scenario {args.scenario!r}: a mission named twice")
    weather = args.weather or "weather"
    if weather not in WEATHER:
        raise UserError(f"--weather {weather!r}: one of {', '.join(WEATHER)}")
    land_weight = HarbourTuneConfig.land_weight if args.land_weight is None else args.land_weight
    if not (math.isfinite(land_weight) and 0.0 <= land_weight <= 1000.0):
        raise UserError(f"--land-weight {land_weight!r}: must be a finite number in [0, 1000]")
    kw = {"method": {"adam": "smoothed"}.get(args.method, args.method), "batches": steps, "fields": tuple(range(batch)),
          "seed": args.seed, "checkpoint_path": ckpt, "land_weight": land_weight}
    if args.pairs is not None:
        kw["pairs"] = args.pairs
    if args.sigma is not None:
        kw["sigma"], kw["sigma_final"] = args.sigma, min(HarbourTuneConfig.sigma_final, args.sigma)
    cfg = HarbourTuneConfig(**kw)
    t0 = time.perf_counter()
    quiet = getattr(args, "quiet", False)
    tty = sys.stderr.isatty() and not quiet
    if not quiet:
        print(f"tune harbour: drawing {batch} training fields on {', '.join(scens)} ({weather}) …", file=sys.stderr, flush=True)
    sets = [field_set(scen, batch, args.seed, weather=weather) for scen in scens]

    def progress(k, loss, rec):
        if quiet:
            return
        bar = "#" * int(30 * k / steps) + "-" * (30 - int(30 * k / steps))
        extra = f"  σ {rec['sigma']:.2f}" if "sigma" in rec else ""
        print(f"tune harbour ({cfg.method}) [{bar}] {k}/{steps} loss {loss:.3f}  best {rec['best_loss']:.3f}  collisions "
              f"{rec['collisions']}  missed {rec['missed']}{extra}  ({_elapsed_eta(t0, k / steps)})", end="\r" if tty else "\n",
              file=sys.stderr, flush=True)

    try:
        best, hist = run(sets, cfg, resume=args.resume, progress=progress)
    except ValueError as e:  # a checkpoint of another run
        raise UserError(str(e)) from None
    if tty:
        print(file=sys.stderr)
    n_held = 16 if args.heldout is None else args.heldout
    held = ""
    for scen in scens if n_held else ():
        hs = field_set(scen, n_held, HELD_OUT_SEED + args.seed, weather=weather)
        ev = evaluate(hs, best, land_weight=land_weight)
        held += (f"\n{n_held} held-out fields on {scen} ({weather}, seed {HELD_OUT_SEED + args.seed}): loss {ev['loss'].mean():.3f}, "
                 f"berthed {int(ev['berthed'].sum())} of {int(ev['passable'].sum())} passable, "
                 f"{int((ev['status'] == 'collided').sum())} collisions, obstacle clearance min {ev['clearance_m'].min():.1f} m, "
                 f"land clearance in transit min {ev['land_clearance_m'].min():.1f} m")
    nonfinite = sum(r.get("nonfinite", 0) for r in hist)
    g = MissionGains.default(sets[0].prep.ship).replace(gmpc={k: float(v) for k, v in best.items()})
    comment = (f"berthjax tune harbour --method {args.method} --steps {steps} --batch {batch} --seed {args.seed} "
               f"--scenario {','.join(scens)} --weather {weather} --land-weight {land_weight:g}: {time.perf_counter() - t0:.0f} s, "
               f"{len(hist)} batches, best training loss "
               f"{min(r['best_loss'] for r in hist):.3f}, {nonfinite} non-finite pairs; "
               + ", ".join(f"{k} = {v:.4g}" for k, v in best.items()) + held
               + "\nfly it with a scenario whose avoidance = \"gmpc\": berthjax run FILE --gains THIS")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0
