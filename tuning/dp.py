"""Gradient tuning of the DP berthing controller through the simulator (optax).

The DP law (thesis eq. 7.5, :func:`berthjax.dp.dp_control`) and the third-order reference model
(eq. 7.1) are tuned on sideways berthing steps *with thrust allocation in the loop*, randomised
over step size (50–150 m), heading step (−10°…10°), current (0–0.3 m/s, any direction) and wind
(0–10 m/s, any direction).  Parameters are unconstrained logarithms of the gains and of the
reference model's natural frequencies, so every gain stays positive by construction.

Loss per rollout (all terms dimensionless, averaged over the batch):

* heading deviation from the reference, mean of (ψ − ψ_d)² and a soft maximum (log-sum-exp
  at 1/20°) — the thesis's failure: the bow tunnel's yaw moment while swaying,
* position and heading error at the end, and their mean over the last third of the run
  (settling), and the sway speed near the final pose (weighted by a smooth 5 m window);
* optionally (``quay_weight`` > 0) a hinge on the *largest* sway speed within 5 m of the final pose:
  ``quay_weight · (max(0, v̂ − 0.09 m/s) / 0.01 m/s)²`` with v̂ a soft maximum (log-sum-exp at
  2 mm/s) of |v| under a sigmoid window that is 0.95 at 5 m (centre 5.75 m, scale 0.25 m;
  :func:`quay_speed_soft_max`) — issue 6's fender-contact target is |v| ≤ 0.1 m/s there, a worst
  case over the approach, which the time-mean term above weighs only weakly (the shipped
  :meth:`berthjax.dp.DPGains.tuned_with_ta` was tuned without it and misses 0.1 m/s on 38 of 100
  held-out steps; ``scenarios/gains/dp_quay.toml`` was tuned with it).

Each rollout step is wrapped in :func:`jax.checkpoint`, so reverse mode stores only the scan carry
per step (a 6000-step gradient of a batch of 8 fits in well under 1 GB).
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

from berthjax._xp import wrap_angle
from berthjax.control import run
from berthjax.dp import DPGains, DPTrackingParams, dp_tracking
from berthjax.environment import Environment
from berthjax.pytree import pytree_dataclass
from berthjax.reference_model import RefModelParams
from berthjax.simulate import PlantState, Ship

from .checkpoint import load_checkpoint, run_identity, save_checkpoint

__all__ = ["DPTheta", "theta_from", "to_gains", "sample_batch", "dp_rollout", "dp_loss", "quay_speed_soft_max", "DPTuneConfig",
           "tune_dp", "evaluate_steps", "grid_search", "random_search"]


@pytree_dataclass
class DPTheta:
    """Unconstrained DP parameters: natural logs of Kp, Kd, Ki (3 each, surge/sway/yaw, SI units of
    :class:`berthjax.dp.DPGains`) and logits of the reference model's ω_n (3), bounded to
    [OMEGA_MIN, OMEGA_MAX] rad/s.  The upper bound is physical: near the end of a step the
    reference's speed is about ω·(remaining distance), so ω ≤ 0.02 rad/s keeps the hull's speed
    within 5 m of the quay at or below 0.1 m/s (fender contact speed)."""

    log_kp: jnp.ndarray
    log_kd: jnp.ndarray
    log_ki: jnp.ndarray
    logit_omega: jnp.ndarray


OMEGA_MIN, OMEGA_MAX = 1.0 / 200.0, 1.0 / 50.0

QUAY_SPEED_AIM = 0.09
"""m/s: where the optional quay hinge of :func:`dp_loss` starts (issue 6's limit is 0.1 m/s within
5 m of the berth; 10 mm/s of margin for steps the batch did not draw)."""


def theta_from(gains: DPGains, ref: RefModelParams) -> DPTheta:
    f = lambda a: jnp.log(jnp.maximum(jnp.asarray(a, jnp.float32), 1e-12))  # noqa: E731
    u = jnp.clip((jnp.asarray(ref.omega, jnp.float32) - OMEGA_MIN) / (OMEGA_MAX - OMEGA_MIN), 1e-4, 1 - 1e-4)
    return DPTheta(f(gains.Kp), f(gains.Kd), f(gains.Ki), jnp.log(u) - jnp.log1p(-u))


def to_gains(theta: DPTheta, accel_ff: float = 0.0) -> tuple[DPGains, RefModelParams]:
    g = DPGains(jnp.exp(theta.log_kp), jnp.exp(theta.log_kd), jnp.exp(theta.log_ki), jnp.asarray(accel_ff, jnp.float32))
    omega = OMEGA_MIN + (OMEGA_MAX - OMEGA_MIN) * jax.nn.sigmoid(theta.logit_omega)
    return g, RefModelParams(omega, jnp.ones(3, jnp.float32))


def sample_batch(key, n: int, sway=(50.0, 150.0), heading_deg=(-10.0, 10.0), current=(0.0, 0.3), wind=(0.0, 10.0)):
    """(targets (n, 3) [N, E, ψ] from rest at the origin heading north, Environment with (n,) leaves)."""
    k = jax.random.split(key, 6)
    s = jax.random.uniform(k[0], (n,), minval=sway[0], maxval=sway[1])
    h = jnp.radians(jax.random.uniform(k[1], (n,), minval=heading_deg[0], maxval=heading_deg[1]))
    targets = jnp.stack([jnp.zeros(n), s, h], axis=1)
    env = Environment(jax.random.uniform(k[2], (n,), minval=current[0], maxval=current[1]),
                      jax.random.uniform(k[3], (n,), minval=-math.pi, maxval=math.pi),
                      jax.random.uniform(k[4], (n,), minval=wind[0], maxval=wind[1]),
                      jax.random.uniform(k[5], (n,), minval=-math.pi, maxval=math.pi))
    return targets, env


def dp_rollout(ship: Ship, gains: DPGains, refp: RefModelParams, target, env: Environment, n_steps: int, dt: float = 0.1,
               ideal: bool = False, wind_ff: float = 1.0, checkpoint: bool = True):
    """DP from rest at the origin towards ``target`` through the reference model; returns per-step
    (eta, nu, eta_d) (n_steps, 3) each.  The controller is :func:`berthjax.dp.dp_tracking` with the
    measured-wind feed-forward (the same law as the mission's BERTH phase and ``berthjax run
    dp-step-*``), through the one closed loop (:func:`berthjax.control.run`)."""
    ctrl = dp_tracking(target, dt, ship.vessel, env, wind_ff)
    res = run(ship, ctrl, DPTrackingParams(gains, refp), PlantState.initial(), n_steps, env, dt, ideal, checkpoint=checkpoint)
    _, xs, _, info = res.trajectory
    return xs.eta, xs.nu, info["ref"].eta_d


def _metrics(eta, nu, eta_d, target, dt):
    dev = jnp.abs(wrap_angle(eta[:, 2] - eta_d[:, 2]))
    pos = jnp.sqrt((eta[:, 0] - target[0]) ** 2 + (eta[:, 1] - target[1]) ** 2 + 1e-9)
    head = jnp.abs(wrap_angle(eta[:, 2] - target[2]))
    near = pos <= 5.0
    return dev, pos, head, near


def quay_speed_soft_max(pos, v):
    """Soft maximum (m/s) of the sway speed |v| (m/s) over the steps where the distance ``pos`` (m)
    to the final pose is within 5 m: a sigmoid window that weighs 5 m by 0.95 (centre 5.75 m, scale
    0.25 m — the speed is highest where the ship enters the 5 m circle, so a window centred at 5 m
    would halve the very sample the target is about), and log-sum-exp at 2 mm/s, which over-reads
    the hard maximum by at most 2 mm/s · ln(steps).  Smooth in both, finite at v = 0."""
    w = jax.nn.sigmoid((5.75 - pos) / 0.25)
    return 0.002 * jax.nn.logsumexp(w * jnp.abs(v) / 0.002)


def dp_loss(theta: DPTheta, ship: Ship, targets, envs: Environment, n_steps: int, dt: float = 0.1,
            quay_weight: float = 0.0):
    """Batch-mean loss and a dict of batch metrics (see the module docstring); ``quay_weight`` > 0
    adds the hinge on the largest sway speed within 5 m of the berth."""
    gains, refp = to_gains(theta)

    def one(target, env):
        eta, nu, eta_d = dp_rollout(ship, gains, refp, target, env, n_steps, dt)
        dev, pos, head, near = _metrics(eta, nu, eta_d, target, dt)
        dev_deg = jnp.degrees(dev)
        soft_max = 0.05 * jax.nn.logsumexp(dev_deg / 0.05) - 0.05 * jnp.log(dev_deg.shape[0])
        tail = slice(2 * n_steps // 3, None)
        l = (jnp.mean((dev_deg / 0.25) ** 2) + (soft_max / 0.5) ** 2
             + (pos[-1] / 0.1) ** 2 + (jnp.degrees(head[-1]) / 0.1) ** 2
             + jnp.mean((pos[tail] / 0.5) ** 2) + jnp.mean((jnp.degrees(head[tail]) / 0.5) ** 2)
             + jnp.mean(jax.nn.sigmoid((5.0 - pos) / 1.0) * (nu[:, 1] / 0.1) ** 2) * 10.0)
        vq = quay_speed_soft_max(pos, nu[:, 1])
        if quay_weight:
            l = l + quay_weight * (jax.nn.relu(vq - QUAY_SPEED_AIM) / 0.01) ** 2
        return l, (jnp.max(dev_deg), pos[-1], jnp.degrees(head[-1]), vq)

    losses, (dev_max, pos_end, head_end, vq) = jax.vmap(one)(targets, envs)
    return jnp.mean(jnp.log1p(losses)), {"max_heading_dev_deg": jnp.max(dev_max), "final_pos_err_m": jnp.max(pos_end),
                                         "final_heading_err_deg": jnp.max(head_end), "quay_speed_m_s": jnp.max(vq)}


@dataclass
class DPTuneConfig:
    steps: int = 40
    batch: int = 8
    seed: int = 0
    duration: float = 600.0
    dt: float = 0.1
    lr: float = 0.08
    clip: float = 1.0
    checkpoint_path: str | None = None
    checkpoint_every: int = 5
    ship_id: str = "seed ship"  # which plant is tuned (a resumed run must tune the same one)
    quay_weight: float = 0.0  # weight of dp_loss's hinge on the sway speed within 5 m (0: the shipped set's loss)
    start: str = "pole"  # where theta0 came from ("pole": pole placement; "tuned": DPGains.tuned_with_ta), for resume


def _optimizer(lr: float, steps: int, clip: float):
    """Adam with global-norm clipping and a cosine-decayed learning rate."""
    return optax.chain(optax.clip_by_global_norm(clip), optax.adam(optax.cosine_decay_schedule(lr, steps, alpha=0.1)))


@partial(jax.jit, static_argnames=("n", "batch", "dt", "lr", "steps", "clip", "quay_weight"))
def _update(theta, opt_state, key, ship, n: int, batch: int, dt: float, lr: float, steps: int, clip: float,
            quay_weight: float = 0.0):
    """One optimiser step on a fresh randomised batch (compiled once per configuration)."""
    targets, envs = sample_batch(key, batch)
    (l, met), g = jax.value_and_grad(dp_loss, has_aux=True)(theta, ship, targets, envs, n, dt, quay_weight)
    g = jax.tree_util.tree_map(lambda x: jnp.where(jnp.isfinite(x), x, 0.0), g)
    upd, opt_state = _optimizer(lr, steps, clip).update(g, opt_state, theta)
    return optax.apply_updates(theta, upd), opt_state, l, met


def tune_dp(ship: Ship, theta0: DPTheta, cfg: DPTuneConfig, resume: bool = False,
            progress: Callable[[int, float, dict], None] | None = None, on_step: Callable[[int, DPTheta], None] | None = None):
    """Adam on the log-parameters with global-norm clipping and a cosine-decayed learning rate; a
    fresh randomised batch per step from ``fold_in(seed, step)`` (so a resumed run sees the same
    batches).  Returns (theta, history); checkpoints (plain JSON) every ``checkpoint_every`` steps."""
    n = int(round(cfg.duration / cfg.dt))
    opt = _optimizer(cfg.lr, cfg.steps, cfg.clip)
    theta, opt_state = theta0, opt.init(theta0)
    history: list = []
    k0 = 0
    if resume and cfg.checkpoint_path and os.path.isfile(cfg.checkpoint_path):
        k0, theta, opt_state, history = load_checkpoint(cfg.checkpoint_path, theta, opt_state, run_identity("dp", cfg))

    def update(theta, opt_state, key):
        return _update(theta, opt_state, key, ship, n, cfg.batch, cfg.dt, cfg.lr, cfg.steps, cfg.clip, float(cfg.quay_weight))

    base = jax.random.PRNGKey(cfg.seed)
    t0 = time.perf_counter()
    for k in range(k0, cfg.steps):
        theta, opt_state, l, met = update(theta, opt_state, jax.random.fold_in(base, k))
        rec = {"step": k + 1, "loss": float(l), "wall_s": time.perf_counter() - t0, **{a: float(b) for a, b in met.items()}}
        history.append(rec)
        if on_step is not None:
            on_step(k + 1, theta)
        if progress is not None:
            progress(k + 1, float(l), rec)
        if cfg.checkpoint_path and ((k + 1) % cfg.checkpoint_every == 0 or k + 1 == cfg.steps):
            save_checkpoint(cfg.checkpoint_path, k + 1, theta, opt_state, history, run_identity("dp", cfg))
    return theta, history


@partial(jax.jit, static_argnames=("n_steps",))
def _eval_batch(theta: DPTheta, ship: Ship, targets, envs, n_steps: int):
    gains, refp = to_gains(theta)

    def one(target, env):
        eta, nu, eta_d = dp_rollout(ship, gains, refp, target, env, n_steps, 0.1, checkpoint=False)
        dev, pos, head, near = _metrics(eta, nu, eta_d, target, 0.1)
        settled = (pos <= 0.5) & (jnp.degrees(head) <= 0.5)
        last_bad = jnp.max(jnp.where(~settled, jnp.arange(n_steps), -1))
        return (jnp.degrees(jnp.max(dev)), pos[-1], jnp.degrees(head[-1]),
                jnp.max(jnp.where(near, jnp.abs(nu[:, 1]), 0.0)), (last_bad + 1).astype(jnp.float32) * 0.1)

    return jax.vmap(one)(targets, envs)


def evaluate_steps(theta: DPTheta, ship: Ship, targets, envs, duration: float = 1200.0) -> dict:
    """Per-case metrics: max |ψ − ψ_d| (deg), final position error (m), final heading error (deg),
    max |v| within 5 m of the final pose (m/s), settling time (s; within 0.5 m / 0.5° from then on)."""
    out = jax.device_get(_eval_batch(theta, ship, targets, envs, int(round(duration / 0.1))))
    keys = ("max_heading_dev_deg", "final_pos_err_m", "final_heading_err_deg", "max_sway_speed_near_m_s", "settling_s")
    return {k: np.asarray(v, float) for k, v in zip(keys, out)}


def grid_search(ship: Ship, theta0: DPTheta, targets, envs, n_steps: int, levels=(0.5, 1.0, 2.0), budget_s: float = 60.0):
    """The thesis's method: a grid over Kp and Kd scale factors (all DOFs scaled together) and ω_n,
    evaluating the same loss, until the wall-time budget is spent.  Returns [(wall_s, best_loss)]."""
    f = jax.jit(lambda th: dp_loss(th, ship, targets, envs, n_steps)[0])
    best, trace, t0 = np.inf, [], time.perf_counter()
    for a in levels:
        for b in levels:
            for c in levels:
                th = theta0.replace(log_kp=theta0.log_kp + math.log(a), log_kd=theta0.log_kd + math.log(b),
                                    logit_omega=theta0.logit_omega + math.log(c))
                best = min(best, float(f(th)))
                trace.append((time.perf_counter() - t0, best))
                if trace[-1][0] > budget_s:
                    return trace
    return trace


def random_search(ship: Ship, theta0: DPTheta, targets, envs, n_steps: int, key, spread: float = 1.0, budget_s: float = 60.0):
    """Log-uniform random perturbations of all 12 log-parameters (±spread), same loss and budget."""
    f = jax.jit(lambda th: dp_loss(th, ship, targets, envs, n_steps)[0])
    best, trace, t0 = np.inf, [], time.perf_counter()
    k = 0
    while True:
        leaves, treedef = jax.tree_util.tree_flatten(theta0)
        keys = jax.random.split(jax.random.fold_in(key, k), len(leaves))
        th = jax.tree_util.tree_unflatten(treedef, [x + jax.random.uniform(kk, x.shape, minval=-spread, maxval=spread)
                                                    for x, kk in zip(leaves, keys)])
        best = min(best, float(f(th)))
        trace.append((time.perf_counter() - t0, best))
        k += 1
        if trace[-1][0] > budget_s:
            return trace
