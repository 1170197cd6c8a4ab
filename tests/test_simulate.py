"""Simulation core: jit, vmap, gradients, precision, mirror symmetry, numpy parity."""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import berthjax as bj
from berthjax import simulate


def _manoeuvre(n, dtype=jnp.float32):
    """A zig-zag-like command: surge thrust, sway push, alternating yaw moment."""
    t = jnp.arange(n, dtype=dtype) * 0.1
    return jnp.stack([1.5e5 + 5e4 * jnp.sin(t / 50), 8e4 * jnp.sin(t / 90), 1.2e7 * jnp.sign(jnp.sin(t / 120))], axis=1)


roll = jax.jit(bj.rollout_open_loop, static_argnames=("ideal", "record"))


def test_jit_equals_no_jit(ship):
    x0 = bj.PlantState.initial(speed=3.0, heading=0.3)
    env = bj.Environment.from_degrees(0.2, 45.0, 8.0, 200.0)
    taus = _manoeuvre(10)  # (op by op, each step costs ~1 s of dispatch)
    xj, _ = roll(ship, x0, taus, env, record=False)
    with jax.disable_jit():
        x = x0
        for k in range(10):
            x, _ = bj.step(ship, x, taus[k], env)
    for a, b in zip(jax.tree_util.tree_leaves(xj), jax.tree_util.tree_leaves(x)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-5, atol=1e-5)


def test_vmap_equals_loop(ship):
    heads = jnp.array([0.0, 1.0, -2.5, 3.0])
    speeds = jnp.array([0.0, 2.0, 4.0, 1.0])
    envs = jax.vmap(lambda c: bj.Environment(c, c * 3.0, 20 * c, -c))(jnp.array([0.0, 0.1, 0.2, 0.3]))
    taus = _manoeuvre(200)
    x0s = jax.vmap(lambda h, s: bj.PlantState.initial(heading=h, speed=s))(heads, speeds)
    batched, _ = jax.jit(jax.vmap(lambda x, e: bj.rollout_open_loop(ship, x, taus, e, record=False)))(x0s, envs)
    for i in range(4):
        env_i = jax.tree_util.tree_map(lambda a: a[i], envs)
        xi, _ = roll(ship, bj.PlantState.initial(heading=heads[i], speed=speeds[i]), taus, env_i, record=False)
        np.testing.assert_allclose(np.asarray(batched.eta[i]), np.asarray(xi.eta), rtol=1e-5, atol=1e-3)
        np.testing.assert_allclose(np.asarray(batched.nu[i]), np.asarray(xi.nu), rtol=1e-5, atol=1e-6)


def _final_pose_loss(ship, theta, x0, taus, env, ideal):
    """Final north + 2·east + 1000·ψ after the manoeuvre, as a function of θ = (mass scale,
    tunnel u_half, yaw-moment scale, current speed)."""
    v = ship.vessel.replace(m=ship.vessel.m * theta[0])
    t = ship.thrusters.replace(tun_u_half=theta[1])
    s = ship.replace(vessel=v, thrusters=t)
    env = env.replace(current_speed=theta[3])
    xf, _ = bj.rollout_open_loop(s, x0, taus * jnp.stack([1.0, 1.0, theta[2]]), env, ideal=ideal, record=False)
    return xf.eta[0] + 2.0 * xf.eta[1] + 1000.0 * xf.eta[2]


@pytest.mark.parametrize("ideal", [True, False])
def test_gradient_matches_finite_differences(ship, ideal):
    with jax.enable_x64(True):
        s64 = bj.astype(ship, jnp.float64)
        x0 = bj.PlantState.initial(speed=3.0, dtype=jnp.float64)
        env = bj.astype(bj.Environment.from_degrees(0.2, 30.0, 6.0, 250.0), jnp.float64)
        taus = _manoeuvre(1500, jnp.float64)  # 150 s
        theta = jnp.array([1.0, 2.0, 1.0, 0.2], jnp.float64)
        f = jax.jit(lambda th: _final_pose_loss(s64, th, x0, taus, env, ideal))
        g = np.asarray(jax.grad(f)(theta))
        assert np.all(np.isfinite(g))
        for i in range(4):
            h = 1e-6 * max(1.0, abs(float(theta[i])))
            e = jnp.zeros(4, jnp.float64).at[i].set(h)
            fd = (float(f(theta + e)) - float(f(theta - e))) / (2 * h)
            assert g[i] == pytest.approx(fd, rel=2e-4, abs=1e-6 * max(1.0, abs(fd))), f"parameter {i}"


@partial(jax.jit, static_argnames=("ideal",))
def _edge_value_and_grad(x0, ship, env, taus, ideal):
    def loss(x0, ship, env):
        xf, _ = bj.rollout_open_loop(ship, x0, taus, env, ideal=ideal, record=False)
        return jnp.sum(xf.eta) + jnp.sum(xf.nu) + 1e-6 * jnp.sum(xf.thr.thrust) + jnp.sum(xf.thr.alpha)

    return jax.value_and_grad(loss, argnums=(0, 1, 2))(x0, ship, env)


@pytest.mark.parametrize(
    "case",
    ["zero_speed_zero_thrust", "heading_plus_pi", "heading_minus_pi", "zero_relative_wind", "pure_sway"],
)
@pytest.mark.slow
@pytest.mark.xdist_group("plant-edge-gradients")  # one worker traces and compiles the two programs; the other cases reuse them
def test_no_nan_in_gradients_at_edge_cases(ship, case):
    taus = jnp.zeros((50, 3))
    x0 = bj.PlantState.initial()
    env = bj.Environment.calm()
    if case == "heading_plus_pi":
        x0 = bj.PlantState.initial(heading=math.pi, speed=2.0)
        taus = _manoeuvre(50)
    elif case == "heading_minus_pi":
        x0 = bj.PlantState.initial(heading=-math.pi, speed=0.0)
        taus = _manoeuvre(50)
    elif case == "zero_relative_wind":
        env = bj.Environment.from_degrees(wind_speed=4.0, wind_from_deg=180.0)  # blowing north at 4 m/s
        x0 = bj.PlantState.initial(speed=4.0)  # heading north at 4 m/s: no relative wind
    elif case == "pure_sway":
        x0 = bj.PlantState.initial().replace(nu=jnp.array([0.0, 0.3, 0.0]))
    for ideal in (True, False):
        val, grads = _edge_value_and_grad(x0, ship, env, taus, ideal)
        assert np.isfinite(float(val))
        for leaf in jax.tree_util.tree_leaves(grads):
            assert np.all(np.isfinite(np.asarray(leaf))), case


def test_float32_agrees_with_float64_over_600s(ship):
    env32 = bj.Environment.from_degrees(0.2, 45.0, 8.0, 200.0)
    x32, _ = roll(ship, bj.PlantState.initial(speed=4.0), _manoeuvre(6000), env32, record=False)
    with jax.enable_x64(True):
        s64 = bj.astype(ship, jnp.float64)
        x64, _ = roll(s64, bj.PlantState.initial(speed=4.0, dtype=jnp.float64), _manoeuvre(6000, jnp.float64),
                      bj.astype(env32, jnp.float64), record=False)
        assert x64.eta.dtype == jnp.float64
    d = np.abs(np.asarray(x32.eta[:2], np.float64) - np.asarray(x64.eta[:2]))
    assert d.max() < 0.1, d
    assert float(np.hypot(*np.asarray(x64.eta[:2]))) > 1000.0  # it actually went somewhere


def test_numpy_model_is_the_same_model(ship):
    """The same functions run on numpy arrays (the benchmark baseline) give the JAX result."""
    env = bj.Environment.from_degrees(0.2, 45.0, 8.0, 200.0)
    taus = _manoeuvre(100)
    with jax.enable_x64(True):
        xj, _ = roll(bj.astype(ship, jnp.float64), bj.PlantState.initial(speed=3.0, dtype=jnp.float64),
                     jnp.asarray(taus, jnp.float64), bj.astype(env, jnp.float64), record=False)
    shp, e = bj.to_numpy(ship), bj.to_numpy(env)
    x = bj.to_numpy(bj.PlantState.initial(speed=3.0))
    tn = np.asarray(taus, np.float64)
    for k in range(100):
        x, _ = bj.step(shp, x, tn[k], e, 0.1)
    assert isinstance(x.eta, np.ndarray)
    np.testing.assert_allclose(x.eta, np.asarray(xj.eta), rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(x.thr.thrust, np.asarray(xj.thr.thrust), rtol=1e-9, atol=1e-4)


def _mirror_state(x):
    return bj.PlantState(
        eta=x.eta * jnp.array([1.0, -1.0, -1.0]),
        nu=x.nu * jnp.array([1.0, -1.0, -1.0]),
        thr=bj.ThrusterState(alpha=-x.thr.alpha[..., ::-1], thrust=x.thr.thrust[..., jnp.array([1, 0, 2])] * jnp.array([1.0, 1.0, -1.0])),
    )


@pytest.mark.parametrize("ideal", [True, False])
def test_mirror_symmetry(ship, ideal):
    """Mirroring about the north axis: (N, E, ψ) → (N, −E, −ψ), (u, v, r) → (u, −v, −r),
    τ → (X, −Y, −N), port ↔ starboard azimuth with α → −α; wind and current mirrored too."""
    env = bj.Environment.from_degrees(0.25, 40.0, 9.0, 120.0)
    env_m = env.replace(current_towards=-env.current_towards, wind_towards=-env.wind_towards)
    x0 = bj.PlantState.initial(north=10.0, east=50.0, heading=0.4, speed=3.0)
    x0 = x0.replace(nu=jnp.array([3.0, 0.2, 0.004]))
    taus = _manoeuvre(3000)
    _, (_, xs, _) = roll(ship, x0, taus, env, ideal=ideal)
    _, (_, xm, _) = roll(ship, _mirror_state(x0), taus * jnp.array([1.0, -1.0, -1.0]), env_m, ideal=ideal)
    mirrored = _mirror_state(xs)
    np.testing.assert_allclose(np.asarray(xm.eta), np.asarray(mirrored.eta), rtol=1e-4, atol=2e-2)
    np.testing.assert_allclose(np.asarray(xm.nu), np.asarray(mirrored.nu), rtol=1e-4, atol=1e-5)
    if not ideal:
        np.testing.assert_allclose(np.asarray(xm.thr.thrust), np.asarray(mirrored.thr.thrust), rtol=1e-4, atol=5.0)
    # and the trajectory is not trivially symmetric on its own
    assert np.abs(np.asarray(xs.eta[:, 1])).max() > 100.0


def test_closed_loop_rollout_and_report(ship):
    """rollout() passes the previous StepReport to the controller (for anti-windup)."""
    def controller(t, x, c, rep):
        return jnp.array([5e6, 0.0, 0.0]), c + (rep.scale < 1.0).astype(jnp.float32)

    run = jax.jit(lambda s, x0: bj.rollout(s, x0, controller, jnp.float32(0.0), n_steps=100))
    xf, n_sat, (t, xs, reps) = run(ship, bj.PlantState.initial())
    assert float(n_sat) == 99.0  # 5 MN ahead exceeds the azimuths. 2 × 2 MN: saturated from the first report on
    np.testing.assert_allclose(np.asarray(t)[[0, -1]], [0.1, 10.0], rtol=1e-5)
    assert np.all(np.asarray(reps.scale) < 1.0)


def test_closed_loop_segments_tick_and_supervisor(ship):
    """The one closed loop's options: a run continued from its LoopResult (report0, k0) is the same
    run; a tick every `every` steps updates the controller state the law then holds; the supervisor
    sees the state before and after each step and what it returns is recorded and folded."""
    def law(t, x, c, rep):
        held, n_sat, t_seen = c
        return jnp.array([held, 0.0, -2e7 * x.nu[2]]), (held, n_sat + (rep.scale < 1.0), t), x.nu[0]

    def tick(t, x, c, rep):  # a slow surge set-point: thrust towards 3 m/s, decided every 20 steps
        return (jnp.clip(4e5 * (3.0 - x.nu[0]), -3e6, 5e6), c[1], c[2])

    def supervise(t1, x, c, rep, x1, rep1, info):
        return x1, c, rep1, {"u_before": info, "du": x1.nu[0] - x.nu[0], "t1": t1}

    def fold(acc, k, t, x, rep, info):
        return acc + info["du"]

    c0 = (jnp.float32(0.0), jnp.float32(0.0), jnp.float32(-1.0))
    run = partial(simulate.closed_loop, ship, law=law, every=20, tick=tick, supervisor=supervise, fold=fold, record="info")
    x0 = bj.PlantState.initial(speed=1.0)
    whole = jax.jit(lambda x: run(x, ctrl_state0=c0, n_steps=200, acc0=0.0))(x0)
    a = jax.jit(lambda x: run(x, ctrl_state0=c0, n_steps=100, acc0=0.0))(x0)
    b = jax.jit(lambda r: run(r.x, ctrl_state0=r.state, n_steps=100, acc0=r.acc, report0=r.report, k0=100))(a)
    for u, v in zip(jax.tree_util.tree_leaves((whole.x, whole.state, whole.report)), jax.tree_util.tree_leaves((b.x, b.state, b.report))):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
    np.testing.assert_array_equal(np.asarray(b.acc), np.asarray(whole.acc))  # the fold carried over the segments
    np.testing.assert_allclose(float(whole.acc), float(whole.x.nu[0] - x0.nu[0]), rtol=1e-4, atol=1e-6)  # the fold saw every step's du
    info = whole.trajectory
    np.testing.assert_allclose(np.asarray(info["t1"])[[0, -1]], [0.1, 20.0], rtol=1e-5)
    assert float(whole.state[2]) == pytest.approx(19.9, rel=1e-5)  # the law saw the step's start time
    assert 0.0 < float(whole.state[0]) and float(whole.x.nu[0]) > 1.0  # the held surge command pushed it on
    with pytest.raises(ValueError, match="whole number of periods"):
        run(x0, ctrl_state0=c0, n_steps=30, acc0=0.0)
    with pytest.raises(ValueError, match="needs a tick"):
        simulate.closed_loop(ship, x0, law, c0, 20, every=20)
    with pytest.raises(ValueError, match="record must be"):
        simulate.closed_loop(ship, x0, law, c0, 20, record="infos")
