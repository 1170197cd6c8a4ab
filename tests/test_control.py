"""The controller protocol's combinators: a cascade of guidance over the low-level loops is the
thesis's path following step for step; a held controller commands at its own rate; phase switching
starts each controller afresh when its phase is entered."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import berthjax as bj
from berthjax.control import Controller, SetPoints, cascade, hold, run, switch
from berthjax.low_level import LowLevelGains, low_level_loops
from berthjax.path import make_path
from berthjax.path_following import PathFollowingParams, cruise_integrator, los_guidance, path_following


def _leaves_equal(a, b):
    for u, v in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))


def test_cascade_of_los_guidance_and_low_level_loops_is_path_following(ship):
    path = make_path(np.array([[0.0, 0.0], [1500.0, 0.0], [2500.0, 900.0]]))
    u_d, dt, n = 4.0, 0.1, 600
    p = PathFollowingParams.thesis(ship)
    x0 = bj.PlantState.initial(speed=4.0).replace(eta=jnp.array([0.0, -60.0, 0.1]))
    whole = jax.jit(lambda q: run(ship, path_following(path, u_d, ship.vessel, dt), q, x0, n))(p)
    layered = cascade(los_guidance(path, u_d), low_level_loops(dt, lambda ll: cruise_integrator(ship.vessel, ll, u_d)))
    parts = jax.jit(lambda q: run(ship, layered, q, x0, n))((p.los, p.low_level))
    _leaves_equal(whole.x, parts.x)
    _leaves_equal(whole.trajectory[1], parts.trajectory[1])
    np.testing.assert_array_equal(np.asarray(whole.trajectory[3]["e"]), np.asarray(parts.trajectory[3]["outer"]["e"]))
    assert int(parts.state[0]) == int(whole.state.idx) and float(parts.state[1]) == float(whole.state.integ)
    # and the gradient flows through both layers to both sets of gains
    g = jax.grad(lambda q: run(ship, layered, q, x0, 50, record=False).x.eta[1])((p.los, p.low_level))
    assert all(np.isfinite(float(v)) for v in jax.tree_util.tree_leaves(g)) and float(g[0].delta) != 0.0


def test_hold_commands_at_its_own_rate(ship):
    """A yaw-rate guidance whose command changes every step, held over 10 steps: the loops see
    each command for 10 steps, the first one where the unheld law is; every=1 is the law itself."""
    dt = 0.1

    def guidance_init(params, x0):
        return jnp.zeros((), jnp.float32)

    def guidance_step(params, state, obs):
        return SetPoints(jnp.float32(3.0), params * jnp.sin(obs.t / 7.0)), state, {"r_d": params * jnp.sin(obs.t / 7.0)}

    law = Controller(guidance_init, guidance_step)
    x0 = bj.PlantState.initial(speed=3.0)
    ll = LowLevelGains.thesis(ship)
    r = {every: jax.jit(lambda q, e=every: run(ship, cascade(hold(law, e), low_level_loops(dt)), q, x0, 60))((jnp.float32(0.01), ll))
         for every in (1, 10)}
    fast = np.asarray(r[1].trajectory[3]["outer"]["r_d"])
    slow = np.asarray(r[10].trajectory[3]["outer"]["r_d"])
    np.testing.assert_allclose(fast, 0.01 * np.sin(np.arange(60) * dt / 7.0), rtol=1e-5, atol=1e-9)
    assert np.all(slow.reshape(6, 10) == slow.reshape(6, 10)[:, :1])  # constant within each block of 10
    np.testing.assert_array_equal(slow[::10], fast[::10])  # taken where the law is at each tick
    assert not np.array_equal(r[1].x.eta, r[10].x.eta)


def test_switch_hands_over_and_starts_the_next_controller_fresh(ship):
    """Two phases: push ahead until t = 2 s, then a counting controller that starts from its init
    (0) when its phase is entered, not from where it was when the run began."""

    def ahead_step(params, state, obs):
        return jnp.array([params, 0.0, 0.0]), state + 1.0, {"n": state}

    def count_step(params, state, obs):
        return jnp.array([0.0, 0.0, params]), state + 1.0, {"n": state}

    init = lambda params, x0: jnp.zeros((), jnp.float32)  # noqa: E731
    phases = switch([Controller(init, ahead_step), Controller(init, count_step)], 0,
                    lambda phase, obs: jnp.where(obs.t >= 2.0 - 1e-4, 1, phase))
    r = jax.jit(lambda q: run(ship, phases, q, bj.PlantState.initial(), 40))((jnp.float32(1e6), jnp.float32(1e7)))
    phase = np.asarray(r.trajectory[3]["phase"])
    n = np.asarray(r.trajectory[3]["info"]["n"])
    assert list(phase[:20]) == [0] * 20 and list(phase[20:]) == [1] * 20
    assert list(n[:20]) == list(range(20)) and list(n[20:]) == list(range(20))  # the second counted from 0 at its entry
    tau = np.asarray(r.trajectory[2].tau_cmd)
    assert np.all(tau[:20, 0] == 1e6) and np.all(tau[20:, 2] == 1e7)
    for bad in ([], [lambda: None]):
        with pytest.raises(ValueError, match="one or more Controller"):
            switch(bad, 0, lambda phase, obs: phase)
    with pytest.raises(ValueError, match="whole number of steps"):
        hold(Controller(init, ahead_step), 0)


@pytest.mark.slow
def test_the_missions_guidance_as_a_protocol_controller_flies_the_mission():
    """``cascade(transit_guidance, path_following_loops)`` through :func:`run` is the mission's
    transit past an obstacle that engages the harbour VPM from the first step: the same VPM
    activity, speed set-points and track, to float rounding (the two programs are fused
    differently by XLA: one-ulp differences in the actuators from the second step on)."""
    from berthjax import mission as M
    from berthjax.runner import prepare
    from berthjax.scenario_file import MissionSpec

    spec = MissionSpec(name="ow-obstacle", duration=2400.0, start={"north": 0.0, "east": 0.0, "heading_deg": 0.0, "speed": 4.0},
                       berth={"north": 3000.0, "east": 100.0, "heading_deg": 0.0}, circles=[(900.0, 20.0, 50.0)])
    prep = prepare(spec)
    n, dt = 1200, jnp.float32(prep.spec.dt)
    (_, m, _), rec = M.simulate_mission(prep.ship, prep.world, prep.gains, prep.params, prep.x0, prep.m0, n_steps=n, dt=dt)
    ctrl = cascade(M.transit_guidance(prep.ship, prep.world, prep.params, dt),
                   M.path_following_loops(prep.ship, prep.world, prep.params, dt, prep.m0.integ))
    res = jax.jit(lambda g: run(M.true_plant(prep.ship, prep.world), ctrl, (g, g), prep.x0, n, prep.world.env, dt))(prep.gains)
    assert int(np.max(rec.phase)) == M.TRANSIT and not bool(m.dp_on)
    g = res.trajectory[3]["outer"]
    np.testing.assert_array_equal(np.asarray(g.active), np.asarray(rec.vpm_active))
    assert int(m.vpm_steps) == n and int(res.state[0].vpm_steps) == n  # the VPM steered throughout
    np.testing.assert_allclose(np.asarray(g.u_d), np.asarray(rec.u_d), rtol=0, atol=1e-4)
    eta_m, eta_c = np.asarray(rec.x.eta), np.asarray(res.trajectory[1].eta)
    np.testing.assert_allclose(eta_c[:, :2], eta_m[:, :2], rtol=0, atol=1e-3)  # m, after 120 s and 480 m
    np.testing.assert_allclose(eta_c[:, 2], eta_m[:, 2], rtol=0, atol=1e-6)  # rad
    assert float(np.max(np.abs(eta_m[:, 1]))) > 1.0  # and the VPM did move the ship off its straight path (the LOS alone: 0)


def test_multi_rate_controllers_tick_in_run_and_through_a_cascade(ship):
    """A controller with a ``tick`` (every 20 steps) through :func:`run`: the tick's decision is
    what ``step`` applies until the next tick; a cascade keeps the tick of its multi-rate layer;
    ``hold`` and ``switch`` refuse a controller that already ticks."""

    def tick(params, state, obs):  # a slow surge decision: thrust towards 3 m/s
        return jnp.clip(params * (3.0 - obs.x.nu[0]), -3e6, 5e6)

    def step(params, state, obs):
        return jnp.stack([state, 0.0 * state, 0.0 * state]), state, {"X": state}

    slow = Controller(lambda params, x0: jnp.float32(0.0), step, tick, 20)
    res = jax.jit(lambda p: run(ship, slow, p, bj.PlantState.initial(speed=1.0), 200))(jnp.float32(4e5))
    X = np.asarray(res.trajectory[3]["X"]).reshape(10, 20)
    assert np.all(X == X[:, :1]) and len(np.unique(X[:, 0])) == 10 and X[0, 0] == pytest.approx(4e5 * 2.0)
    with pytest.raises(ValueError, match="whole number of periods"):
        run(ship, slow, jnp.float32(4e5), bj.PlantState.initial(speed=1.0), 30)
    passthrough = Controller(lambda p, x0: (), lambda p, s, obs: (obs.reference, s, {}))
    both = cascade(slow, passthrough)
    res2 = jax.jit(lambda p: run(ship, both, (p, ()), bj.PlantState.initial(speed=1.0), 200))(jnp.float32(4e5))
    np.testing.assert_array_equal(np.asarray(res2.trajectory[3]["outer"]["X"]), np.asarray(res.trajectory[3]["X"]))
    with pytest.raises(ValueError, match="multi-rate"):
        hold(slow, 5)
    with pytest.raises(ValueError, match="multi-rate"):
        switch([slow], 0, lambda phase, obs: phase)
    with pytest.raises(ValueError, match="only one"):
        cascade(slow, slow)
    from berthjax import encounter as E
    from berthjax.traffic import Targets

    with pytest.raises(ValueError, match="unknown traffic avoidance method 'bogus'"):
        E.traffic_avoidance(make_path(np.array([[0.0, 0.0], [1000.0, 0.0]])), 4.0, Targets.from_lists(E.head_on()), ship, 0.1, "bogus")


@pytest.mark.slow
def test_the_encounters_sbmpc_is_a_protocol_controller():
    """:func:`berthjax.encounter.traffic_avoidance` (the SB-MPC choosing its behaviour every 5 s)
    through :func:`run` flies the encounter simulator's head-on: the same track to float rounding
    and the same behaviour at the end (the encounter scores the same controller in the same loop)."""
    from berthjax import encounter as E
    from berthjax.colregs import ColregsParams
    from berthjax.guidance import LOSParams
    from berthjax.sbmpc import SBMPCParams
    from berthjax.traffic import Targets

    ship = bj.Ship.default()
    spec = E.head_on(4000.0, offset=50.0)
    duration, dt = 400.0, 0.1
    r = E.encounter(spec, duration=duration)
    vpm = E.traffic_vpm()
    L = float(ship.vessel.L)
    params = E.TrafficAvoidanceParams(LOSParams.thesis(ship), LowLevelGains.thesis(ship), vpm, ColregsParams.default(L),
                                      SBMPCParams.default(L, float(vpm.omega_max)))
    path, x0 = E._own_start((0.0, 0.0, 0.0), 4.0, 16000.0)
    ctrl = E.traffic_avoidance(path, jnp.float32(4.0), Targets.from_lists(spec), ship, jnp.float32(dt))
    res = jax.jit(lambda p: run(ship, ctrl, p, x0, int(round(duration / dt))))(params)
    eta = np.asarray(res.trajectory[1].eta)
    np.testing.assert_allclose(eta[:, :2], r["trajectory"]["eta"][:, :2], rtol=0, atol=1e-2)
    assert float(np.max(np.abs(eta[:, 1]))) > 10.0  # it did give way (the path runs due north along east = 0)
    assert float(res.state.behaviour.offset) == pytest.approx(math.radians(float(r["trajectory"]["course_offset_deg"][-1])), abs=1e-6)
