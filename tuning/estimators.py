"""Gradient estimators for losses of switching closed loops (first order, zeroth order, blended).

The tuners minimise a mean over a batch of scenarios, L(θ) = (1/B) Σ_b ℓ(θ; s_b).  Automatic
differentiation gives ∇ℓ exactly *for the simulation as written*, but a closed loop with switches
(local-space entry/exit, the course test, the rotor's direction, a saturated yaw command, phase
changes) is piecewise smooth: the derivative taken between two switches does not see them move, so
at the scale of an optimiser step it can point the wrong way (the VPM tuner measured
∂L/∂ln A_w0 = +38 where the loss falls with A_w0).  The cure of Suh, Simchowitz, Zhang & Tedrake
(ICML 2022, "Do differentiable simulators give better policy gradients?", §3–4) is to estimate the
gradient of the *smoothed* loss

    L_σ(θ) = E_w[ L(θ + σ w) ],   w ~ N(0, I),

whose switches are blurred over the scale σ, by

* the **zeroth-order** (randomised-smoothing) estimate, unbiased for ∇L_σ, here with antithetic
  pairs (a large variance cut for a loss that is nearly even about θ):
  ĝ⁰ = (1/N) Σ_j [ℓ(θ + σw_j; s_j) − ℓ(θ − σw_j; s_j)] w_j / (2σ);
* the **first-order** estimate at the same points, ĝ¹ = (1/N) Σ_j [∇ℓ(θ + σw_j) + ∇ℓ(θ − σw_j)] / 2,
  of lower variance but biased where the loop switches ("empirical bias");
* their **α-order blend** ĝ^α = α ĝ¹ + (1 − α) ĝ⁰ (the paper's AoBG, §4): α weights the two by
  their estimated variances, α = v⁰ / (v⁰ + v¹) (v the variance of each mean, from the batch), and is
  cut back so that the blend stays within a bias budget γ of the unbiased estimate:
  if α‖ĝ¹ − ĝ⁰‖ > γ − ε then α = max(γ − ε, 0) / ‖ĝ¹ − ĝ⁰‖, with ε the half-width of the zeroth-order
  estimate's 95 % confidence ball (1.96 √v⁰).  The paper leaves γ to the user; berthjax's default is
  γ = ½‖ĝ⁰‖: a bias of at most half the unbiased estimate's length keeps the blend's direction within
  30° of it (asin ½), so a first-order gradient that disagrees with a clearly resolved zeroth-order
  one is mostly dropped, and one that agrees keeps its lower variance.

Each (scenario, perturbation pair) is one sample j = (b, p), N = B·P.  The **loss reported is always
the unperturbed, hard loop's** L(θ) (one more forward pass per scenario), never the smoothed one.
Samples whose loss or gradient is not finite are dropped from the means and counted.

A fourth kind, ``relaxed``, smooths the loop instead of the parameters: the exact gradient of the
loss through the mission with its switches replaced by smooth forms at a temperature τ
(:mod:`berthjax.relaxation`, τ annealed by a cosine from ``temperature`` to ``temperature_final``),
the value still the hard loop's — B rollouts with gradient + B forward.

Costs per estimate, in rollouts: ``ad`` B with gradient; ``smoothed`` 2·B·P forward + B forward;
``blend`` 2·B·P with gradient + B forward.  A forward rollout of the VPM tuner's mission costs about a
quarter of one with gradient on this project's CPU (2.1 s vs 8.8 s for 8 fields of 2,400 s), so at
equal wall time ``smoothed`` with P = 2 costs about as much as ``ad``.

The estimator is selected by :class:`EstimatorConfig`; σ is annealed by a cosine from ``sigma`` to
``sigma_final`` over the run (:func:`sigma_at`), so the tuner sees coarse structure first and the
hard loss at the end.  Everything is a pure function of explicit PRNG keys: a resumed run draws the
same perturbations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from berthjax.pytree import pytree_dataclass

__all__ = ["ESTIMATORS", "EstimatorConfig", "GradientEstimate", "estimate", "sigma_at", "temperature_at", "scale_at",
           "alpha_order_weight"]

ESTIMATORS = ("ad", "smoothed", "blend", "relaxed")
Z95 = 1.959964  # two-sided 95 % normal quantile


@dataclass(frozen=True)
class EstimatorConfig:
    """Which estimator and its scales.  ``sigma`` is in the tuner's unconstrained coordinates (the
    logits of :mod:`berthjax.tuning.vpm`: 0.1 there is about 0.1·(ln hi − ln lo)/4 in ln A);
    ``pairs`` antithetic perturbation pairs per scenario; ``gamma`` the blend's bias budget (None:
    ‖ĝ⁰‖, see the module docstring); ``temperature`` → ``temperature_final`` the annealed τ of the
    ``relaxed`` estimator (:meth:`berthjax.relaxation.Relaxation.at`)."""

    kind: str = "ad"
    sigma: float = 0.1
    sigma_final: float = 0.03
    pairs: int = 2
    gamma: float | None = None
    temperature: float = 1.0
    temperature_final: float = 0.1

    def __post_init__(self):
        if self.kind not in ESTIMATORS:
            raise ValueError(f"unknown gradient estimator {self.kind!r} (one of {', '.join(ESTIMATORS)})")
        for name in ("sigma", "sigma_final", "temperature", "temperature_final"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"estimator {name} = {v!r} must be a positive number")
        if int(self.pairs) != self.pairs or self.pairs < 1:
            raise ValueError(f"estimator pairs = {self.pairs!r} must be a whole number ≥ 1")
        if self.gamma is not None and not (math.isfinite(self.gamma) and self.gamma >= 0.0):
            raise ValueError(f"estimator gamma = {self.gamma!r} must be a non-negative number")


def _cosine(start: float, final: float, k: int, steps: int) -> float:
    frac = 0.0 if steps <= 1 else min(max(k / (steps - 1), 0.0), 1.0)
    return float(final + (start - final) * 0.5 * (1.0 + math.cos(math.pi * frac)))


def sigma_at(cfg: EstimatorConfig, k: int, steps: int) -> float:
    """σ at step ``k`` of ``steps`` (0-based): a cosine from ``cfg.sigma`` to ``cfg.sigma_final``."""
    return _cosine(cfg.sigma, cfg.sigma_final, k, steps)


def temperature_at(cfg: EstimatorConfig, k: int, steps: int) -> float:
    """τ of the ``relaxed`` estimator at step ``k``: a cosine from ``cfg.temperature`` to ``cfg.temperature_final``."""
    return _cosine(cfg.temperature, cfg.temperature_final, k, steps)


def scale_at(cfg: EstimatorConfig, k: int, steps: int) -> float:
    """The smoothing scale :func:`estimate` takes at step ``k``: τ for ``relaxed``, σ otherwise."""
    return temperature_at(cfg, k, steps) if cfg.kind == "relaxed" else sigma_at(cfg, k, steps)


@pytree_dataclass
class GradientEstimate:
    """One estimate.  ``value``: the hard loss L(θ) (batch mean); ``grad``: the estimate (θ's
    pytree); ``aux``: the per-scenario auxiliary output of the loss at θ (batched); ``alpha``: the
    weight on the first-order part (1 for ``ad``, 0 for ``smoothed``); ``nonfinite``: samples dropped
    (non-finite loss or gradient; for ``ad``, 1 if the batch loss or any gradient component was not
    finite — such components are set to 0); ``std_zero`` / ``std_first``: the standard error of each mean
    (√v⁰, √v¹; NaN where not computed)."""

    value: jnp.ndarray
    grad: Any
    aux: Any
    alpha: jnp.ndarray
    nonfinite: jnp.ndarray
    std_zero: jnp.ndarray
    std_first: jnp.ndarray


def alpha_order_weight(g0, g1, var0, var1, gamma=None):
    """The α of the α-order blend (Suh et al. 2022, §4): inverse-variance weight on the first-order
    mean ``g1``, cut back so that α‖g1 − g0‖ ≤ γ − ε (ε = 1.96 √var0); γ = ‖g0‖ unless given.
    ``g0``, ``g1`` are flat vectors; ``var0``, ``var1`` the variances of their means (scalars)."""
    a = var0 / jnp.maximum(var0 + var1, 1e-30)
    a = jnp.where(var0 + var1 > 0.0, a, 0.5)
    gam = 0.5 * jnp.linalg.norm(g0) if gamma is None else jnp.float32(gamma)
    budget = jnp.maximum(gam - Z95 * jnp.sqrt(var0), 0.0)
    diff = jnp.linalg.norm(g1 - g0)
    cut = budget / jnp.maximum(diff, 1e-30)
    return jnp.clip(jnp.where(a * diff > budget, cut, a), 0.0, 1.0)


def _masked_mean_var(x, ok):
    """Mean over finite samples (rows of ``x``) and the variance of that mean (trace, /n(n−1))."""
    n = jnp.sum(ok)
    xs = jnp.where(ok[:, None], x, 0.0)
    mean = jnp.sum(xs, axis=0) / jnp.maximum(n, 1)
    dev = jnp.where(ok[:, None], x - mean, 0.0)
    var = jnp.sum(dev * dev) / jnp.maximum(n * (n - 1), 1)
    return mean, jnp.where(n > 1, var, jnp.inf)


def estimate(cfg: EstimatorConfig, loss: Callable, theta, samples, key, sigma, batch_loss: Callable | None = None,
             relaxed_loss: Callable | None = None) -> GradientEstimate:
    """The gradient of the batch-mean loss at ``theta`` by ``cfg.kind``.

    ``loss(theta, sample) → (ℓ, aux)`` is the per-scenario loss (a scalar) and any auxiliary output;
    ``samples`` a pytree batched on axis 0 (B scenarios); ``key`` the PRNG key of this step's
    perturbations; ``sigma`` the smoothing scale now (a traced scalar is fine).  ``batch_loss(theta,
    samples) → (L, aux)``, if given, is the batch mean the ``ad`` estimate differentiates (a tuner's
    own, so that its plain-AD numbers stay bit-for-bit what they were); by default the mean of
    ``loss`` over ``samples``.  ``relaxed_loss(theta, sample, tau) → (ℓ_τ, aux)`` (``relaxed`` only):
    the same loss through the loop with its switches relaxed at temperature ``tau`` (passed as
    ``sigma``; :mod:`berthjax.relaxation`) — the estimate is its exact batch-mean gradient, the
    value the hard ``loss``'s.  Jittable (``cfg`` static)."""
    batched = jax.vmap(loss, in_axes=(None, 0))
    if cfg.kind == "relaxed":
        if relaxed_loss is None:
            raise ValueError("the relaxed estimator needs relaxed_loss(theta, sample, tau)")
        l_hard, aux = batched(theta, samples)

        def relaxed_mean(th):
            return jnp.mean(jax.vmap(lambda s: relaxed_loss(th, s, sigma)[0])(samples))

        g = jax.grad(relaxed_mean)(theta)
        flat, unravel = ravel_pytree(g)
        ok = jnp.all(jnp.isfinite(flat))
        nan = jnp.float32(jnp.nan)
        return GradientEstimate(jnp.mean(l_hard), unravel(jnp.where(jnp.isfinite(flat), flat, 0.0)), aux, jnp.float32(1.0),
                                (~ok).astype(jnp.int32), nan, nan)
    if cfg.kind == "ad":
        def mean_loss(th):
            l, aux = batched(th, samples)
            return jnp.mean(l), aux

        fn = mean_loss if batch_loss is None else (lambda th: batch_loss(th, samples))
        (value, aux), g = jax.value_and_grad(fn, has_aux=True)(theta)
        flat, unravel = ravel_pytree(g)
        ok = jnp.all(jnp.isfinite(flat)) & jnp.isfinite(value)
        g = unravel(jnp.where(jnp.isfinite(flat), flat, 0.0))
        nan = jnp.float32(jnp.nan)
        return GradientEstimate(value, g, aux, jnp.float32(1.0), (~ok).astype(jnp.int32), nan, nan)

    flat0, unravel = ravel_pytree(theta)
    d = flat0.shape[0]
    l_hard, aux = batched(theta, samples)
    value = jnp.mean(l_hard)
    b = jax.tree_util.tree_leaves(samples)[0].shape[0]
    p = int(cfg.pairs)
    if b * p < 2:
        raise ValueError(f"the {cfg.kind} estimator needs at least two samples (batch × pairs = {b} × {p})")
    w = jax.random.normal(key, (b, p, d), flat0.dtype)
    rep = jax.tree_util.tree_map(lambda a: jnp.repeat(a, p, axis=0), samples)  # sample j = (b, p), b-major
    w = w.reshape(b * p, d)
    sig = jnp.asarray(sigma, flat0.dtype)

    def at(flat, s):
        return loss(unravel(flat), s)[0]

    if cfg.kind == "smoothed":
        lp = jax.vmap(at)(flat0 + sig * w, rep)
        lm = jax.vmap(at)(flat0 - sig * w, rep)
        g0j = ((lp - lm) / (2.0 * sig))[:, None] * w
        ok = jnp.isfinite(lp) & jnp.isfinite(lm) & jnp.all(jnp.isfinite(g0j), axis=1)
        g0, v0 = _masked_mean_var(g0j, ok)
        nan = jnp.float32(jnp.nan)
        return GradientEstimate(value, unravel(g0), aux, jnp.float32(0.0), jnp.sum(~ok).astype(jnp.int32), jnp.sqrt(v0), nan)

    vg = jax.vmap(jax.value_and_grad(at))
    lp, gp = vg(flat0 + sig * w, rep)
    lm, gm = vg(flat0 - sig * w, rep)
    g0j = ((lp - lm) / (2.0 * sig))[:, None] * w
    g1j = 0.5 * (gp + gm)
    ok = (jnp.isfinite(lp) & jnp.isfinite(lm) & jnp.all(jnp.isfinite(g0j), axis=1) & jnp.all(jnp.isfinite(g1j), axis=1))
    g0, v0 = _masked_mean_var(g0j, ok)
    g1, v1 = _masked_mean_var(g1j, ok)
    alpha = alpha_order_weight(g0, g1, v0, v1, cfg.gamma)
    g = alpha * g1 + (1.0 - alpha) * g0
    return GradientEstimate(value, unravel(g), aux, alpha, jnp.sum(~ok).astype(jnp.int32), jnp.sqrt(v0), jnp.sqrt(v1))
