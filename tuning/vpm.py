"""Gradient tuning of the Virtual Potential Method (thesis ch. 6) over random obstacle fields.

Tuned: the amplitudes A_o (m, obstacle potential 6.4), A_r (m, rotor 6.15), A_w0 (m/s²,
saturated waypoint attraction 6.10) and the horizon T (s) of the control derivation 6.23
(the thesis: the 0.1 s sample time, see :mod:`berthjax.vpm`).  All four are bounded by
construction (logistic transforms in log space): A_o ∈ [50, 5000] m, A_r ∈ [100, 20000] m,
A_w0 ∈ [0.01, 3] m/s², T ∈ [0.05, 120] s.  Sensor range (1500 m), FOV (±45°) and the
clustering gap stay at Table 8.2's values: they act through masks and have no gradient.

Fields (:func:`sample_fields`, explicit PRNG keys, ``vmap``-able) on a 12 km straight path
due north, the ship starting on it at 4 m/s, four kinds as in the thesis's §8.3:

0. a single circle (R 80–200 m) 3.5–5.5 km ahead, up to ±80 m off the path (head-on);
1. a cluster of three equal circles (R 60–100 m) with 10–80 m gaps (narrower than the ship's
   beam plus margins — clustering merges them), up to ±100 m off the path;
2. a narrow passage: three pairs of circles (R 80–120 m) 500 m apart along the path, a free
   gap of 350–550 m between the rows, the passage's centre up to ±50 m off the path;
3. two obstacles on the path (R 80–150 m, up to ±100 m off it), 3.5–4.5 km and 6.5–7.5 km ahead.

One rollout is **the mission as it flies** (:func:`berthjax.mission.simulate_mission`, exactly
the program ``berthjax run`` and ``berthjax montecarlo`` run): an open-water mission prepared by
:func:`berthjax.runner.prepare` from :func:`field_spec` — the path 12 km due north, the field's
circles as unforeseen obstacles, the transit phase with its LOS, VPM (course over ground, blocking
test, yaw-rate capability, speed limits) and thrust allocation — for 2400 s at dt = 0.1 s, with the
tuned VPM parameters in ``MissionGains.vpm`` and every other gain the mission's default.  A gains
file the tuner writes therefore changes the mission exactly as it was scored (and the ``vpm-*``
built-ins, which read the same ``vpm`` table into the thesis's open-water loop).  Loss per field
(smooth; averaged over the batch):

* collision: 10·softplus((10 m − c̃)/5 m), c̃ the soft minimum over time of the hull's clearance
  (L × B rectangle, −2 m·log Σ e^{−c/2 m}; a few metres below the true minimum);
* deviation: (ẽ / 300 m)², ẽ the soft maximum over time of |e| (10 m·log Σ e^{|e|/10 m});
* progress: softplus((PROGRESS_M − s_end)/500 m), s_end the distance made good along the path
  (the mission slows to 2 m/s while the VPM steers; 7,000 m in 2400 s is on time, 9,600 m unobstructed).

The soft minimum and maximum are a running ``fold`` of the mission's per-step records (nothing
per step is stored), and every step of the mission's scan is :func:`jax.checkpoint`-ed, so a
24,000-step gradient stores only the carry per step.  Grid search (the thesis's method) and random search over the same bounds
evaluate the same loss on the same fields, for the honest comparison.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from functools import partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from berthjax import mission as M
from berthjax.pytree import pytree_dataclass
from berthjax.relaxation import Relaxation
from berthjax.runner import prepare
from berthjax.scenario_file import MissionSpec
from berthjax.simulate import PlantState, Ship
from berthjax.geometry import Circles
from berthjax.vpm import VPMParams

from .checkpoint import load_checkpoint, run_identity, save_checkpoint
from .estimators import EstimatorConfig, estimate, scale_at

__all__ = ["VPMTheta", "BOUNDS", "theta_from", "to_vpm", "sample_fields", "field_spec", "FieldMission",
           "field_mission", "default_base", "vpm_rollout", "vpm_loss", "field_loss", "relaxed_field_loss", "VPMTuneConfig", "tune_vpm", "evaluate_fields", "grid_search",
           "random_search", "cma_search", "K_MAX", "DURATION_S", "PROGRESS_M"]

K_MAX = 6  # circles per field (padded)
DURATION_S = 2400.0
PATH_LENGTH = 12000.0
PROGRESS_M = 7000.0  # distance made good in DURATION_S that counts as on time (m): 2.9 m/s on average
BOUNDS = {"A_o": (50.0, 5000.0), "A_r": (100.0, 20000.0), "A_w0": (0.01, 3.0), "horizon": (0.05, 120.0)}


@pytree_dataclass
class VPMTheta:
    """Unconstrained parameters: logits of ln A_o, ln A_r, ln A_w0, ln T within :data:`BOUNDS`."""

    z_Ao: jnp.ndarray
    z_Ar: jnp.ndarray
    z_Aw: jnp.ndarray
    z_T: jnp.ndarray


def _z(v, name):
    lo, hi = (math.log(b) for b in BOUNDS[name])
    u = (jnp.log(jnp.asarray(v, jnp.float32)) - lo) / (hi - lo)
    u = jnp.clip(u, 1e-4, 1 - 1e-4)
    return jnp.log(u) - jnp.log1p(-u)


def _v(z, name):
    lo, hi = (math.log(b) for b in BOUNDS[name])
    return jnp.exp(lo + (hi - lo) * jax.nn.sigmoid(z))


def theta_from(vpm: VPMParams) -> VPMTheta:
    return VPMTheta(_z(vpm.A_o, "A_o"), _z(vpm.A_r, "A_r"), _z(vpm.A_w0, "A_w0"), _z(vpm.horizon, "horizon"))


def to_vpm(theta: VPMTheta, base: VPMParams) -> VPMParams:
    return base.replace(A_o=_v(theta.z_Ao, "A_o"), A_r=_v(theta.z_Ar, "A_r"), A_w0=_v(theta.z_Aw, "A_w0"),
                        horizon=_v(theta.z_T, "horizon"))


def field_spec(duration: float = DURATION_S, circles=()) -> MissionSpec:
    """The fields' mission as a scenario: open water, the ship at the origin heading north at
    4 m/s, the berth (facing east) 100 m past the path's end, so the planned path is the 12 km
    leg due north; ``circles`` (north, east, radius) are its unforeseen obstacles.  Written out
    (:func:`berthjax.scenario_file.spec_to_toml`), ``berthjax run`` flies what the tuner scored."""
    return MissionSpec(name="vpm-field", duration=float(duration), start={"north": 0.0, "east": 0.0, "heading_deg": 0.0,
                                                                          "speed": 4.0},
                       berth={"north": PATH_LENGTH + 100.0, "east": 0.0, "heading_deg": 90.0},
                       circles=[tuple(float(v) for v in c) for c in circles])


@pytree_dataclass
class FieldMission:
    """The prepared field mission (plant, world without obstacles, gains, parameters, start)."""

    ship: Ship
    world: M.MissionWorld
    gains: M.MissionGains
    params: M.MissionParams
    x0: PlantState


def field_mission(ship: Ship | None = None, duration: float = DURATION_S) -> FieldMission:
    """:func:`field_spec` prepared once by :func:`berthjax.runner.prepare` (the fields only change
    the world's circles)."""
    prep = prepare(field_spec(duration), ship)
    return FieldMission(prep.ship, prep.world, prep.gains, prep.params, prep.x0)


def _one_field(key, kind):
    ks = jax.random.split(key, 8)
    U = lambda k, lo, hi, shape=(): jax.random.uniform(k, shape, minval=lo, maxval=hi)  # noqa: E731
    cen = jnp.zeros((K_MAX, 2))
    rad = jnp.ones(K_MAX)
    # 0: single head-on
    c0 = cen.at[0].set(jnp.stack([U(ks[0], 3500.0, 5500.0), U(ks[1], -80.0, 80.0)]))
    r0 = rad.at[0].set(U(ks[2], 80.0, 200.0))
    m0 = jnp.arange(K_MAX) < 1
    # 1: cluster of three (equilateral triangle, side 2r + gap)
    r = U(ks[2], 60.0, 100.0)
    rho = (2 * r + U(ks[3], 10.0, 80.0)) / math.sqrt(3.0)
    th = U(ks[4], 0.0, 2 * math.pi) + jnp.arange(3) * (2 * math.pi / 3)
    mid = jnp.stack([U(ks[0], 3500.0, 5500.0), U(ks[1], -100.0, 100.0)])
    c1 = cen.at[:3].set(mid[None, :] + rho * jnp.stack([jnp.cos(th), jnp.sin(th)], axis=-1))
    r1 = rad.at[:3].set(r)
    m1 = jnp.arange(K_MAX) < 3
    # 2: narrow passage, three pairs
    r = U(ks[2], 80.0, 120.0)
    half = 0.5 * U(ks[3], 350.0, 550.0) + r
    n0 = U(ks[0], 3500.0, 4500.0) + 500.0 * jnp.arange(3)
    off = U(ks[1], -50.0, 50.0)
    c2 = jnp.concatenate([jnp.stack([n0, off - half + 0 * n0], -1), jnp.stack([n0, off + half + 0 * n0], -1)])
    r2 = jnp.full(K_MAX, r)
    m2 = jnp.ones(K_MAX, bool)
    # 3: two obstacles on the path
    c3 = cen.at[:2].set(jnp.stack([jnp.stack([U(ks[0], 3500.0, 4500.0), U(ks[1], -100.0, 100.0)]),
                                   jnp.stack([U(ks[5], 6500.0, 7500.0), U(ks[6], -100.0, 100.0)])]))
    r3 = rad.at[:2].set(U(ks[7], 80.0, 150.0, (2,)))
    m3 = jnp.arange(K_MAX) < 2
    sel = lambda *xs: jnp.select([kind == i for i in range(4)], list(xs))  # noqa: E731
    return Circles(sel(c0, c1, c2, c3), sel(r0, r1, r2, r3), sel(m0, m1, m2, m3).astype(bool))


def sample_fields(key, n: int, kinds=None):
    """(Circles batched over n fields, kinds (n,) int32): kind i = (seed-independent) i mod 4
    unless ``kinds`` is given, so every batch holds each kind equally."""
    kinds = jnp.arange(n, dtype=jnp.int32) % 4 if kinds is None else jnp.asarray(kinds, jnp.int32)
    return jax.vmap(_one_field)(jax.random.split(key, n), kinds), kinds


def _fold(acc, rec):
    """Running soft-min / min of the hull clearance and soft-max / max of |e| over the mission's steps."""
    lse_c, lse_e, cmin, emax = acc
    ae = jnp.abs(rec.e)
    return (jnp.logaddexp(lse_c, -rec.clearance / 2.0), jnp.logaddexp(lse_e, ae / 10.0), jnp.minimum(cmin, rec.clearance),
            jnp.maximum(emax, ae))


def vpm_rollout(vpm: VPMParams, fm: FieldMission, circles: Circles, n_steps: int, ideal: bool = False, dt: float = 0.1,
                relax: Relaxation | None = None):
    """One field's mission with ``vpm`` in the mission's gains.  Returns a dict of scalars: soft-min
    and min hull clearance (m; to the obstacles and land), soft-max and max |e| (m), distance made
    good along the path (m), and the mission's status code (:data:`berthjax.mission.STATUSES`).
    ``relax``: the VPM's switches relaxed (:mod:`berthjax.relaxation`; None: the mission as it flies)."""
    gains = fm.gains.replace(vpm=vpm, relax=relax)
    world = fm.world.replace(circles=circles)
    m0 = M.mission_init(fm.ship, world, gains, fm.x0, M.TRANSIT, n_steps)
    z = jnp.float32(0.0)
    acc0 = (jnp.float32(-jnp.inf), jnp.float32(-jnp.inf), jnp.float32(jnp.inf), z)
    (x, m, _, acc), _ = M.simulate_mission(fm.ship, world, gains, fm.params, fm.x0, m0, None, n_steps, dt, ideal, False,
                                           fold=_fold, acc0=acc0)
    lse_c, lse_e, cmin, emax = acc
    return {"soft_clearance_m": -2.0 * lse_c, "min_clearance_m": cmin, "soft_dev_m": 10.0 * lse_e, "max_dev_m": emax,
            "s_end_m": x.eta[0], "status": m.status}


def _field_loss(m):
    collide = 10.0 * jax.nn.softplus((10.0 - m["soft_clearance_m"]) / 5.0)
    dev = (m["soft_dev_m"] / 300.0) ** 2
    progress = jax.nn.softplus((PROGRESS_M - m["s_end_m"]) / 500.0)
    return collide + dev + progress


def vpm_loss(theta: VPMTheta, base: VPMParams, fm: FieldMission, fields: Circles, n_steps: int, ideal: bool = False):
    """(mean loss over the fields, per-field metrics)."""
    vpm = to_vpm(theta, base)
    m = jax.vmap(lambda f: vpm_rollout(vpm, fm, f, n_steps, ideal))(fields)
    return jnp.mean(_field_loss(m)), m


def field_loss(theta: VPMTheta, field: Circles, base: VPMParams, fm: FieldMission, n_steps: int, ideal: bool = False,
               relax: Relaxation | None = None):
    """(one field's loss, its metrics): the per-scenario loss the gradient estimators
    (:mod:`berthjax.tuning.estimators`) perturb; its batch mean is :func:`vpm_loss`.  ``relax``:
    through the relaxed loop (the ``relaxed`` estimator's gradient)."""
    m = vpm_rollout(to_vpm(theta, base), fm, field, n_steps, ideal, relax=relax)
    return _field_loss(m), m


def relaxed_field_loss(theta: VPMTheta, field: Circles, tau, base: VPMParams, fm: FieldMission, n_steps: int, ideal: bool = False):
    """:func:`field_loss` through the loop relaxed at temperature τ (:meth:`Relaxation.at`)."""
    return field_loss(theta, field, base, fm, n_steps, ideal, relax=Relaxation.at(tau))


@dataclass
class VPMTuneConfig:
    steps: int = 12
    batch: int = 8
    seed: int = 0
    duration: float = DURATION_S
    lr: float = 0.1
    clip: float = 1.0
    ideal: bool = False
    resample: bool = False
    pass_margin: float | None = None  # the VPM's course test (None: the mission's own setting)
    estimator: str = "ad"  # the gradient estimator (berthjax.tuning.estimators): ad, smoothed, blend or relaxed
    sigma: float = 0.1  # smoothing scale in the logits, annealed by a cosine to sigma_final
    sigma_final: float = 0.03
    pairs: int = 2  # antithetic perturbation pairs per field (smoothed, blend)
    temperature: float = 1.0  # the relaxed estimator's τ (berthjax.relaxation), annealed to temperature_final
    temperature_final: float = 0.1
    checkpoint_path: str | None = None
    checkpoint_every: int = 1

    def estimator_config(self) -> EstimatorConfig:
        return EstimatorConfig(self.estimator, self.sigma, self.sigma_final, self.pairs, temperature=self.temperature,
                               temperature_final=self.temperature_final)


def _optimizer(lr: float, steps: int, clip: float):
    return optax.chain(optax.clip_by_global_norm(clip), optax.adam(optax.cosine_decay_schedule(lr, steps, alpha=0.2)))


def default_base(ship: Ship, pass_margin: float | None = None) -> VPMParams:
    """The VPM parameters the mission flies by default for ``ship`` (``MissionGains.default``), with
    the course test's margin set if given."""
    v = M.MissionGains.default(ship).vpm
    return v if pass_margin is None else v.replace(pass_margin=jnp.float32(pass_margin))


@partial(jax.jit, static_argnames=("n", "ideal", "lr", "steps", "clip", "est"))
def _update(theta, opt_state, fields, base, fm, key, sigma, n: int, ideal: bool, lr: float, steps: int, clip: float,
            est: EstimatorConfig):
    """One Adam step on the gradient ``est`` estimates; returns (θ', state', the estimate)."""
    e = estimate(est, partial(field_loss, base=base, fm=fm, n_steps=n, ideal=ideal), theta, fields, key, sigma,
                 batch_loss=lambda t, f: vpm_loss(t, base, fm, f, n, ideal),
                 relaxed_loss=partial(relaxed_field_loss, base=base, fm=fm, n_steps=n, ideal=ideal))
    upd, opt_state = _optimizer(lr, steps, clip).update(e.grad, opt_state, theta)
    return optax.apply_updates(theta, upd), opt_state, e


def tune_vpm(cfg: VPMTuneConfig, ship: Ship | None = None, base: VPMParams | None = None, resume: bool = False,
             progress: Callable[[int, float, dict], None] | None = None):
    """Adam (global-norm clip, cosine-decayed rate) from ``base`` (default: the mission's VPM
    parameters, :func:`default_base`, with the course test at ``cfg.pass_margin`` if set) on a training set
    of ``batch`` fields drawn from ``PRNGKey(seed)`` (each kind equally often); with ``resample``
    step k draws fresh fields from ``fold_in(PRNGKey(seed), k)`` instead (stochastic, noisier).
    Either way a resumed run sees the same fields.  ``cfg.estimator`` picks the gradient
    (:mod:`berthjax.tuning.estimators`): ``ad`` the exact derivative of the hard loop (the default),
    ``smoothed`` the antithetic randomised-smoothing estimate with σ from ``cfg.sigma`` annealed to
    ``cfg.sigma_final`` (logit units; perturbations from ``fold_in(fold_in(PRNGKey(seed), 1000003), k)``),
    ``blend`` the α-order blend of the two, ``relaxed`` the exact gradient through the loop with its
    switches relaxed (:mod:`berthjax.relaxation`, τ from ``cfg.temperature`` annealed to
    ``cfg.temperature_final``); the loss recorded is always the hard loop's at θ.
    Returns (VPMParams of the step with the lowest loss, history: per step the loss, the parameters,
    the gradient used, the estimator's α and σ, and ``nonfinite``, the samples whose loss or gradient
    was not finite and were dropped); plain-JSON checkpoints every ``checkpoint_every`` steps."""
    ship = Ship.default() if ship is None else ship
    base = default_base(ship, cfg.pass_margin) if base is None else base
    fm = field_mission(ship, cfg.duration)
    n = int(round(cfg.duration / 0.1))
    opt = _optimizer(cfg.lr, cfg.steps, cfg.clip)
    theta = theta_from(base)
    opt_state = opt.init(theta)
    history: list = []
    k0 = 0
    if resume and cfg.checkpoint_path and os.path.isfile(cfg.checkpoint_path):
        k0, theta, opt_state, history = load_checkpoint(cfg.checkpoint_path, theta, opt_state, run_identity("vpm", cfg))
    root = jax.random.PRNGKey(cfg.seed)
    t0 = time.perf_counter() - (history[-1]["wall_s"] if history else 0.0)
    est = cfg.estimator_config()
    per_step = cfg.batch * {"ad": 1, "relaxed": 2}.get(est.kind, 1 + 2 * est.pairs)  # rollouts per step (forward or with gradient)
    perturb = jax.random.fold_in(root, 1_000_003)  # the perturbations' stream, apart from the fields'
    for k in range(k0, cfg.steps):
        v = to_vpm(theta, base)
        fields = sample_fields(jax.random.fold_in(root, k) if cfg.resample else root, cfg.batch)[0]
        sig = scale_at(est, k, cfg.steps)  # σ, or τ for the relaxed estimator
        new_theta, opt_state, e = _update(theta, opt_state, fields, base, fm, jax.random.fold_in(perturb, k), jnp.float32(sig),
                                          n, cfg.ideal, cfg.lr, cfg.steps, cfg.clip, est)
        l, m = e.value, e.aux
        rec = {"step": k + 1, "loss": float(l), "wall_s": time.perf_counter() - t0, "rollouts": (k + 1) * per_step,
               "collisions": int(np.sum(np.asarray(m["min_clearance_m"]) <= 0.0)),
               "max_dev_m": float(np.max(np.asarray(m["max_dev_m"]))),
               "params": {name: float(getattr(v, name)) for name in BOUNDS}, "z": [float(a) for a in jax.tree_util.tree_leaves(theta)],
               "grad": [float(a) for a in jax.tree_util.tree_leaves(e.grad)], "nonfinite": int(e.nonfinite),
               "estimator": est.kind, ("temperature" if est.kind == "relaxed" else "sigma"): sig, "alpha": float(e.alpha)}
        history.append(rec)
        theta = new_theta
        if cfg.checkpoint_path and ((k + 1) % cfg.checkpoint_every == 0 or k + 1 == cfg.steps):
            save_checkpoint(cfg.checkpoint_path, k + 1, theta, opt_state, history, run_identity("vpm", cfg))
        if progress is not None:
            progress(k + 1, float(l), rec)
    best = min(history, key=lambda r: r["loss"])  # each record holds the parameters its loss was measured at
    return base.replace(**{k: jnp.float32(v) for k, v in best["params"].items()}), history


@partial(jax.jit, static_argnames=("n", "ideal"))
def _eval(vpm, fm, fields, n: int, ideal: bool):
    return jax.vmap(lambda f: vpm_rollout(vpm, fm, f, n, ideal))(fields)


def evaluate_fields(vpm: VPMParams, fields: Circles, ship: Ship | None = None, ideal: bool = False, chunk: int = 64,
                    duration: float = DURATION_S) -> dict:
    """Per-field numpy arrays: min_clearance_m, max_dev_m, s_end_m, status, collided (the mission
    ended ``collided``), arrived (made good :data:`PROGRESS_M`), loss (the tuning loss).  Fields are
    run ``chunk`` at a time (the last chunk padded with copies of the first field)."""
    ship = Ship.default() if ship is None else ship
    fm = field_mission(ship, duration)
    n_f = int(fields.radii.shape[0])
    n = int(round(duration / 0.1))
    outs = []
    for i in range(0, n_f, chunk):
        idx = np.arange(i, i + chunk)
        idx = np.where(idx < n_f, idx, 0)
        part = jax.tree_util.tree_map(lambda a: a[idx], fields)
        m = _eval(vpm, fm, part, n, ideal)
        m["loss"] = _field_loss(m)
        outs.append({k: np.asarray(v)[: min(chunk, n_f - i)] for k, v in m.items()})
    res = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
    res["collided"] = res["status"] == M.COLLIDED
    res["arrived"] = res["s_end_m"] >= PROGRESS_M
    return res


def _search(loss_fn, candidates, budget_s: float, max_evals: int | None = None, progress=None, observe=None):
    """Evaluate ``candidates`` (an iterator of parameter dicts) until the budget or ``max_evals``;
    ``observe(value)`` after each evaluation lets an adaptive iterator (CMA-ES) see the losses."""
    best, trace, t0 = np.inf, [], time.perf_counter()
    best_p = None
    for p in candidates:
        val = float(loss_fn(p))
        if observe is not None:
            observe(val)
        if val < best:
            best, best_p = val, p
        trace.append({"wall_s": time.perf_counter() - t0, "best_loss": best, "evaluations": len(trace) + 1})
        if progress is not None:
            progress(len(trace), val, trace[-1], best_p)
        if trace[-1]["wall_s"] > budget_s or (max_evals is not None and len(trace) >= max_evals):
            break
    return best_p, trace


def _loss_fn(base, ship, fields, n, ideal):
    fm = field_mission(ship, n * 0.1)
    f = jax.jit(lambda v: jnp.mean(_field_loss(jax.vmap(lambda c: vpm_rollout(v, fm, c, n, ideal))(fields))))
    return lambda p: f(base.replace(**{k: jnp.float32(x) for k, x in p.items()}))


def grid_search(fields: Circles, budget_s: float, levels: int = 4, ship: Ship | None = None, base: VPMParams | None = None,
                ideal: bool = False, duration: float = DURATION_S, pass_margin: float = VPMTuneConfig.pass_margin):
    """The thesis's method: a log-spaced grid over (A_o, A_r, A_w0) within :data:`BOUNDS`
    (T = Table 8.2's 0.1 s), the same loss on the same fields and from the same ``base`` as
    :func:`tune_vpm` (default: :func:`default_base`), until
    ``budget_s`` is spent.  Returns (best parameters, trace of (wall_s, best_loss, evaluations))."""
    ship = Ship.default() if ship is None else ship
    base = default_base(ship, pass_margin) if base is None else base
    g = {k: np.geomspace(*BOUNDS[k], levels) for k in ("A_o", "A_r", "A_w0")}
    cands = [{"A_o": a, "A_r": b, "A_w0": c} for a in g["A_o"] for b in g["A_r"] for c in g["A_w0"]]
    order = np.random.default_rng(0).permutation(len(cands))  # a budget cut then samples the whole grid evenly
    return _search(_loss_fn(base, ship, fields, int(round(duration / 0.1)), ideal), [cands[i] for i in order], budget_s)


def random_search(fields: Circles, budget_s: float, seed: int = 0, ship: Ship | None = None, base: VPMParams | None = None,
                  ideal: bool = False, duration: float = DURATION_S, pass_margin: float = VPMTuneConfig.pass_margin,
                  max_evals: int | None = None, progress=None):
    """Log-uniform random samples of all four parameters within :data:`BOUNDS` (draw i is the
    i-th of ``numpy.random.default_rng(seed)``, so a count-limited run is reproducible), same loss,
    fields and base as :func:`grid_search`; stops after ``budget_s`` or ``max_evals``."""
    ship = Ship.default() if ship is None else ship
    base = default_base(ship, pass_margin) if base is None else base
    rng = np.random.default_rng(seed)

    def cands():
        while True:
            yield {k: float(np.exp(rng.uniform(*np.log(BOUNDS[k])))) for k in BOUNDS}

    return _search(_loss_fn(base, ship, fields, int(round(duration / 0.1)), ideal), cands(), budget_s, max_evals, progress)


def cma_search(fields: Circles, budget_s: float, seed: int = 0, ship: Ship | None = None, base: VPMParams | None = None,
               ideal: bool = False, duration: float = DURATION_S, pass_margin: float = VPMTuneConfig.pass_margin,
               sigma0: float = 0.5, max_evals: int | None = None, progress=None):
    """CMA-ES (Hansen's ``cma`` package, its default population 4 + ⌊3 ln 4⌋ = 8 and step-size
    control) over the four logits of :class:`VPMTheta` — bounded by the same logistic transforms, so
    every candidate lies within :data:`BOUNDS` — from :func:`default_base` with initial step
    ``sigma0`` (logits), on the same loss and fields as :func:`random_search`; stops after
    ``budget_s`` or ``max_evals``.  Reproducible from ``seed`` (pycma's seed ``seed + 1``: its 0
    means "from the clock").  Returns (best parameters, trace as :func:`random_search`'s)."""
    try:
        import cma
    except ImportError:  # an optional dependency: pip install 'berthjax[tune]'
        raise ImportError("CMA-ES needs the 'cma' package: pip install 'berthjax[tune]' (or pip install cma)") from None
    ship = Ship.default() if ship is None else ship
    base = default_base(ship, pass_margin) if base is None else base
    loss = _loss_fn(base, ship, fields, int(round(duration / 0.1)), ideal)
    names = ("A_o", "A_r", "A_w0", "horizon")

    def params(z):
        return {k: float(_v(jnp.float32(zi), k)) for k, zi in zip(names, z)}

    z0 = np.asarray(jax.tree_util.tree_leaves(theta_from(base)), np.float64)
    es = cma.CMAEvolutionStrategy(z0, sigma0, {"seed": int(seed) + 1, "verbose": -9, "verb_log": 0, "verb_disp": 0})
    seen: list = []

    def cands():  # one generation asked, evaluated by _search one candidate at a time, told
        while True:
            zs = es.ask()
            seen.clear()
            for z in zs:
                yield params(z)
            es.tell(zs, [v if np.isfinite(v) else 1e30 for v in seen])

    return _search(loss, cands(), budget_s, max_evals, progress, observe=seen.append)
