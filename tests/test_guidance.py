"""Paths, Serret–Frenet projection, the LOS kinematic controller (eqs. 5.1–5.4) and low-level laws."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax.guidance import LOSParams, los_yaw_rate
from berthjax.low_level import LowLevelGains, surge_speed_pi, yaw_rate_control
from berthjax.path import circle_path, make_path, project, straight_path
from berthjax.scenarios import run_scenario


def test_projection_on_a_straight_path():
    p = make_path(straight_path((0.0, 0.0), 0.0, 1000.0, 10.0), n_max=200)
    assert int(p.n_valid) == 101 and bool(p.mask[100]) and not bool(p.mask[101])
    idx, e, chi, kap, s = project(p, jnp.float32(455.0), jnp.float32(30.0), jnp.asarray(40), 16)
    assert int(idx) == 45 and float(e) == pytest.approx(30.0) and float(chi) == pytest.approx(0.0)
    assert float(s) == pytest.approx(455.0) and abs(float(kap)) < 1e-9
    # to port of a northbound path is negative
    assert float(project(p, jnp.float32(455.0), jnp.float32(-12.0), jnp.asarray(45), 16)[1]) == pytest.approx(-12.0)


def test_projection_window_keeps_cost_constant_and_tracks_progress():
    p = make_path(straight_path((0.0, 0.0), 90.0, 5000.0, 10.0))
    idx = jnp.asarray(0)
    for east in np.arange(5.0, 4000.0, 100.0):  # the ship advances less than the window per call
        idx, e, *_ = project(p, jnp.float32(5.0), jnp.float32(east), idx, 16)
    assert int(idx) == 390 and float(e) == pytest.approx(-5.0)  # heading east, north of the path is port


def test_curvature_of_a_circle_is_one_over_r():
    R = 1500.0
    p = make_path(circle_path((0.0, R), R, 270.0, 1.0, clockwise=True), sigma_m=30.0)
    k = np.asarray(p.kappa)[20 : int(p.n_valid) - 20]
    np.testing.assert_allclose(k, 1.0 / R, rtol=2e-3)  # clockwise = starboard = positive
    p2 = make_path(circle_path((0.0, -R), R, 90.0, 1.0, clockwise=False), sigma_m=30.0)
    np.testing.assert_allclose(np.asarray(p2.kappa)[20 : int(p2.n_valid) - 20], -1.0 / R, rtol=2e-3)


def test_los_law_hand_computed(ship):
    los = LOSParams.thesis(ship).replace(Yv_U=jnp.asarray(0.0))  # without the sideslip term
    e, kappa = 300.0, 1.0 / 2000.0
    nu = jnp.array([4.0, 0.0, 0.0])
    r_d, chi_d, chi_t = los_yaw_rate(los, jnp.float32(e), jnp.float32(0.0), jnp.float32(kappa), jnp.float32(0.0), nu)
    chi_d_ref = math.atan(-e / 600.0)  # eq. 5.1
    gain = 1.0 / (1.0 - float(los.M11) / float(los.M22))
    # on the path's heading: χ_SF = 0, ė = 0 ⇒ χ̇_d = 0, U_d = U
    expect = gain * (kappa * 4.0 - 0.01 * (0.0 - chi_d_ref))
    assert float(chi_d) == pytest.approx(chi_d_ref, rel=1e-6)
    assert float(r_d) == pytest.approx(expect, rel=1e-5)


def test_los_gradients_are_finite_at_zero_speed(ship):
    los = LOSParams.thesis(ship)
    g = jax.grad(lambda nu: los_yaw_rate(los, 10.0, 0.3, 0.0, math.pi, nu)[0])(jnp.zeros(3))
    assert np.all(np.isfinite(np.asarray(g)))


def test_low_level_laws(ship):
    g = LowLevelGains.thesis(ship)
    assert float(yaw_rate_control(g, 0.001, 0.002)) == pytest.approx(-float(g.N_r) * 0.001 + 1e11 * 0.001, rel=1e-6)
    X, integ = surge_speed_pi(g, 3.0, 4.0, 10.0, False, 0.1)
    assert float(X) == pytest.approx(2e6 * (1.0 + 0.01 * 10.0)) and float(integ) == pytest.approx(10.1)
    _, frozen = surge_speed_pi(g, 3.0, 4.0, 10.0, True, 0.1)
    assert float(frozen) == 10.0


@pytest.mark.parametrize("name", ["pf-straight", "pf-circle"])
def test_path_following_scenarios_converge(name):
    res = run_scenario(name, ideal=True)
    assert res["status"] == "arrived"
    e = res["trajectory"]["e"]
    assert abs(e[-1]) < 100.0 and np.all(np.isfinite(e))


def test_model_based_los_reduces_the_circle_offset():
    """The thesis law's linear sideslip model leaves ~58 m on the 1500 m circle; the
    model-based sideslip compensation removes most of it (ideal actuators)."""
    from berthjax.scenarios import path_following

    pts = circle_path((0.0, 1500.0), 1500.0, start_angle_deg=270.0, turns=1.25, clockwise=True)
    thesis = path_following(pts, (0.0, 0.0, 0.0), 3000.0, True, steady_from=1500.0)
    model = path_following(pts, (0.0, 0.0, 0.0), 3000.0, True, steady_from=1500.0, law="model")
    assert model["cross_track_steady_m"] < 0.5 * thesis["cross_track_steady_m"]
    assert thesis["cross_track_steady_m"] > 30.0


def test_los_yaw_rate_at_slight_sternway_does_not_flip_with_the_sign_of_the_sway_speed():
    from berthjax.simulate import Ship

    p = LOSParams.thesis(Ship.default())
    # on the path, heading along it, drifting 2 cm/s astern: a 1 mm/s sway either way should not
    # turn the demand from one full turn to the other
    r_port, _, _ = los_yaw_rate(p, 0.0, 0.0, 0.0, 0.0, jnp.array([-0.02, 0.001, 0.0]))
    r_stbd, _, _ = los_yaw_rate(p, 0.0, 0.0, 0.0, 0.0, jnp.array([-0.02, -0.001, 0.0]))
    assert abs(float(r_port) - float(r_stbd)) < 1e-3


def test_los_yaw_rate_with_headway_is_eq_5_2_with_the_course_over_ground():
    """The sternway guard is confined to u ≤ 0: with headway χ_SF = ψ + atan2(v, u) − χ_p as before."""
    import numpy as np

    from berthjax.simulate import Ship

    p = LOSParams.thesis(Ship.default())
    rng = np.random.default_rng(3)
    for u, v, psi, e in zip(rng.uniform(1e-3, 4.0, 20), rng.uniform(-0.5, 0.5, 20), rng.uniform(-np.pi, np.pi, 20),
                            rng.uniform(-200, 200, 20)):
        _, chi_d, chi_tilde = los_yaw_rate(p, e, 0.3, 0.0, psi, jnp.array([u, v, 0.0]))
        want = np.angle(np.exp(1j * (psi + np.arctan2(v, u) - 0.3 - np.arctan(-e / 600.0))))
        assert abs(float(chi_tilde) - want) < 1e-5
    # at sternway the heading is the course: on the path and heading along it, no turn is asked
    r, _, chi_tilde = los_yaw_rate(p, 0.0, 0.0, 0.0, 0.0, jnp.array([-0.5, 0.2, 0.0]))
    assert abs(float(chi_tilde)) < 1e-6 and abs(float(r)) < 1e-6


def test_los_yaw_rate_value_and_gradient_stay_finite_at_rest_sternway_and_psi_at_pi():
    import jax

    from berthjax.simulate import Ship

    p = LOSParams.thesis(Ship.default())

    def f(nu, psi):
        return los_yaw_rate(p, 10.0, 0.0, 0.0, psi, nu)[0]

    for nu in ([0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [-0.02, 0.001, 0.0], [1e-9, 0.0, 0.0], [2.0, 0.3, 0.01]):
        for psi in (0.0, float(jnp.pi), -float(jnp.pi)):
            val = f(jnp.asarray(nu), psi)
            g_nu, g_psi = jax.grad(f, argnums=(0, 1))(jnp.asarray(nu), psi)
            assert bool(jnp.isfinite(val)) and bool(jnp.all(jnp.isfinite(g_nu))) and bool(jnp.isfinite(g_psi)), (nu, psi)
