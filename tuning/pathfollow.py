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
improvements equally).  Adam (optax), global-norm clipping; every rollout step is checkpointed.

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

__all__ = ["PFTheta", "theta_from", "to_los", "PFCase", "thesis_cases", "pf_sum_e2", "pf_loss", "tune_pathfollow", "grid_search",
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
def pf_sum_e2(los: LOSParams, ship: Ship, ll: LowLevelGains, path: Path, x0: PlantState, n_steps: int, ideal: bool = False,
              u_d=4.0, dt=0.1):
    """(Σ e² over the samples until the path's end (m²), steady mean |e| over the last 40 % (m)) of one
    rollout of the thesis's path-following loop (LOS 5.1–5.3, yaw-rate 3.7, surge PI 3.9) — the
    controller :func:`berthjax.path_following.path_following` that ``berthjax run pf-*`` flies, through
    the same closed loop (:func:`berthjax.control.run`), checkpointed per step."""
    s_end = path.s[path.n_valid - 1]
    k_steady = int(0.6 * n_steps)

    def fold(acc, k, obs, info):
        e2, steady, n_s = acc
        live = info["s"] < s_end - 1.0
        st = live & (k >= k_steady)
        return e2 + jnp.where(live, info["e"] * info["e"], 0.0), steady + jnp.where(st, jnp.abs(info["e"]), 0.0), \
            n_s + st.astype(jnp.float32)

    z = jnp.float32(0.0)
    ctrl = path_following(path, jnp.asarray(u_d, jnp.float32), ship.vessel, dt)
    res = run(ship, ctrl, PathFollowingParams(los, ll), x0, n_steps, Environment.calm(), dt, ideal, record=False,
              checkpoint=True, fold=fold, acc0=(z, z, z))
    acc, acc_s, n_s = res.acc
    return acc, acc_s / jnp.maximum(n_s, 1.0)


def pf_loss(theta: PFTheta, base: LOSParams, ship: Ship, ll: LowLevelGains, cases: list[PFCase], ideal: bool = False):
    los = to_los(theta, base)
    sums = [pf_sum_e2(los, ship, ll, c.path, c.x0, c.n_steps, ideal)[0] for c in cases]
    return jnp.mean(jnp.log(jnp.stack(sums))), sums


def evaluate(los: LOSParams, ship: Ship, ll: LowLevelGains, cases: list[PFCase], ideal: bool = False) -> dict:
    out = {}
    for c in cases:
        s, steady = pf_sum_e2(los, ship, ll, c.path, c.x0, c.n_steps, ideal)
        out[c.name] = {"sum_e2": float(s), "steady_abs_e_m": float(steady)}
    out["loss"] = float(np.mean([math.log(out[c.name]["sum_e2"]) for c in cases]))
    return out


def tune_pathfollow(ship: Ship | None = None, steps: int = 6, lr: float = 0.6, ideal: bool = False, cases=None,
                    on_step: Callable[[int, float, dict], None] | None = None):
    """Adam on :func:`pf_loss` from the thesis's gains (Table 8.1, k_κ = 1).  Returns (LOSParams,
    history)."""
    ship = Ship.default() if ship is None else ship
    ll = LowLevelGains.thesis(ship)
    base = LOSParams.thesis(ship)
    cases = thesis_cases() if cases is None else cases
    theta = theta_from(base)
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(lr))
    state = opt.init(theta)
    grad_fn = jax.value_and_grad(pf_loss, has_aux=True)
    hist = []
    best = (float("inf"), theta)
    t0 = time.perf_counter()
    for k in range(steps):
        (loss, sums), g = grad_fn(theta, base, ship, ll, cases, ideal)
        g = jax.tree_util.tree_map(lambda a: jnp.where(jnp.isfinite(a), a, 0.0), g)
        loss = float(loss)
        rec = {"step": k, "loss": loss, "sum_e2": {c.name: float(s) for c, s in zip(cases, sums)},
               "los": {n: float(getattr(to_los(theta, base), n)) for n in ("delta", "K1", "k_kappa")},
               "rollouts": (k + 1) * len(cases), "seconds": time.perf_counter() - t0}
        hist.append(rec)
        if loss < best[0]:
            best = (loss, theta)
        if on_step is not None:
            on_step(k, loss, rec)
        upd, state = opt.update(g, state, theta)
        theta = optax.apply_updates(theta, upd)
    return to_los(best[1], base), hist


def grid_search(ship: Ship | None = None, deltas=None, k1s=None, ideal: bool = False, cases=None):
    """The thesis's method: Σe² on a grid of (Δ, K1) pairs (k_κ = 1), per path.  Returns a dict with
    each path's best pair and score, the best pair by the mean-log loss, rollouts and seconds."""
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
            table[(float(d), float(k1))] = [float(pf_sum_e2(los, ship, ll, c.path, c.x0, c.n_steps, ideal)[0]) for c in cases]
    per_path = {}
    for i, c in enumerate(cases):
        key = min(table, key=lambda k: table[k][i])
        per_path[c.name] = {"delta": key[0], "K1": key[1], "sum_e2": table[key][i]}
    mean_log = {k: float(np.mean(np.log(v))) for k, v in table.items()}
    kbest = min(mean_log, key=mean_log.get)
    return {"per_path_best": per_path, "best_pair": {"delta": kbest[0], "K1": kbest[1], "loss": mean_log[kbest],
                                                      "sum_e2": dict(zip([c.name for c in cases], table[kbest]))},
            "rollouts": len(table) * len(cases), "seconds": time.perf_counter() - t0,
            "table": [{"delta": k[0], "K1": k[1], "sum_e2": v} for k, v in table.items()]}
