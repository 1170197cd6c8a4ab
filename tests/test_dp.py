"""Reference model (eq. 7.1) and DP controller (eq. 7.5), and the thesis's §8.4 scenarios."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import berthjax as bj
from berthjax.dp import DPGains, dp_control
from berthjax.reference_model import RefModelParams, ref_model_init, ref_model_step, step_response
from berthjax.scenarios import dp_step


@pytest.mark.parametrize("omega", [1.0 / 20.0, 1.0 / 60.0])
def test_reference_model_matches_analytic_third_order_step(omega):
    """The exact ZOH discretisation reproduces 1 − e^{−ωt}(1 + ωt + (ωt)²/2) (float64, to 1e-9)."""
    with jax.enable_x64(True):
        p = RefModelParams(jnp.full(3, omega, jnp.float64), jnp.ones(3, jnp.float64))
        dt, n = 0.1, 6000
        r = jnp.array([0.0, 100.0, 0.2], jnp.float64)

        def body(s, _):
            s = ref_model_step(p, s, r, dt)
            return s, s.eta_d

        _, eta_d = jax.lax.scan(body, ref_model_init(jnp.zeros(3, jnp.float64)), None, length=n)
        t = dt * np.arange(1, n + 1)
        expect = np.asarray(step_response(omega, jnp.asarray(t)))
        np.testing.assert_allclose(np.asarray(eta_d[:, 1]) / 100.0, expect, atol=1e-9)
        np.testing.assert_allclose(np.asarray(eta_d[:, 2]) / 0.2, expect, atol=1e-9)
        assert np.all(np.asarray(eta_d[:, 0]) == 0.0)


def test_reference_model_velocity_and_acceleration_are_consistent():
    p = RefModelParams.thesis()

    def body(s, _):
        s = ref_model_step(p, s, jnp.array([50.0, 0.0, 0.0]), 0.1)
        return s, (s.eta_d[0], s.nu_d[0])

    _, (etas, nus) = jax.lax.scan(body, ref_model_init(jnp.zeros(3)), None, length=300)
    etas, nus = np.asarray(etas, float), np.asarray(nus, float)
    np.testing.assert_allclose(np.gradient(etas, 0.1)[5:-5], nus[5:-5], rtol=1e-3, atol=1e-6)


def test_reference_model_takes_the_short_way_round():
    p = RefModelParams.thesis()
    target = jnp.array([0.0, 0.0, math.radians(-175.0)])
    s, _ = jax.lax.scan(lambda s, _: (ref_model_step(p, s, target, 0.1), None),
                        ref_model_init(jnp.array([0.0, 0.0, math.radians(175.0)])), None, length=6000)
    assert float(s.eta_d[2]) == pytest.approx(math.radians(185.0), abs=1e-3)  # +10°, not −350° (0.3 % left after ωt = 10)


def test_dp_law_hand_computed():
    g = DPGains(jnp.array([1.0, 2.0, 3.0]), jnp.array([10.0, 20.0, 30.0]), jnp.array([0.5, 0.5, 0.5]), jnp.asarray(0.0))
    eta = jnp.array([10.0, 0.0, math.pi / 2])  # heading east
    nu = jnp.array([1.0, 0.0, 0.1])
    ref = bj.reference_model.RefModelState(jnp.array([0.0, 0.0, math.pi / 2 - 0.1]), jnp.zeros(3), jnp.zeros(3))
    tau, z = dp_control(g, eta, nu, ref, jnp.zeros(3), jnp.asarray(False), 0.1)
    # NED error [10, 0, 0.1] → body (heading east): x_b = 0, y_b = −10 (north is to port)
    np.testing.assert_allclose(np.asarray(tau), [-10.0, -2.0 * -10.0, -3.0 * 0.1 - 30.0 * 0.1], atol=1e-4)
    np.testing.assert_allclose(np.asarray(z), [1.0, 0.0, 0.01], atol=1e-6)
    _, z_frozen = dp_control(g, eta, nu, ref, jnp.zeros(3), jnp.asarray(True), 0.1)
    assert np.all(np.asarray(z_frozen) == 0.0)  # anti-windup: no integration while saturated


def test_dp_on_ideal_actuators_settles_100m_step():
    res = dp_step(ideal=True, heading_step_deg=10.0)
    assert res["status"] == "berthed"
    assert res["berth_position_error_m"] < 0.1 and res["berth_heading_error_deg"] < 0.1
    assert res["max_heading_deviation_deg"] < 1.0


def test_dp_with_thrust_allocation_shows_the_thesis_heading_coupling():
    """Thesis §8.4.2 / Fig. 8.19: with TA, a pure sway step disturbs the heading; without, it hardly does."""
    ta = dp_step(ideal=False, heading_step_deg=0.0)
    ideal = dp_step(ideal=True, heading_step_deg=0.0)
    assert ta["max_heading_deviation_deg"] > 5 * ideal["max_heading_deviation_deg"]
    assert ta["max_heading_deviation_deg"] > 0.5
    assert ta["berth_position_error_m"] < 0.5



@pytest.mark.slow
def test_hold_force_limit_settles_moving_handovers_that_limit_cycle_without_it():
    """``experiments/dp_hold.py``: of 512 random moving hand-overs in weather (seed 3, |u| ≤ 0.4
    m/s), 31 limit-cycle without :func:`berthjax.dp.hold_force_limit` (full thrust, the azimuths
    turning through 180° each half period; measured).  The first four of them and four that settle
    anyway are flown here, without and with the limit."""
    import importlib.util
    import os

    path = os.path.join(os.path.dirname(__file__), os.pardir, "experiments", "dp_hold.py")
    spec = importlib.util.spec_from_file_location("dp_hold", path)
    dp_hold = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dp_hold)
    idx = np.array([4, 15, 48, 55, 0, 1, 2, 3])
    states = tuple(x[idx] for x in dp_hold.handover_states(512, 3, 0.4))
    _, late, u_late, bad = dp_hold.hold_outcomes(states, limit=False)
    assert bad[:4].all() and not bad[4:].any(), (late, u_late)  # the cases are real ones
    _, late, u_late, bad = dp_hold.hold_outcomes(states, limit=True)
    assert not bad.any(), (late, u_late)


@pytest.mark.slow
def test_approach_force_limit_settles_approach_hand_overs_that_limit_cycle_without_it():
    """``experiments/dp_hold.py --approach 250``: of 512 random approach hand-overs 250 m short of the
    target in weather (seed 3, |u| ≤ 1 m/s), 94 do not settle without a force limit and 2 coast off
    with the surge force alone limited (the allocation scales it away with the sway and yaw
    demands; measured).  Four of the 94, one of those two (which settles without a limit) and three
    that settle either way are flown here, without a limit and with
    :func:`berthjax.dp.approach_force_limit`."""
    import importlib.util
    import os

    from berthjax.dp import approach_force_limit, hold_force_limit
    from berthjax.simulate import Ship

    path = os.path.join(os.path.dirname(__file__), os.pardir, "experiments", "dp_hold.py")
    spec = importlib.util.spec_from_file_location("dp_hold", path)
    dp_hold = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dp_hold)
    idx = np.array([2, 4, 8, 15, 211, 0, 1, 3])  # eight, as the hold test: the unlimited program is the same
    states = tuple(x[idx] for x in dp_hold.handover_states(512, 3, 1.0, approach_m=250.0))
    assert np.allclose(np.hypot(states[4][:, 0], states[4][:, 1]), 250.0)
    _, late, u_late, bad = dp_hold.hold_outcomes(states, limit=False)
    assert bad[:4].all() and not bad[4:].any(), (late, u_late)  # the cases are real ones
    mx, late, u_late, bad = dp_hold.hold_outcomes(states, limit=True, approach=True)
    assert not bad.any() and mx.max() < 400.0, (mx, late, u_late)
    thr = Ship.default().thrusters
    lim, hold = np.asarray(approach_force_limit(thr)), np.asarray(hold_force_limit(thr))
    assert lim[0] == hold[0] and 1.0e6 < lim[1] < 2.0e6 and 1.0e8 < lim[2] < 3.0e8  # 1.54 MN, 208 MN·m
    strong = np.asarray(approach_force_limit(thr.replace(tun_max=jnp.float32(3.0e6))))  # a 3 MN tunnel: 3× in sway and yaw
    assert strong[0] == lim[0] and strong[1] == pytest.approx(3 * lim[1], rel=1e-5) and strong[2] == pytest.approx(3 * lim[2], rel=1e-5)
