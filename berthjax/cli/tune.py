"""``berthjax tune dp|vpm|pathfollow|harbour``: gradient tuners (berthjax.tuning) → a gains file."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from .common import UserError, _atomic_write, _check_count, _check_output, _elapsed_eta

MAX_STEPS = 100_000
"""Optimiser steps (or random-search draws) at most: 100,000 steps of the DP tuner's default batch are ~2 days here."""
MAX_BATCH = 1024
"""Scenarios per step at most: the DP tuner holds ~1.1 MB of rollout per scenario, the VPM tuner ~8 MB
per obstacle field (measured peak RSS: 2.39 GB at batch 8, 2.58 GB at 32), so 1,024 stays near 11 GB."""



def cmd_tune(args: argparse.Namespace) -> int:
    from ..scenario_file import ScenarioError, check_seed

    try:
        check_seed("--seed", args.seed)
    except ScenarioError as e:
        raise UserError(str(e)) from None
    if args.out is None:
        args.out = f"tune-{args.what}.toml"
    _check_output(args.out, "out")
    if not args.out.lower().endswith(".toml"):
        raise UserError(f"--out {args.out!r}: the gains file is TOML; name it .toml")
    if args.checkpoint is not None:
        _check_output(args.checkpoint, "checkpoint")
        if os.path.abspath(args.checkpoint) == os.path.abspath(args.out):
            raise UserError(f"--checkpoint {args.checkpoint!r} is the --out file; give them different names")
    if args.steps is not None:
        _check_count("--steps", args.steps, 1, MAX_STEPS)
    if args.batch is not None:
        _check_count("--batch", args.batch, 1, MAX_BATCH)
    if args.ship and args.what != "dp":
        raise UserError(f"--ship applies to 'tune dp' only (tune {args.what} tunes the mission's own ship)")
    if args.what != "harbour" and any(v is not None for v in (args.scenario, args.weather, args.heldout, args.land_weight)):
        raise UserError(f"--scenario, --weather, --heldout and --land-weight apply to 'tune harbour' only (not tune {args.what})")
    if args.what == "harbour":
        if any(v is not None for v in (args.quay_weight, args.start, args.duration, args.lr)):
            raise UserError("--quay-weight, --start, --duration and --lr apply to 'tune dp' only (not tune harbour)")
        from .tune_harbour import tune_harbour

        return tune_harbour(args)
    if args.what != "vpm" and (args.estimator != "ad" or args.sigma is not None or args.pairs is not None
                               or args.temperature is not None):
        raise UserError(f"--estimator, --sigma, --pairs and --temperature apply to 'tune vpm' only (tune {args.what} uses the exact "
                        "gradient)")
    if args.what != "dp" and any(v is not None for v in (args.quay_weight, args.start, args.duration, args.lr)):
        raise UserError(f"--quay-weight, --start, --duration and --lr apply to 'tune dp' only (not tune {args.what})")
    if args.quay_weight is not None and not (math.isfinite(args.quay_weight) and args.quay_weight >= 0.0):
        raise UserError(f"--quay-weight {args.quay_weight}: must be a finite number ≥ 0")
    if args.duration is not None and not (math.isfinite(args.duration) and 60.0 <= args.duration <= 3600.0):
        raise UserError(f"--duration {args.duration}: the rollout's length must be 60–3600 s")
    if args.lr is not None and not (math.isfinite(args.lr) and 0.0 < args.lr <= 1.0):
        raise UserError(f"--lr {args.lr}: the learning rate must be in (0, 1]")
    if args.what == "pathfollow":
        return _tune_pathfollow(args)
    if args.what == "vpm":
        return _tune_vpm(args)
    if args.method != "adam":
        raise UserError(f"--method {args.method} applies to 'tune vpm' only")
    args.steps = 150 if args.steps is None else args.steps
    args.batch = 16 if args.batch is None else args.batch
    import math as _m

    from ..dp import DPGains
    from ..mission import MissionGains
    from ..reference_model import RefModelParams
    from ..scenario_file import gains_to_toml
    from ..simulate import Ship

    try:
        from berthjax.tuning.dp import DPTuneConfig, evaluate_steps, theta_from, to_gains, tune_dp
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    import jax
    import jax.numpy as jnp

    from ..environment import Environment

    ship, ship_id = Ship.default(), "seed ship"
    if args.ship:  # e.g. the ship `berthjax identify` fitted
        import hashlib

        from ..ship_spec import load_ship_file

        try:
            ship = load_ship_file(args.ship).build(args.ship)
        except ScenarioError as e:
            raise UserError(str(e)) from None
        ship_id = hashlib.sha256(open(args.ship, "rb").read()).hexdigest()[:16]
    ckpt = args.out + ".ckpt.json" if args.checkpoint is None else args.checkpoint
    _check_output(ckpt, "checkpoint")  # a checkpoint in a missing folder fails now, not after the first steps
    if args.resume and not os.path.isfile(ckpt):
        raise UserError(f"--resume: no checkpoint at {ckpt}")
    start = args.start or "pole"
    cfg = DPTuneConfig(steps=args.steps, batch=args.batch, seed=args.seed, checkpoint_path=ckpt, ship_id=ship_id,
                       quay_weight=float(args.quay_weight or 0.0), start=start)
    if args.duration is not None:
        cfg.duration = float(args.duration)
    if args.lr is not None:
        cfg.lr = float(args.lr)
    if start == "tuned":
        theta0 = theta_from(DPGains.tuned_with_ta(), RefModelParams.tuned())
    else:
        theta0 = theta_from(DPGains.pole_placement(ship.vessel, 0.05), RefModelParams.thesis())
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def progress(k, loss, rec):
        bar = "#" * int(30 * k / args.steps) + "-" * (30 - int(30 * k / args.steps))
        print(f"tune dp [{bar}] {k}/{args.steps} loss {loss:.3f}  max |psi - psi_d| {rec['max_heading_dev_deg']:.3f} deg  "
              f"({_elapsed_eta(t0, k / args.steps)})", end="\r" if tty else "\n", file=sys.stderr, flush=True)

    theta, history = tune_dp(ship, theta0, cfg, resume=args.resume, progress=progress)
    if tty:
        print(file=sys.stderr)
    targets = jnp.array([[0.0, 100.0, 0.0], [0.0, 100.0, _m.radians(10.0)]])
    calm = jax.tree_util.tree_map(lambda a: jnp.stack([a, a]).astype(jnp.float32), Environment.calm())
    m = evaluate_steps(theta, ship, targets, calm)
    dp, ref = to_gains(theta)
    g = MissionGains.default(ship).replace(dp=dp, ref=ref)
    extra = ((f" --start {start}" if start != "pole" else "") + (f" --quay-weight {cfg.quay_weight:g}" if cfg.quay_weight else "")
             + (f" --duration {cfg.duration:g}" if args.duration is not None else "") + (f" --lr {cfg.lr:g}" if args.lr is not None else ""))
    comment = (f"berthjax tune dp --steps {args.steps} --batch {args.batch} --seed {args.seed}{extra}: "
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
    steps = 12 if args.steps is None else args.steps
    try:
        from berthjax.tuning.pathfollow import evaluate, thesis_cases, tune_pathfollow
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    from ..low_level import LowLevelGains
    from ..mission import MissionGains
    from ..scenario_file import gains_to_toml
    from ..simulate import Ship

    ship = Ship.default()
    cases = thesis_cases()
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def progress(k, loss, rec):
        bar = "#" * int(30 * (k + 1) / steps) + "-" * (30 - int(30 * (k + 1) / steps))
        los = rec["los"]
        print(f"tune pathfollow [{bar}] {k + 1}/{steps} loss {loss:.3f}  Σe² circle {rec['sum_e2']['pf-circle']:.3g} m²  "
              f"Δ {los['delta']:.0f} m K1 {los['K1']:.4f} kκ {los['k_kappa']:.2f}  ({_elapsed_eta(t0, (k + 1) / steps)})",
              end="\r" if tty else "\n", file=sys.stderr, flush=True)

    los, hist = tune_pathfollow(ship, steps=steps, cases=cases, on_step=progress)
    if tty:
        print(file=sys.stderr)
    ev = evaluate(los, ship, LowLevelGains.thesis(ship), cases)
    g = MissionGains.default(ship).replace(los=los)
    comment = (f"berthjax tune pathfollow --steps {steps}: {time.perf_counter() - t0:.0f} s, {steps * len(cases)} rollouts; "
               f"Δ = {float(los.delta):.1f} m, K1 = {float(los.K1):.5f}, k_kappa = {float(los.k_kappa):.3f}\n"
               + ", ".join(f"{c.name} Σe² {ev[c.name]['sum_e2']:.4g} m² ({'arrived' if ev[c.name]['arrived'] else 'short by %.0f m' % ev[c.name]['shortfall_m']})"
                           for c in cases)
               + f"; pf-circle steady mean |e| {ev['pf-circle']['steady_abs_e_m']:.2f} m (with TA)")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def _tune_vpm(args: argparse.Namespace) -> int:
    steps = 12 if args.steps is None else args.steps
    batch = 8 if args.batch is None else args.batch
    try:
        from berthjax.tuning.vpm import BOUNDS, VPMTuneConfig, evaluate_fields, sample_fields, tune_vpm
    except ImportError:
        raise UserError("the 'tuning' package is not importable (install berthjax with pip install -e .)") from None
    import jax
    import numpy as np

    from ..mission import MissionGains
    from ..scenario_file import gains_to_toml
    from ..simulate import Ship

    ckpt = args.out + ".ckpt.json" if args.checkpoint is None else args.checkpoint
    _check_output(ckpt, "checkpoint")  # a checkpoint in a missing folder fails now, not after the first steps
    if args.resume and args.method != "adam":
        raise UserError(f"--resume applies to --method adam (a {args.method} search is reproducible from its seed)")
    if args.resume and not os.path.isfile(ckpt):
        raise UserError(f"--resume: no checkpoint at {ckpt}")
    if args.method != "adam" and (args.estimator != "ad" or args.sigma is not None or args.pairs is not None
                                  or args.temperature is not None):
        raise UserError(f"--estimator, --sigma, --pairs and --temperature apply to --method adam ({args.method} search uses no "
                        "gradient)")
    if args.estimator in ("ad", "relaxed") and (args.sigma is not None or args.pairs is not None):
        raise UserError(f"--sigma and --pairs apply to --estimator smoothed or blend (--estimator {args.estimator} perturbs nothing)")
    if args.estimator != "relaxed" and args.temperature is not None:
        raise UserError("--temperature applies to --estimator relaxed")
    if args.pairs is not None:
        _check_count("--pairs", args.pairs, 1, 64)
    est = {"estimator": args.estimator}
    if args.temperature is not None:
        if not (0.0 < args.temperature <= 100.0):  # NaN fails too
            raise UserError(f"--temperature {args.temperature!r}: the relaxation's temperature must be in (0, 100]")
        est["temperature"] = args.temperature
        est["temperature_final"] = min(VPMTuneConfig.temperature_final, args.temperature)
    if args.pairs is not None:
        est["pairs"] = args.pairs
    if args.sigma is not None:
        if not (0.0 < args.sigma <= 10.0):  # NaN fails too
            raise UserError(f"--sigma {args.sigma!r}: the smoothing scale must be in (0, 10] (logit units)")
        est["sigma"] = args.sigma
        est["sigma_final"] = min(VPMTuneConfig.sigma_final, args.sigma)
    if args.estimator in ("smoothed", "blend") and batch * est.get("pairs", VPMTuneConfig.pairs) < 2:
        raise UserError(f"--estimator {args.estimator} needs at least two samples (--batch × --pairs ≥ 2)")
    cfg = VPMTuneConfig(steps=steps, batch=batch, seed=args.seed, checkpoint_path=ckpt, **est)
    ship = Ship.default()
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()
    if args.method in ("random", "cma"):
        return _tune_vpm_random(args, cfg, ship, t0, tty)

    def progress(k, loss, rec):
        bar = "#" * int(30 * k / steps) + "-" * (30 - int(30 * k / steps))
        p = rec["params"]
        est = {"ad": "", "relaxed": f"  τ {rec.get('temperature', 0.0):.3f}"}.get(rec["estimator"],
                                                                                f"  σ {rec.get('sigma', 0.0):.3f} α {rec['alpha']:.2f}")
        bad = f"  non-finite {rec['nonfinite']}" if rec["nonfinite"] else ""
        print(f"tune vpm [{bar}] {k}/{steps} loss {loss:.3f}  collisions {rec['collisions']}/{batch}  max dev {rec['max_dev_m']:.0f} m  "
              f"A_o {p['A_o']:.0f} A_r {p['A_r']:.0f} A_w0 {p['A_w0']:.3f} T {p['horizon']:.2f}{est}{bad}  ({_elapsed_eta(t0, k / steps)})",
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
    flags = {"ad": "", "relaxed": f" --estimator relaxed --temperature {cfg.temperature:g}"}.get(
        cfg.estimator, f" --estimator {cfg.estimator} --sigma {cfg.sigma:g} --pairs {cfg.pairs}")
    nonfinite = sum(r["nonfinite"] for r in hist)
    comment = (f"berthjax tune vpm --steps {steps} --batch {batch} --seed {args.seed}{flags}: {time.perf_counter() - t0:.0f} s, "
               f"{hist[-1]['rollouts'] if hist else 0} rollouts, {nonfinite} non-finite samples; "
               + ", ".join(f"{k} = {float(getattr(vpm, k)):.4g}" for k in BOUNDS)
               + f"\n64 held-out random fields (the mission with TA): {int(ev['collided'].sum())} collisions, "
               f"max deviation p50 {np.median(ev['max_dev_m']):.0f} m / max {ev['max_dev_m'].max():.0f} m")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def _tune_vpm_random(args, cfg, ship, t0, tty) -> int:
    """Random search (the method that won at equal wall time in experiments/tune_vpm.py) or CMA-ES
    with --steps evaluations on --batch training fields."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from berthjax.tuning.vpm import BOUNDS, cma_search, default_base, evaluate_fields, random_search, sample_fields

    if args.method == "cma":
        import importlib.util

        if importlib.util.find_spec("cma") is None:
            raise UserError("--method cma needs the 'cma' package: pip install 'berthjax[tune]'")

    from ..mission import MissionGains
    from ..scenario_file import gains_to_toml

    fields, _ = sample_fields(jax.random.PRNGKey(cfg.seed), cfg.batch)

    def progress(k, loss, rec, best):
        bar = "#" * int(30 * k / cfg.steps) + "-" * (30 - int(30 * k / cfg.steps))
        print(f"tune vpm ({args.method}) [{bar}] {k}/{cfg.steps} loss {loss:.3f}  best {rec['best_loss']:.3f}  "
              f"({_elapsed_eta(t0, k / cfg.steps)})", end="\r" if tty else "\n", file=sys.stderr, flush=True)

    search = cma_search if args.method == "cma" else random_search
    best, trace = search(fields, float("inf"), seed=cfg.seed, ship=ship, pass_margin=cfg.pass_margin, max_evals=cfg.steps,
                         progress=progress)
    if tty:
        print(file=sys.stderr)
    vpm = default_base(ship, cfg.pass_margin).replace(**{k: jnp.float32(v) for k, v in best.items()})
    held, _ = sample_fields(jax.random.PRNGKey(10_000 + cfg.seed), 64)
    ev = evaluate_fields(vpm, held, ship)
    g = MissionGains.default(ship).replace(vpm=vpm)
    comment = (f"berthjax tune vpm --method {args.method} --steps {cfg.steps} --batch {cfg.batch} --seed {cfg.seed}: "
               f"{time.perf_counter() - t0:.0f} s, {cfg.steps * cfg.batch} rollouts, best training loss {trace[-1]['best_loss']:.3f}; "
               + ", ".join(f"{k} = {float(getattr(vpm, k)):.4g}" for k in BOUNDS)
               + f"\n64 held-out random fields (the mission with TA): {int(ev['collided'].sum())} collisions, "
               f"max deviation p50 {np.median(ev['max_dev_m']):.0f} m / max {ev['max_dev_m'].max():.0f} m")
    _atomic_write(args.out, lambda tmp: open(tmp, "w").write(gains_to_toml(g, comment)))
    print(comment.replace("\n", "\n  "))
    return 0


def register(sub) -> None:
    """Add ``berthjax tune`` and its flags to the subcommand parsers."""
    t = sub.add_parser("tune", help="tune gains by gradient descent through the simulator (optax)")
    t.add_argument("what", choices=("dp", "vpm", "pathfollow", "harbour"),
                   help="which controller (harbour: the gradient MPC's cost through whole harbour missions)")
    t.add_argument("--steps", type=int, help="optimiser steps (default: dp 150, vpm 12, pathfollow 12; harbour 8 batches of "
                                            "missions)")
    t.add_argument("--batch", type=int, help="randomised scenarios per step (dp default 16, vpm 8 obstacle fields, harbour 8 "
                                            "training fields); pathfollow tunes on the thesis's three paths")
    t.add_argument("--scenario", help="harbour: the shipped harbour mission(s) whose fields it tunes on, comma-separated "
                                      "(default demo; demo,kiel: --batch fields on each)")
    t.add_argument("--weather", help="harbour: calm or weather (0.3 m/s current + 10 m/s wind; the default)")
    t.add_argument("--heldout", type=int, help="harbour: held-out fields flown with the result, per mission (default 16; 0 = none)")
    t.add_argument("--land-weight", type=float, help="harbour: weight of the loss's penalty on the hull's land clearance in "
                                                   "transit under 20 m (default 10; 0: the first comparison's loss)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--ship", help="tune dp for this ship (a ship file, e.g. from berthjax identify; default the seed's ship)")
    t.add_argument("--method", choices=("adam", "random", "cma"), default="adam",
                   help="vpm, harbour: Adam through the rollouts (default; harbour: on the smoothed estimate), random search "
                        "or CMA-ES (pip install 'berthjax[tune]') with --steps loss evaluations (harbour: batches)")
    t.add_argument("--estimator", choices=("ad", "smoothed", "blend", "relaxed"), default="ad",
                   help="vpm, --method adam: the gradient — ad (exact, blind to switches; default), smoothed "
                        "(randomised smoothing, antithetic pairs), blend (α-order, Suh et al. 2022) or relaxed (exact, through "
                        "the loop with its switches smoothed, berthjax.relaxation); see berthjax.tuning.estimators")
    t.add_argument("--sigma", type=float, help="vpm, smoothed/blend: smoothing scale in logit units (default 0.1, annealed to 0.03)")
    t.add_argument("--pairs", type=int, help="vpm, smoothed/blend: antithetic perturbation pairs per field (default 2)")
    t.add_argument("--temperature", type=float, help="vpm, relaxed: the switches' temperature τ (default 1, annealed to 0.1)")
    t.add_argument("--quay-weight", type=float, help="dp: weight of the loss's hinge on the largest sway speed within 5 m of "
                                                   "the berth (default 0, the shipped set's loss; berthjax.tuning.dp.dp_loss)")
    t.add_argument("--start", choices=("pole", "tuned"), help="dp: start from pole placement (default) or from the "
                                                             "mission's tuned set (DPGains.tuned_with_ta)")
    t.add_argument("--duration", type=float, help="dp: seconds per training rollout (default 600; the loss's settling "
                                                 "terms cover its last third)")
    t.add_argument("--lr", type=float, help="dp: Adam's initial learning rate (default 0.08, cosine-decayed)")
    t.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    t.add_argument("--checkpoint", help="checkpoint file (JSON; default OUT.ckpt.json)")
    t.add_argument("--out", help="gains TOML to write (for 'berthjax run ... --gains'; default ./tune-WHAT.toml)")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on stderr")
    t.set_defaults(func=cmd_tune)
