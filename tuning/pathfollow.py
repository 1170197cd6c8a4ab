"""Gradient tuning of the path-following kinematic controller (thesis §5, eqs. 5.1–5.3).

Tuned: the lookahead Δ (m), the course-error gain K1 (1/s) and a gain k_κ on the curvature
feed-forward κ·U_d of eq. 5.2 (the thesis's §8.2.4 suggests such a gain for the steady offset it
saw on the circle), against the thesis's own metric: Σ_i e_i², the sum of the squared
cross-track error over the time samples (dt = 0.1 s) until the ship reaches the path's end, on
its three paths (§8.2: a straight line with a 500 m initial offset, a circle of R = 1500 m at
4 m/s, the planner's Rijeka path scaled ×10), with thrust allocation in the loop.

Parameters are bounded by construction: Δ = 100…3000 m and k_κ = 0…3 through logistic
transforms, K1 = 10⁻⁴…1 through a logistic in log space.  Loss = mean over the paths of
ln(Σe²) (the three sums differ by orders of magnitude; the logarithm weighs relative
improvements equally) plus a progress term, :func:`progress_penalty` of the path length not
covered within the case's duration (without it, a set that slows in the bends and never reaches
the end wins on Σe²).  Adam (optax), global-norm clipping; every rollout step is checkpointed.

The thesis's method — a grid over (Δ, K1) with k_κ = 1, best pair per path — is
:func:`grid_search`; the comparison counts rollouts (one per path per evaluation; a gradient
evaluation is one rollout plus its reverse pass, ~4× the time, also reported).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from berthjax.control import run
from berthjax.environment import Environment
from berthjax.guidance import LOSParams
from berthjax.low_level import LowLevelGains
from berthjax.path import Path, make_path
from berthjax.path_following import PathFollowingParams, path_following
from berthjax.pytree import pytree_dataclass
from berthjax.simulate import PlantState, Ship

from .estimators import EstimatorConfig, estimate, sigma_at

__all__ = ["PFTheta", "theta_from", "to_los", "PFCase", "thesis_cases", "pf_rollout", "pf_sum_e2", "progress_penalty", "pf_loss", "tune_pathfollow", "grid_search",
           "evaluate"]

DELTA_MIN, DELTA_MAX = 100.0, 3000.0
LOG_K1_MIN, LOG_K1_MAX = math.log(1e-4), math.log(1.0)
KK_MIN, KK_MAX = 0.0, 3.0


@pytree_dataclass
class PFTheta:
    """Unconstrained parameters: logits of Δ, of ln K1 and of k_κ within their bounds."""

    z_delta: jnp.ndarray
    z_k1: jnp.ndarray
    z_kk: jnp.ndarray


def _logit(u):
    u = jnp.clip(u, 1e-4, 1 - 1e-4)
    return jnp.log(u) - jnp.log1p(-u)


def theta_from(los: LOSParams) -> PFTheta:
    f = lambda v, lo, hi: _logit((jnp.asarray(v, jnp.float32) - lo) / (hi - lo))  # noqa: E731
    return PFTheta(f(los.delta, DELTA_MIN, DELTA_MAX), f(jnp.log(los.K1), LOG_K1_MIN, LOG_K1_MAX), f(los.k_kappa, KK_MIN, KK_MAX))


def to_los(theta: PFTheta, base: LOSParams) -> LOSParams:
    s = jax.nn.sigmoid
    return base.replace(delta=DELTA_MIN + (DELTA_MAX - DELTA_MIN) * s(theta.z_delta),
                        K1=jnp.exp(LOG_K1_MIN + (LOG_K1_MAX - LOG_K1_MIN) * s(theta.z_k1)),
                        k_kappa=KK_MIN + (KK_MAX - KK_MIN) * s(theta.z_kk))


@dataclass(frozen=True)
class PFCase:
    name: str
    path: Path
    x0: PlantState
    n_steps: int


def thesis_cases() -> list[PFCase]:
    """The thesis's three §8.2 paths with the built-in scenarios' start poses and durations."""
    from berthjax.path import circle_path, straight_path
    from berthjax.scenarios import rijeka_x10_path

    out = []
    out.append(PFCase("pf-straight", make_path(straight_path((0.0, 0.0), 0.0, 12000.0)),
                      PlantState.initial(0.0, 500.0, 0.0, 4.0), 33000))
    pts = circle_path((0.0, 1500.0), 1500.0, start_angle_deg=270.0, turns=1.25, clockwise=True)
    out.append(PFCase("pf-circle", make_path(pts), PlantState.initial(0.0, 0.0, 0.0, 4.0), 30000))
    p, heading, length = rijeka_x10_path()
    out.append(PFCase("pf-planned", make_path(p, sigma_m=100.0), PlantState.initial(p[0, 0], p[0, 1], heading, 4.0),
                      int(round(length / 4.0 * 1.3 / 0.1))))
    return out


@partial(jax.jit, static_argnames=("n_steps", "ideal"))
def pf_rollout(los: LOSParams, ship: Ship, ll: LowLevelGains, path: Path, x0: PlantState, n_steps: int, ideal: bool = False,
               u_d=4.0, dt=0.1):
    """(Σ e² over the samples until the path's end (m²), steady mean |e| over the last 40 % (m),
    shortfall: the path length not yet covered when the rollout ends (m, 0 when it arrived), soft
    arrival time: Σ dt·sigmoid((s_end − 50 m − s)/10 m), the time spent before the last 50 m (s)) of one
    rollout of the thesis's path-following loop (LOS 5.1–5.3, yaw-rate 3.7, surge PI 3.9) — the
    controller :func:`berthjax.path_following.path_following` that ``berthjax run pf-*`` flies, through
    the same closed loop (:func:`berthjax.control.run`), checkpointed per step."""
    s_end = path.s[path.n_valid - 1]
    k_steady = int(0.6 * n_steps)

    def fold(acc, k, obs, info):
        e2, steady, n_s, s_max, t_soft = acc
        live = info["s"] < s_end - 1.0
        st = live & (k >= k_steady)
        before = jax.nn.sigmoid((s_end - ARRIVAL_BEFORE_M - info["s"]) / ARRIVAL_SOFTNESS_M)
        return (e2 + jnp.where(live, info["e"] * info["e"], 0.0), steady + jnp.where(st, jnp.abs(info["e"]), 0.0),
                n_s + st.astype(jnp.float32), jnp.maximum(s_max, info["s"]), t_soft + dt * before)

    z = jnp.float32(0.0)
    ctrl = path_following(path, jnp.asarray(u_d, jnp.float32), ship.vessel, dt)
    res = run(ship, ctrl, PathFollowingParams(los, ll), x0, n_steps, Environment.calm(), dt, ideal, record=False,
              checkpoint=True, fold=fold, acc0=(z, z, z, jnp.float32(-jnp.inf), z))
    acc, acc_s, n_s, s_max, t_soft = res.acc
    return acc, acc_s / jnp.maximum(n_s, 1.0), jnp.maximum(s_end - 1.0 - s_max, 0.0), t_soft


def pf_sum_e2(los: LOSParams, ship: Ship, ll: LowLevelGains, path: Path, x0: PlantState, n_steps: int, ideal: bool = False,
              u_d=4.0, dt=0.1):
    """(Σ e² (m²), steady mean |e| (m)) of :func:`pf_rollout`."""
    s, steady, _, _ = pf_rollout(los, ship, ll, path, x0, n_steps, ideal, u_d, dt)
    return s, steady


PROGRESS_SCALE_M = 100.0
ARRIVAL_BEFORE_M, ARRIVAL_SOFTNESS_M = 50.0, 10.0  # a step counts as before arrival by sigmoid((s_end − 50 m − s)/10 m)
ARRIVAL_SCALE_S = 30.0


def progress_penalty(shortfall, t_arrive=None, duration=None):
    """shortfall / 100 m + (shortfall / 300 m)² (0 for a rollout that arrived, 1.1 at 100 m short,
    4.2 at 310 m — against ln Σe², where a factor 10 in Σe² is 2.3) plus, with the soft arrival time
    ``t_arrive`` (s: Σ dt·sigmoid((s_end − 50 m − s)/10 m), the time to the last 50 m) and the case's
    ``duration``, 2·softplus((t_arrive − duration)/30 s): 1.4 at the deadline, 0.3 a minute before,
    so the gradient sees an arrival getting late before the shortfall (which has none while the
    ship still arrives) switches on."""
    p = shortfall / PROGRESS_SCALE_M + (shortfall / (3.0 * PROGRESS_SCALE_M)) ** 2
    if t_arrive is not None:
        p = p + 2.0 * jax.nn.softplus((t_arrive - duration) / ARRIVAL_SCALE_S)
    return p


def pf_loss(theta: PFTheta, base: LOSParams, ship: Ship, ll: LowLevelGains, cases: list[PFCase], ideal: bool = False,
            progress_weight: float = 1.0):
    """mean over the paths of ln Σe² + ``progress_weight`` · :func:`progress_penalty` (shortfall at
    each case's duration); aux: (the Σe², the shortfalls).  ``progress_weight = 0`` is the earlier
    loss, on Σe² alone (which a set that slows down and never reaches the end can win)."""
    los = to_los(theta, base)
    outs = [pf_rollout(los, ship, ll, c.path, c.x0, c.n_steps, ideal) for c in cases]
    sums = [o[0] for o in outs]
    short = [o[2] for o in outs]
    pen = [progress_penalty(o[2], o[3], c.n_steps * 0.1) for o, c in zip(outs, cases)]
    per = jnp.log(jnp.stack(sums)) + progress_weight * jnp.stack(pen)
    return jnp.mean(per), (sums, short)


def evaluate(los: LOSParams, ship: Ship, ll: LowLevelGains, cases: list[PFCase], ideal: bool = False,
             progress_weight: float = 1.0) -> dict:
    out = {}
    pen = []
    for c in cases:
        s, steady, short, t_arr = pf_rollout(los, ship, ll, c.path, c.x0, c.n_steps, ideal)
        out[c.name] = {"sum_e2": float(s), "steady_abs_e_m": float(steady), "shortfall_m": float(short), "arrived": bool(short <= 0.0),
                       "arrival_s_soft": float(t_arr), "duration_s": c.n_steps * 0.1}
        pen.append(float(progress_penalty(short, t_arr, c.n_steps * 0.1)))
    out["loss"] = float(np.mean([math.log(out[c.name]["sum_e2"]) + progress_weight * p for c, p in zip(cases, pen)]))
    return out


def tune_pathfollow(ship: Ship | None = None, steps: int = 12, lr: float = 0.3, ideal: bool = False, cases=None,
                    on_step: Callable[[int, float, dict], None] | None = None, progress_weight: float = 1.0,
                    estimator: EstimatorConfig | None = None, seed: int = 0):
    """Adam on :func:`pf_loss` (with its progress term at ``progress_weight``) from the thesis's gains
    (Table 8.1, k_κ = 1), on the gradient ``estimator`` gives (:mod:`berthjax.tuning.estimators`;
    default the exact AD gradient; ``smoothed``/``blend`` perturb the three-path loss as one sample
    with ``estimator.pairs`` antithetic pairs, keys from ``PRNGKey(seed)``).  Returns (LOSParams of
    the step with the lowest loss, history)."""
    ship = Ship.default() if ship is None else ship
    ll = LowLevelGains.thesis(ship)
    base = LOSParams.thesis(ship)
    cases = thesis_cases() if cases is None else cases
    est = EstimatorConfig() if estimator is None else estimator
    if est.kind == "relaxed":
        raise ValueError("the relaxed estimator applies to the VPM tuner (the path follower's loop has no relaxed form)")
    theta = theta_from(base)
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(lr))
    state = opt.init(theta)
    grad_fn = jax.value_and_grad(pf_loss, has_aux=True)
    if est.kind != "ad":
        def whole(th, _):  # the three paths' loss as one sample (their horizons differ: no vmap over cases)
            return pf_loss(th, base, ship, ll, cases, ideal, progress_weight)

        est_fn = jax.jit(lambda th, key, sig: estimate(est, whole, th, jnp.zeros(1), key, sig))
    hist = []
    best = (float("inf"), theta)
    t0 = time.perf_counter()
    for k in range(steps):
        if est.kind == "ad":
            (loss, (sums, short)), g = grad_fn(theta, base, ship, ll, cases, ideal, progress_weight)
            nonfinite = int(sum(int(not np.all(np.isfinite(np.asarray(a)))) for a in jax.tree_util.tree_leaves(g)))
            g = jax.tree_util.tree_map(lambda a: jnp.where(jnp.isfinite(a), a, 0.0), g)
        else:
            e = est_fn(theta, jax.random.fold_in(jax.random.PRNGKey(seed), k), jnp.float32(sigma_at(est, k, steps)))
            loss, (sums, short), g, nonfinite = e.value, jax.tree_util.tree_map(lambda a: a[0], e.aux), e.grad, int(e.nonfinite)
        loss = float(loss)
        rec = {"step": k, "loss": loss, "sum_e2": {c.name: float(s) for c, s in zip(cases, sums)},
               "shortfall_m": {c.name: float(s) for c, s in zip(cases, short)}, "nonfinite": nonfinite,
               "los": {n: float(getattr(to_los(theta, base), n)) for n in ("delta", "K1", "k_kappa")},
               "rollouts": (k + 1) * len(cases) * (1 if est.kind == "ad" else 1 + 2 * est.pairs), "seconds": time.perf_counter() - t0,
               "estimator": est.kind, "grad": [float(a) for a in jax.tree_util.tree_leaves(g)]}
        hist.append(rec)
        if loss < best[0]:
            best = (loss, theta)
        if on_step is not None:
            on_step(k, loss, rec)
        upd, state = opt.update(g, state, theta)
        theta = optax.apply_updates(theta, upd)
    return to_los(best[1], base), hist


def grid_search(ship: Ship | None = None, deltas=None, k1s=None, ideal: bool = False, cases=None, progress_weight: float = 1.0):
    """The thesis's method: Σe² on a grid of (Δ, K1) pairs (k_κ = 1), per path.  Returns a dict with
    each path's best pair and score (Σe² among the pairs that arrive, if any do), the best pair by
    :func:`pf_loss`'s loss (with its progress term at ``progress_weight``), rollouts and seconds."""
    ship = Ship.default() if ship is None else ship
    ll = LowLevelGains.thesis(ship)
    base = LOSParams.thesis(ship)
    cases = thesis_cases() if cases is None else cases
    deltas = np.geomspace(150.0, 2400.0, 8) if deltas is None else deltas
    k1s = np.geomspace(0.001, 0.1, 8) if k1s is None else k1s
    t0 = time.perf_counter()
    table = {}
    for d in deltas:
        for k1 in k1s:
            los = base.replace(delta=jnp.asarray(float(d), jnp.float32), K1=jnp.asarray(float(k1), jnp.float32))
            outs = [pf_rollout(los, ship, ll, c.path, c.x0, c.n_steps, ideal) for c in cases]
            table[(float(d), float(k1))] = ([float(o[0]) for o in outs], [float(o[2]) for o in outs],
                                            [float(progress_penalty(o[2], o[3], c.n_steps * 0.1)) for o, c in zip(outs, cases)])
    per_path = {}
    for i, c in enumerate(cases):
        arrived = [k for k in table if table[k][1][i] <= 0.0] or list(table)
        key = min(arrived, key=lambda k: table[k][0][i])
        per_path[c.name] = {"delta": key[0], "K1": key[1], "sum_e2": table[key][0][i], "shortfall_m": table[key][1][i]}
    mean_log = {k: float(np.mean(np.log(v[0]) + progress_weight * np.asarray(v[2]))) for k, v in table.items()}
    kbest = min(mean_log, key=mean_log.get)
    return {"per_path_best": per_path, "best_pair": {"delta": kbest[0], "K1": kbest[1], "loss": mean_log[kbest],
                                                      "sum_e2": dict(zip([c.name for c in cases], table[kbest][0])),
                                                      "shortfall_m": dict(zip([c.name for c in cases], table[kbest][1]))},
            "rollouts": len(table) * len(cases), "seconds": time.perf_counter() - t0,
            "table": [{"delta": k[0], "K1": k[1], "sum_e2": v[0], "shortfall_m": v[1], "loss": mean_log[k]} for k, v in table.items()]}
