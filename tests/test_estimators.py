"""Gradient estimators that see switches (berthjax.tuning.estimators), on losses with known answers."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax.tuning.estimators import EstimatorConfig, alpha_order_weight, estimate, sigma_at

SIG = 0.2


def _step_loss(theta, s):
    """A switch at θ = s plus a smooth bowl: ℓ = 1[θ > s] + θ²/2.  AD sees only θ."""
    x = theta["x"]
    return jnp.where(x > s, 1.0, 0.0) + 0.5 * x * x, x


def _smoothed_slope(x, s, sigma):
    """d/dθ E_w[ℓ(θ + σw; s)] for the step loss: the normal density of the switch, plus θ."""
    return math.exp(-0.5 * ((x - s) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi)) + x


def _run(kind, theta, samples, pairs=8, key=0, sigma=SIG, **kw):
    cfg = EstimatorConfig(kind, sigma=sigma, pairs=pairs, **kw)
    return jax.jit(lambda th, s, k: estimate(cfg, _step_loss, th, s, k, sigma))(theta, samples, jax.random.PRNGKey(key))


def test_plain_ad_is_blind_to_the_switch_and_the_smoothed_estimates_see_it():
    theta = {"x": jnp.float32(0.1)}
    s = jnp.zeros(256, jnp.float32)  # every scenario switches at 0, 0.1 to the left of θ
    want = _smoothed_slope(0.1, 0.0, SIG)  # 1.86: the switch dominates the smooth slope (0.1)
    ad = _run("ad", theta, s)
    assert float(ad.grad["x"]) == pytest.approx(0.1) and float(ad.alpha) == 1.0
    zo = _run("smoothed", theta, s)
    assert float(zo.alpha) == 0.0 and int(zo.nonfinite) == 0
    assert abs(float(zo.grad["x"]) - want) < 4.0 * float(zo.std_zero)
    assert float(zo.grad["x"]) == pytest.approx(want, rel=0.1)
    bl = _run("blend", theta, s)
    # the first-order part (≈ 0.1, no variance) disagrees with a clearly resolved zeroth-order one:
    # α is cut from 1 (inverse variance) to the bias budget ½‖ĝ⁰‖ − ε
    g0, g1 = float(zo.grad["x"]), 0.1
    budget = 0.5 * abs(g0) - 1.959964 * float(zo.std_zero)
    assert float(bl.alpha) == pytest.approx(budget / abs(g1 - g0), rel=1e-3) and float(bl.alpha) < 0.6
    assert abs(float(bl.grad["x"]) - g0) == pytest.approx(budget, rel=1e-3)  # bias exactly the budget
    assert float(bl.grad["x"]) > 0.5 * want
    # the loss reported is the hard one at θ, never the smoothed one
    for e in (ad, zo, bl):
        assert float(e.value) == pytest.approx(1.0 + 0.5 * 0.1 ** 2)
        assert np.allclose(np.asarray(e.aux), 0.1)


def test_the_blend_keeps_the_exact_gradient_where_the_loss_is_smooth():
    theta = {"x": jnp.float32(0.7)}
    s = jnp.full(64, 50.0, jnp.float32)  # the switch is far away: the loss is the bowl
    bl = _run("blend", theta, s, pairs=4)
    # the first-order means have no variance here and agree with the zeroth-order one within its
    # confidence ball: the inverse-variance weight, 1, stands
    assert float(bl.alpha) == pytest.approx(1.0)
    assert float(bl.grad["x"]) == pytest.approx(0.7, rel=1e-5)
    zo = _run("smoothed", theta, s, pairs=2)
    # unbiased but noisy (antithetic pairs leave θ·w² per sample): within its own standard error
    assert abs(float(zo.grad["x"]) - 0.7) < 4.0 * float(zo.std_zero)


def test_the_estimate_is_a_pure_function_of_its_key():
    theta = {"x": jnp.float32(0.1)}
    s = jnp.zeros(8, jnp.float32)
    a, b, c = (_run("smoothed", theta, s, pairs=2, key=k) for k in (3, 3, 4))
    assert float(a.grad["x"]) == float(b.grad["x"]) and float(a.grad["x"]) != float(c.grad["x"])


def test_non_finite_samples_are_dropped_and_counted():
    def loss(theta, s):
        x = theta["x"]
        return jnp.where(s > 0.5, jnp.nan, 0.5 * x * x), x

    theta = {"x": jnp.float32(0.3)}
    s = jnp.array([0.0, 1.0, 0.0, 0.0], jnp.float32)  # one scenario in four gives NaN
    for kind in ("smoothed", "blend"):
        cfg = EstimatorConfig(kind, pairs=2)
        e = estimate(cfg, loss, theta, s, jax.random.PRNGKey(0), 0.1)
        assert int(e.nonfinite) == 2  # its two perturbation pairs
        assert np.isfinite(float(e.grad["x"])) and abs(float(e.grad["x"]) - 0.3) < 4.0 * float(e.std_zero)
    e = estimate(EstimatorConfig("ad"), loss, theta, s, jax.random.PRNGKey(0), 0.1)
    assert int(e.nonfinite) == 1 and np.isfinite(float(e.grad["x"]))  # the batch loss is NaN: counted


def test_alpha_rule():
    g0 = jnp.array([1.0, 0.0])
    # equal variances, agreeing estimates: the inverse-variance weight 1/2 stands
    assert float(alpha_order_weight(g0, jnp.array([1.0, 0.01]), 0.01, 0.01)) == pytest.approx(0.5)
    # a first-order mean far from a resolved zeroth-order one is cut back to the bias budget ½‖g0‖ − ε
    a = float(alpha_order_weight(g0, jnp.array([-3.0, 0.0]), 0.01, 1e-6))
    assert a == pytest.approx((0.5 - 1.959964 * 0.1) / 4.0, rel=1e-4)
    assert float(alpha_order_weight(g0, jnp.array([-3.0, 0.0]), 0.01, 1e-6, gamma=1.0)) == pytest.approx((1.0 - 0.196) / 4.0, rel=1e-3)
    # an unresolved zeroth-order mean (its confidence ball is larger than γ) leaves no budget: α = 0
    assert float(alpha_order_weight(g0, jnp.array([-3.0, 0.0]), 1.0, 1e-6)) == 0.0


def test_configuration_is_checked_and_sigma_anneals():
    with pytest.raises(ValueError, match="unknown gradient estimator 'adam'"):
        EstimatorConfig("adam")
    with pytest.raises(ValueError, match="sigma"):
        EstimatorConfig("smoothed", sigma=float("nan"))
    with pytest.raises(ValueError, match="pairs"):
        EstimatorConfig("blend", pairs=0)
    with pytest.raises(ValueError, match="at least two samples"):
        estimate(EstimatorConfig("blend", pairs=1), _step_loss, {"x": jnp.float32(0.0)}, jnp.zeros(1), jax.random.PRNGKey(0), 0.1)
    cfg = EstimatorConfig("smoothed", sigma=0.3, sigma_final=0.05)
    assert sigma_at(cfg, 0, 10) == pytest.approx(0.3) and sigma_at(cfg, 9, 10) == pytest.approx(0.05)
    assert 0.05 < sigma_at(cfg, 4, 10) < 0.3


def test_the_relaxed_estimate_is_the_relaxed_gradient_with_the_hard_value():
    """kind "relaxed": the gradient of the relaxed loss (the switch as σ((θ − s)/τ)) at the τ passed,
    the value the hard loss's; τ anneals by the cosine; the relaxed loss is required."""
    from berthjax.tuning.estimators import scale_at, temperature_at

    def relaxed(theta, s, tau):
        x = theta["x"]
        return jax.nn.sigmoid((x - s) / tau) + 0.5 * x * x, x

    theta, s, tau = {"x": jnp.float32(0.1)}, jnp.zeros(4, jnp.float32), 0.2
    cfg = EstimatorConfig("relaxed")
    e = jax.jit(lambda th: estimate(cfg, _step_loss, th, s, None, jnp.float32(tau), relaxed_loss=relaxed))(theta)
    sg = 1.0 / (1.0 + math.exp(-0.1 / tau))
    assert float(e.grad["x"]) == pytest.approx(sg * (1 - sg) / tau + 0.1, rel=1e-5)
    assert float(e.value) == pytest.approx(1.0 + 0.005) and int(e.nonfinite) == 0
    assert temperature_at(cfg, 0, 5) == 1.0 and temperature_at(cfg, 4, 5) == pytest.approx(0.1)
    assert scale_at(cfg, 4, 5) == temperature_at(cfg, 4, 5) and scale_at(EstimatorConfig("smoothed"), 4, 5) == pytest.approx(0.03)
    with pytest.raises(ValueError, match="needs relaxed_loss"):
        estimate(cfg, _step_loss, theta, s, None, 0.2)
    with pytest.raises(ValueError, match="temperature"):
        EstimatorConfig("relaxed", temperature=0.0)
