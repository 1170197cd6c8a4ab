"""Hull model: inertia, Coriolis, damping, wind, current, and bad parameters."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import berthjax as bj
from berthjax import vessel
from berthjax.vessel import VesselParams

velocities = st.tuples(
    st.floats(-6.0, 6.0), st.floats(-3.0, 3.0), st.floats(-0.03, 0.03)
)


def test_particulars_and_regressions(ship):
    v = ship.vessel
    assert float(v.m) == pytest.approx(44.0e6)
    assert float(v.Cb) == pytest.approx(44.0e6 / (1025 * 294 * 37.9 * 6.0), rel=1e-5)
    # Hand-computed Clarke (1983) sway added mass: S = π(T/L)², Y'v̇ = −S(1 + 0.16 Cb B/T − 5.1 (B/L)²)
    S = math.pi * (6.0 / 294.0) ** 2
    Cb = 44.0e6 / (1025 * 294 * 37.9 * 6.0)
    A22 = 0.5 * 1025 * 294**3 * S * (1 + 0.16 * Cb * 37.9 / 6 - 5.1 * (37.9 / 294) ** 2)
    assert float(v.A22) == pytest.approx(A22, rel=1e-5)
    # Söding surge added mass: 2.7 ρ ∇^(5/3) / L²
    nabla = 44.0e6 / 1025
    assert float(v.A11) == pytest.approx(2.7 * 1025 * nabla ** (5 / 3) / 294**2, rel=1e-5)
    # Hoerner at B/2T = 3.16
    assert 0.55 < float(v.Cd2d) < 0.62


def test_mass_matrix_spd(ship):
    M = np.asarray(vessel.mass_matrix(ship.vessel), dtype=np.float64)
    np.testing.assert_allclose(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


@settings(max_examples=25, deadline=None)
@given(velocities)
def test_coriolis_skew_symmetric_and_consistent(ship, nu):
    nu = jnp.asarray(nu, jnp.float32)
    C = np.asarray(vessel.coriolis_matrix(ship.vessel, nu), dtype=np.float64)
    np.testing.assert_allclose(C, -C.T, atol=1e-6 * np.abs(C).max() + 1e-9)
    np.testing.assert_allclose(C @ np.asarray(nu, np.float64), np.asarray(vessel.coriolis_force(ship.vessel, nu)), rtol=1e-4, atol=1e-2)


@settings(max_examples=40, deadline=None)
@given(velocities)
def test_damping_is_dissipative(ship, nu):
    p = bj.to_numpy(ship.vessel)
    nu = np.asarray(nu, np.float64)
    d = vessel.damping_force(p, nu)
    assert float(nu @ d) >= -1e-6


def test_passivity_kinetic_energy_never_increases(ship):
    """No input, no environment: ½ν_rᵀMν_r must not increase, from several initial motions."""
    with jax.enable_x64(True):
        s64 = bj.astype(ship, jnp.float64)
        rng = np.random.default_rng(0)
        taus = jnp.zeros((3000, 3), jnp.float64)
        for _ in range(4):
            u, v, r = rng.uniform(-5, 5), rng.uniform(-2, 2), rng.uniform(-0.02, 0.02)
            x0 = bj.PlantState.initial(speed=u, dtype=jnp.float64).replace(nu=jnp.array([u, v, r]))
            _, (t, xs, _) = jax.jit(bj.rollout_open_loop, static_argnames=("ideal", "record"))(s64, x0, taus, ideal=True)
            E = np.asarray(jax.vmap(lambda n: vessel.kinetic_energy(s64.vessel, n))(xs.nu))
            E = np.concatenate([[float(vessel.kinetic_energy(s64.vessel, x0.nu))], E])
            assert np.all(np.diff(E) <= 1e-9 * E[0]), f"energy rose by {np.diff(E).max():.3g} J"
            assert E[-1] < 0.5 * E[0]


def test_passivity_check_can_fail(ship):
    """The passivity check above would catch negative damping."""
    bad = ship.vessel.replace(D11=-ship.vessel.D11, u_blend=jnp.float32(100.0))
    p = bj.to_numpy(bad)
    assert float(np.array([1.0, 0, 0]) @ vessel.damping_force(p, np.array([1.0, 0, 0]))) < 0


def test_surge_resistance_magnitude(ship):
    """ITTC-57 resistance at 4 m/s is in the 0.1–0.25 MN range of a 294 m hull at 7.8 kn."""
    X = float(vessel.damping_force(ship.vessel, jnp.array([4.0, 0.0, 0.0]))[0])
    assert 1.0e5 < X < 2.5e5
    # the blend is monotone in speed
    us = jnp.linspace(0.0, 6.0, 121)
    Xs = np.asarray(jax.vmap(lambda u: vessel.damping_force(ship.vessel, jnp.stack([u, 0.0, 0.0]))[0])(us))
    assert np.all(np.diff(Xs) > 0)


def test_steady_speed_matches_thrust(ship):
    """Constant surge thrust X → steady u where hydrodynamic plus still-air drag equals X
    (ideal actuators and with thrust allocation)."""
    X = 1.2e5
    p = bj.to_numpy(ship.vessel)
    calm = bj.to_numpy(bj.Environment.calm())

    def drag(u):
        nu = np.array([u, 0.0, 0.0])
        return vessel.damping_force(p, nu)[0] - vessel.wind_force(p, calm, 0.0, nu)[0]

    lo, hi = 0.0, 8.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if drag(mid) < X else (lo, mid)
    u_expected = 0.5 * (lo + hi)
    taus = jnp.tile(jnp.array([X, 0.0, 0.0]), (60000, 1))
    for ideal in (True, False):
        xf, _ = bj.rollout_open_loop(ship, bj.PlantState.initial(speed=u_expected * 0.9), taus, ideal=ideal, record=False)
        assert float(xf.nu[0]) == pytest.approx(u_expected, abs=2e-3)
        assert abs(float(xf.nu[1])) < 1e-4 and abs(float(xf.nu[2])) < 1e-7


def test_wind_signs(ship):
    v = ship.vessel
    zero = jnp.zeros(3)
    head = bj.Environment.from_degrees(wind_speed=10.0, wind_from_deg=0.0)
    X, Y, N = np.asarray(vessel.wind_force(v, head, jnp.float32(0.0), zero))
    assert X < 0 and abs(Y) < 1e-3 * abs(X)
    beam = bj.Environment.from_degrees(wind_speed=10.0, wind_from_deg=90.0)  # from the east = starboard beam
    X, Y, N = np.asarray(vessel.wind_force(v, beam, jnp.float32(0.0), zero))
    assert Y < 0 and abs(Y) > 5 * abs(X)
    # magnitude: ½ρa V² A_L CDt ≈ 0.57 MN for 10 m/s on the beam
    assert abs(Y) == pytest.approx(0.5 * 1.224 * 100 * float(v.A_L) * 0.9, rel=0.05)
    # wind blowing on the port bow turns the bow to starboard (N > 0)
    bow = bj.Environment.from_degrees(wind_speed=10.0, wind_from_deg=-30.0)
    assert float(vessel.wind_force(v, bow, jnp.float32(0.0), zero)[2]) > 0


def test_drifts_with_the_current(ship):
    """A ship at rest relative to water and air drifts with them (Galilean invariance).
    The air moves with the water here, so the relative wind is exactly zero too."""
    env = bj.Environment.from_degrees(current_speed=0.3, current_towards_deg=60.0, wind_speed=0.3, wind_from_deg=240.0)
    psi = 0.4
    uc, vc = bj.environment.current_body(env, jnp.float32(psi))
    x0 = bj.PlantState.initial(heading=psi).replace(nu=jnp.stack([uc, vc, 0.0]))
    xf, _ = bj.rollout_open_loop(ship, x0, jnp.zeros((6000, 3)), env=env, ideal=True, record=False)
    expect = 600.0 * 0.3 * np.array([math.cos(math.radians(60)), math.sin(math.radians(60))])
    np.testing.assert_allclose(np.asarray(xf.eta[:2]), expect, atol=0.05)
    assert abs(float(xf.eta[2]) - psi) < 1e-5


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(L=294.0, B=37.9, T=6.0, m=-1.0), "m"),
        (dict(L=float("nan"), B=37.9, T=6.0, m=44e6), "L"),
        (dict(L=294.0, B=37.9, T=0.0, m=44e6), "T"),
        (dict(L=294.0, B=37.9, T=6.0), "Cb"),
        (dict(L=294.0, B=37.9, T=6.0, m=44e6, Cb=0.6), "Cb"),
        (dict(L=294.0, B=37.9, T=6.0, m=44e6, time_constants=(100.0, -1.0, 20.0)), "T2"),
    ],
)
def test_bad_particulars_raise(kwargs, field):
    with pytest.raises(ValueError, match=field):
        VesselParams.from_particulars(**kwargs)


def test_bad_params_raise(ship):
    v = ship.vessel
    with pytest.raises(ValueError, match="Iz"):
        v.replace(Iz=jnp.float32(float("nan"))).validate()
    with pytest.raises(ValueError, match="m must be > 0"):
        v.replace(m=jnp.float32(-5.0)).validate()
    with pytest.raises(ValueError, match="positive definite"):
        v.replace(A26=jnp.float32(1e12)).validate()
    with pytest.raises(ValueError, match="D22"):
        v.replace(D22=jnp.float32(-1.0)).validate()
    with pytest.raises(ValueError, match="az_max"):
        ship.thrusters.replace(az_max=jnp.array([2e6, -1.0])).validate()
    with pytest.raises(ValueError, match="tun_lag"):
        ship.thrusters.replace(tun_lag=jnp.float32(float("nan"))).validate()
    with pytest.raises(ValueError, match="wind_speed"):
        bj.Environment.from_degrees(wind_speed=-1.0)


def test_other_ship_from_particulars():
    s = bj.Ship.from_particulars(L=150.0, B=25.0, T=7.0, Cb=0.7)
    assert float(s.vessel.m) == pytest.approx(1025 * 0.7 * 150 * 25 * 7, rel=1e-5)
    assert float(s.thrusters.tun_x) > 0 > float(s.thrusters.az_x[0])
    xf, _ = bj.rollout_open_loop(s, bj.PlantState.initial(speed=3.0), jnp.tile(jnp.array([1e5, 0, 1e6]), (500, 1)), record=False)
    assert np.all(np.isfinite(np.asarray(xf.eta)))
