"""Smooth relaxations of the VPM's switches (berthjax.relaxation): each tends to its hard law as the
temperature goes to 0, the relaxed mission's loss is smooth in the VPM's parameters (AD matches
finite differences at the tuner's step size).  That the default (no relaxation) leaves the mission's
numbers bit for bit is shown by ``experiments/fingerprint.py --compare`` before/after, not here."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax.relaxation import Relaxation, soft_any, soft_clip, soft_le, soft_sign
from berthjax.vpm import Circles, VPMParams, local_space, local_weight, vpm_accel, yaw_rate_command


def test_each_relaxed_form_tends_to_its_hard_law():
    x = jnp.linspace(-3.0, 3.0, 61)
    for s in (1e-2, 1e-4):
        np.testing.assert_allclose(np.asarray(soft_clip(x, -1.0, 2.0, s)), np.clip(np.asarray(x), -1.0, 2.0), atol=s)
        far = np.abs(np.asarray(x) - 0.5) > 0.05
        np.testing.assert_array_equal(np.asarray(soft_le(x, 0.5, s))[far] > 0.5, np.asarray(x)[far] <= 0.5)
        np.testing.assert_allclose(np.asarray(soft_le(x, 0.5, s))[far], (np.asarray(x) <= 0.5)[far].astype(float), atol=1e-3)
        nz = np.abs(np.asarray(x)) > 0.05
        np.testing.assert_allclose(np.asarray(soft_sign(x, s))[nz], np.sign(np.asarray(x))[nz], atol=1e-3)
    w = jnp.array([0.0, 0.2, 0.5])
    assert float(soft_any(w)) == pytest.approx(1 - 0.8 * 0.5)
    assert float(soft_any(jnp.zeros(3))) == 0.0 and float(soft_any(jnp.array([0.0, 1.0]))) == 1.0


def _field():
    # in range / out of range / outside the field of view / padding
    return Circles(jnp.array([[800.0, 50.0], [2600.0, 0.0], [-900.0, 0.0], [0.0, 0.0]]), jnp.array([100.0, 100.0, 100.0, 1.0]),
                   jnp.array([True, True, True, False]))


def test_the_relaxed_vpm_tends_to_the_hard_vpm():
    p = VPMParams.thesis().replace(horizon=jnp.float32(30.0))
    x, psi, w = jnp.array([0.0, 0.0]), jnp.float32(0.1), jnp.array([1500.0, 0.0])
    obs = _field()
    hard = local_space(p, x, psi, obs)
    soft = local_weight(p, x, psi, obs, Relaxation.at(1e-3))
    np.testing.assert_allclose(np.asarray(soft), np.asarray(hard).astype(float), atol=1e-4)
    a_h, vis_h = vpm_accel(p, x, psi, obs, w)
    a_s, vis_s = vpm_accel(p, x, psi, obs, w, relax=Relaxation.at(1e-3))
    np.testing.assert_allclose(np.asarray(a_s), np.asarray(a_h), rtol=1e-3, atol=1e-7)
    np.testing.assert_array_equal(np.asarray(vis_s) > 0.5, np.asarray(vis_h))
    r_h = yaw_rate_command(p, a_h, psi, jnp.float32(4.0), jnp.float32(0.0), 0.1)
    r_s = yaw_rate_command(p, a_s, psi, jnp.float32(4.0), jnp.float32(0.0), 0.1, relax=Relaxation.at(1e-3))
    assert abs(float(r_s) - float(r_h)) <= 1e-3 * float(p.omega_max) + 1e-9
    # warm: every switch blurred, the gradient in A_o and the position finite and non-zero
    g = jax.grad(lambda A, xx: vpm_accel(p.replace(A_o=A), xx, psi, obs, w, relax=Relaxation.at(1.0))[0][1], argnums=(0, 1))(
        p.A_o, x)
    assert all(np.all(np.isfinite(np.asarray(v))) for v in g) and float(g[0]) != 0.0


def test_a_ship_exactly_at_an_obstacle_has_finite_relaxed_gradients():
    p = VPMParams.thesis()
    obs = Circles(jnp.array([[0.0, 0.0]]), jnp.array([100.0]), jnp.array([True]))
    for x in (jnp.array([0.0, 0.0]), jnp.array([100.0, 0.0])):  # at the centre, on the boundary
        f = lambda xx, A: jnp.sum(vpm_accel(p.replace(A_o=A), xx, jnp.float32(0.0), obs, jnp.array([1500.0, 0.0]),  # noqa: E731
                                            relax=Relaxation.at(0.5))[0])
        g = jax.grad(f, argnums=(0, 1))(x, p.A_o)
        assert all(np.all(np.isfinite(np.asarray(v))) for v in g)


@pytest.mark.slow
def test_the_relaxed_mission_is_smooth_where_the_hard_one_switches():
    """Through the VPM tuner's mission (one obstacle 1.2 km ahead, 300 s; ideal actuators, to keep
    the compile small — the loop's switches are the same with TA): the relaxed loss's AD gradient in
    the logits of A_o and A_w0 matches its central difference at the tuner's step (0.1) at τ = 0.3,
    the loss still depends on A_o at τ = 1 (the VPM's partial share still steers: the blended
    command's rate limit), and at a small τ the relaxed loop is the hard one (loss within 1 %)."""
    from berthjax.simulate import Ship
    from berthjax.tuning.vpm import default_base, field_loss, field_mission, theta_from

    ship = Ship.default()
    fm, base = field_mission(ship), default_base(ship)
    field = Circles(jnp.array([[1200.0, -60.0], [0.0, 0.0]]), jnp.array([120.0, 1.0]), jnp.array([True, False]))
    th = theta_from(base)
    n = 3000
    vg = jax.jit(jax.value_and_grad(lambda t, tau: field_loss(t, field, base, fm, n, True, relax=Relaxation.at(tau))[0]))
    hard = float(jax.jit(lambda t: field_loss(t, field, base, fm, n, True)[0])(th))
    tau = jnp.float32(0.3)
    l1, g1 = vg(th, tau)
    assert np.isfinite(float(l1)) and all(np.isfinite(float(v)) for v in jax.tree_util.tree_leaves(g1))
    h = 0.1
    for name in ("z_Ao", "z_Aw"):
        at = lambda d: th.replace(**{name: getattr(th, name) + d})  # noqa: E731
        fd = (float(vg(at(h), tau)[0]) - float(vg(at(-h), tau)[0])) / (2 * h)
        # the same sign and within a factor 2 (the hard loop's AD misses the loss's slope by ×100 and more on
        # the tuner's fields: README, "Gradients that see the switches")
        assert abs(float(getattr(g1, name))) > 1e-4 and float(getattr(g1, name)) == pytest.approx(fd, rel=0.5)
    assert abs(float(vg(th, jnp.float32(1.0))[1].z_Ao)) > 1e-3  # (1e-11 when the share's command was pinned at 0)
    cold = float(vg(th, jnp.float32(0.01))[0])
    assert cold == pytest.approx(hard, rel=0.01)


def test_the_vpm_tuner_configures_the_relaxed_estimator():
    """The tuner's relaxed estimator: τ annealed 1 → 0.1 by the cosine (what tune_vpm passes as the
    estimate's scale each step; an end-to-end run is experiments/estimator_compare.py --methods
    relaxed), two rollouts per field and step, and a non-positive temperature refused."""
    from berthjax.tuning.estimators import scale_at
    from berthjax.tuning.vpm import VPMTuneConfig

    est = VPMTuneConfig(estimator="relaxed", steps=5).estimator_config()
    assert est.kind == "relaxed" and [round(scale_at(est, k, 5), 6) for k in (0, 4)] == [1.0, 0.1]
    assert VPMTuneConfig(estimator="relaxed", temperature=2.0, temperature_final=0.5).estimator_config().temperature == 2.0
    with pytest.raises(ValueError, match="temperature"):
        VPMTuneConfig(estimator="relaxed", temperature=-1.0).estimator_config()


@pytest.mark.parametrize("psi, u", [(math.pi, 0.0), (-math.pi, 0.0), (math.pi, 4.0), (0.0, 0.0)])
def test_relaxed_yaw_command_is_finite_at_zero_speed_and_at_plus_minus_pi(psi, u):
    p = VPMParams.thesis().replace(horizon=jnp.float32(30.0))
    obs = Circles(jnp.array([[500.0, 20.0]]), jnp.array([100.0]), jnp.array([True]))

    def f(psi, u, A):
        q = p.replace(A_o=A)
        a, _ = vpm_accel(q, jnp.array([0.0, 0.0]), psi, obs, jnp.array([1500.0, 0.0]), relax=Relaxation.at(0.5))
        return yaw_rate_command(q, a, psi, u, jnp.float32(0.0), 0.1, relax=Relaxation.at(0.5))

    args = (jnp.float32(psi), jnp.float32(u), p.A_o)
    assert np.isfinite(float(f(*args)))
    assert all(np.isfinite(float(g)) for g in jax.grad(f, argnums=(0, 1, 2))(*args))
