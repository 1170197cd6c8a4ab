"""Thrust allocation and actuators: exactness, saturation, slew and thrust limits."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import berthjax as bj
from berthjax import allocation, thrusters
from berthjax.thrusters import ThrusterState

feasible_tau = st.tuples(st.floats(-4e5, 8e5), st.floats(-2e5, 2e5), st.floats(-3e7, 3e7))


@partial(jax.jit, static_argnames=("n",))
def _settle(ship, tau, u, n=3000, dt=0.1):
    """Hold τ_cmd at surge speed u until the actuators settle; return the produced τ."""
    thr = ship.thrusters

    def body(s, _):
        al = allocation.allocate(thr, tau, u, s)
        return thrusters.actuate(thr, s, al.alpha_c, al.thrust_c, dt), None

    s, _ = jax.lax.scan(body, ThrusterState.zero(), None, length=n)
    return thrusters.thrust_force(thr, s, u), allocation.allocate(thr, tau, u, s), s


def test_pseudo_inverse_is_a_right_inverse(ship):
    B = np.asarray(thrusters.configuration_matrix(ship.thrusters), np.float64)
    P = np.asarray(allocation.pseudo_inverse(ship.thrusters), np.float64)
    np.testing.assert_allclose(B @ P, np.eye(3), atol=1e-5)


@settings(max_examples=12, deadline=None)
@given(feasible_tau, st.floats(0.0, 1.0))
def test_feasible_tau_is_produced_exactly_in_steady_state(ship, tau, u):
    tau = jnp.asarray(tau, jnp.float32)
    produced, al, _ = _settle(ship, tau, jnp.float32(u))
    assert float(al.scale) == 1.0
    np.testing.assert_allclose(np.asarray(al.tau_alloc), np.asarray(tau), rtol=1e-6, atol=1e-3)
    scale = np.array([1e5, 1e5, 1e7])
    np.testing.assert_allclose(np.asarray(produced) / scale, np.asarray(tau) / scale, atol=2e-4)


def test_saturation_preserves_direction_and_respects_capacity(ship):
    thr = ship.thrusters
    for tau in ([5e6, 1e6, 0.0], [0.0, 3e6, 0.0], [1e5, 0.0, 5e8], [-3e6, -2e6, -2e8]):
        tau = jnp.asarray(tau, jnp.float32)
        for u in (0.0, 2.0, 4.0):
            u = jnp.float32(u)
            al = allocation.allocate(thr, tau, u, ThrusterState.zero())
            assert float(al.scale) < 1.0
            np.testing.assert_allclose(np.asarray(al.tau_alloc), float(al.scale) * np.asarray(tau), rtol=1e-6)
            produced, _, s = _settle(ship, tau, u)
            tun_cap = float(thrusters.tunnel_effectiveness(thr, u) * thr.tun_max)
            assert np.all(np.abs(np.asarray(s.thrust[:2])) <= np.asarray(thr.az_max) * (1 + 1e-6))
            assert abs(float(s.thrust[2]) * float(thrusters.tunnel_effectiveness(thr, u))) <= tun_cap * (1 + 1e-5)
            # steady produced force is the scaled command: a commanded Y = 0 stays 0
            np.testing.assert_allclose(np.asarray(produced) / np.array([1e5, 1e5, 1e7]),
                                       np.asarray(al.tau_alloc) / np.array([1e5, 1e5, 1e7]), atol=2e-3)


def test_max_yaw_moment_is_the_saturation_boundary(ship):
    thr = ship.thrusters
    for u in (0.0, 2.0, 4.0):
        X = jnp.float32(1.5e5)
        N = allocation.max_yaw_moment(thr, X, jnp.float32(u))
        ok = allocation.allocate(thr, jnp.stack([X, 0.0, 0.999 * N]), jnp.float32(u), ThrusterState.zero())
        over = allocation.allocate(thr, jnp.stack([X, 0.0, 1.01 * N]), jnp.float32(u), ThrusterState.zero())
        assert float(ok.scale) == 1.0 and float(over.scale) < 1.0
    # the cap falls with speed because the tunnel loses effectiveness
    caps = [float(allocation.max_yaw_moment(thr, jnp.float32(1.5e5), jnp.float32(u))) for u in (0.0, 1.0, 2.0, 3.0, 4.0)]
    assert all(a > b for a, b in zip(caps, caps[1:]))


def test_tunnel_effectiveness():
    thr = bj.ThrusterParams.default()
    eff = np.asarray(thrusters.tunnel_effectiveness(thr, jnp.array([0.0, 2.0, 4.0, -2.0])))
    np.testing.assert_allclose(eff, [1.0, 0.5, 1 / 17, 0.5], rtol=1e-6)


def test_rate_and_thrust_limits_never_exceeded(ship):
    """Random, often saturating commands: slew rate and thrust limits hold at every step."""
    thr, dt = ship.thrusters, 0.1
    rng = np.random.default_rng(1)
    taus = jnp.asarray(rng.normal(size=(4000, 3)) * np.array([2e6, 1.5e6, 2e8]), jnp.float32)
    taus = jnp.repeat(taus[::40], 40, axis=0)  # hold each command 4 s
    x0 = bj.PlantState.initial(speed=2.0)
    _, (t, xs, rep) = bj.rollout_open_loop(ship, x0, taus, dt=dt)
    alpha = np.concatenate([np.zeros((1, 2)), np.asarray(xs.thr.alpha)])
    d_alpha = np.abs((np.diff(alpha, axis=0) + np.pi) % (2 * np.pi) - np.pi)
    assert d_alpha.max() <= float(thr.az_slew[0]) * dt + 1e-6  # float32 wrap rounding ~2e-7 rad
    assert d_alpha.max() >= 0.99 * float(thr.az_slew[0]) * dt  # the limit was actually reached
    F = np.asarray(xs.thr.thrust)
    assert np.all(F[:, :2] <= np.asarray(thr.az_max) * (1 + 1e-6))
    assert np.all(F[:, :2] >= -np.asarray(thr.az_rev) * (1 + 1e-6))
    assert np.all(np.abs(F[:, 2]) <= float(thr.tun_max) * (1 + 1e-6))
    assert np.asarray(rep.scale).min() < 1.0  # saturation did occur
    # produced thrust lags the set-point: first-order response of the tunnel after a step
    assert np.all(np.isfinite(np.asarray(xs.eta)))


def test_propeller_lag_is_first_order(ship):
    thr = ship.thrusters
    s = ThrusterState.zero()
    target = jnp.array([1e6, 1e6, 5e5])
    for _ in range(80):  # 8 s = one azimuth time constant
        s = thrusters.actuate(thr, s, jnp.zeros(2), target, 0.1)
    np.testing.assert_allclose(np.asarray(s.thrust[:2]), 1e6 * (1 - np.exp(-8.0 / 8.0)), rtol=1e-5)
    np.testing.assert_allclose(float(s.thrust[2]), 5e5 * (1 - np.exp(-8.0 / 3.0)), rtol=1e-5)


def test_idle_azimuths_hold_their_angle(ship):
    s = ThrusterState(alpha=jnp.array([0.7, -1.2]), thrust=jnp.zeros(3))
    al = allocation.allocate(ship.thrusters, jnp.zeros(3), jnp.float32(0.0), s)
    np.testing.assert_allclose(np.asarray(al.alpha_c), [0.7, -1.2], rtol=1e-6)
    assert np.all(np.isfinite(np.asarray(al.thrust_c)))


# --- the redistributing allocation (Ship.allocation = "redistribute") -----------------------------

def _both(thr, tau, u):
    tau = jnp.asarray(tau, jnp.float32)
    u = jnp.asarray(u, jnp.float32)
    st0 = ThrusterState.zero()
    return (allocation.allocate(thr, tau, u, st0, None, "scale"), allocation.allocate(thr, tau, u, st0, None, "redistribute"))


def test_redistribution_is_the_pseudo_inverse_within_capacity(ship):
    """A τ within capacity gets the same set-points bit for bit: redistribution only acts on saturation."""
    rng = np.random.default_rng(1)
    taus = rng.normal(size=(200, 3)) * np.array([3e5, 1e5, 1e7])
    us = rng.uniform(0.0, 1.0, 200)
    a, b = jax.vmap(lambda t, u: _both(ship.thrusters, t, u))(jnp.asarray(taus, jnp.float32), jnp.asarray(us, jnp.float32))
    keep = np.asarray(a.scale) == 1.0
    assert keep.sum() > 150
    for f in ("alpha_c", "thrust_c", "tau_alloc", "scale"):
        np.testing.assert_array_equal(np.asarray(getattr(a, f))[keep], np.asarray(getattr(b, f))[keep])


def test_redistribution_keeps_surge_when_the_tunnel_saturates(ship):
    """Turning hard and braking at 4 m/s: scaling gives ~5 % of the astern force, redistribution all of
    it, the yaw moment from the azimuths' side force; every thruster within its capacity."""
    thr = ship.thrusters
    a, b = _both(thr, (-2.0e6, 0.0, 2.0e8), 4.0)
    assert float(a.tau_alloc[0]) > -0.2e6  # the scaled allocation starves the brake
    np.testing.assert_allclose(float(b.tau_alloc[0]), -2.0e6, rtol=0.02)
    assert float(b.tau_alloc[2]) > 5 * float(a.tau_alloc[2])
    f = np.asarray(allocation.pseudo_inverse(thr)) @ np.asarray((-2.0e6, 0.0, 2.0e8))
    assert float(b.scale) == float(a.scale) < 1.0  # the saturation report is the same
    assert np.all(np.abs(np.asarray(b.thrust_c[:2])) <= np.asarray(thr.az_max) * (1 + 1e-5))
    cap_t = float(thrusters.tunnel_effectiveness(thr, 4.0) * thr.tun_max)
    assert abs(float(b.thrust_c[2]) * float(thrusters.tunnel_effectiveness(thr, 4.0))) <= cap_t * (1 + 1e-5)
    assert abs(f[4]) > cap_t  # (the case does saturate the tunnel)


def test_redistribution_never_worse_than_scaling(ship):
    """On random demands beyond capacity the produced τ is at least as close to τ_cmd as the scaled one
    in the priority metric (the safeguard), and much closer at the median."""
    thr = ship.thrusters
    rng = np.random.default_rng(0)
    taus = rng.normal(size=(4000, 3)) * np.array([3e6, 2e6, 3e8])
    us = rng.uniform(0.0, 5.0, 4000)
    a, b = jax.jit(jax.vmap(lambda t, u: _both(thr, t, u)))(jnp.asarray(taus, jnp.float32), jnp.asarray(us, jnp.float32))
    q = np.asarray(allocation._priority_weights(thr, jnp.float32))
    ea = np.linalg.norm((np.asarray(a.tau_alloc) - taus) * q, axis=1)
    eb = np.linalg.norm((np.asarray(b.tau_alloc) - taus) * q, axis=1)
    sat = np.asarray(a.scale) < 1.0
    assert sat.sum() > 3000
    assert np.all(eb[sat] <= ea[sat] * (1 + 1e-4) + 1.0)
    assert np.median(eb[sat] / ea[sat]) < 0.3


def test_redistribution_gradients_finite_at_the_edges(ship):
    thr = ship.thrusters
    st0 = ThrusterState.zero()

    def total(tau, u):
        al = allocation.allocate(thr, tau, u, st0, None, "redistribute")
        return jnp.sum(al.tau_alloc) + jnp.sum(al.thrust_c) + jnp.sum(al.alpha_c)

    g = jax.grad(total, argnums=(0, 1))
    for tau, u in (((0.0, 0.0, 0.0), 0.0), ((-2e6, 0.0, 2e8), 4.0), ((3e6, -2e6, -3e8), 5.0), ((1e5, 0.0, 0.0), 0.0)):
        gt, gu = g(jnp.asarray(tau, jnp.float32), jnp.float32(u))
        assert np.all(np.isfinite(np.asarray(gt))) and np.isfinite(float(gu))


def test_allocation_mode_is_checked():
    with pytest.raises(ValueError, match="allocation"):
        bj.Ship.default().replace(allocation="greedy").validate()
    with pytest.raises(ValueError, match="allocation mode"):
        allocation.allocate(bj.Ship.default().thrusters, jnp.zeros(3), 0.0, ThrusterState.zero(), None, "greedy")
