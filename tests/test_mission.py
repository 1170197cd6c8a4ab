"""The whole mission in one scan: phases, termination, batches, segments and gradients."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax import mission as M
from berthjax.allocation import pseudo_inverse
from berthjax.reference_model import ref_model_matrices
from berthjax.environment import Environment
from berthjax.runner import batch_world, expand, prepare, run_mission
from berthjax.scenario_file import MissionSpec
from berthjax.simulate import StepReport


def open_water_transit(**kw):
    """1.2 km north in open water, then the 100 m sideways step east onto the berth."""
    base = dict(name="ow-transit", duration=2400.0, start={"north": 0.0, "east": 0.0, "heading_deg": 0.0, "speed": 2.0},
                berth={"north": 1200.0, "east": 100.0, "heading_deg": 0.0})
    base.update(kw)
    return MissionSpec(**base)


def open_water_berth(**kw):
    """The thesis's DP step (start_phase = berth): 30 m sideways at constant heading."""
    base = dict(name="ow-berth", duration=700.0, start_phase="berth", start={"north": 0.0, "east": 0.0, "heading_deg": 0.0},
                berth={"north": 0.0, "east": 30.0, "heading_deg": 0.0})
    base.update(kw)
    return MissionSpec(**base)


@pytest.fixture(scope="module")
def transit_result():
    prep = prepare(open_water_transit())
    return prep, run_mission(prep)


@pytest.mark.slow
@pytest.mark.xdist_group("transit_result")  # one worker computes the module fixture once
def test_transit_mission_berths_through_every_phase(transit_result):
    prep, r = transit_result
    assert r["status"] == "berthed" and not r["collided"]
    assert r["berth_position_error_m"] <= 0.5 and r["berth_heading_error_deg"] <= 0.5
    assert r["time_to_berth_s"] is not None and r["time_to_berth_s"] <= r["duration_s"]
    ph = np.asarray(r["trajectory"].phase)
    assert np.all(np.diff(ph) >= 0), "phases only move forwards"
    assert set(np.unique(ph)) == {M.TRANSIT, M.APPROACH, M.BERTH, M.DONE} - ({M.TRANSIT} if ph[0] != 0 else set())
    assert all(v is not None and v > 0 for v in r["phase_times_s"].values() if v is not None)
    assert r["min_clearance_m"] is None  # open water, no obstacles
    assert abs(r["path_length_m"] - 1200.0) < 1.0  # P_b^i is 100 m west of the berth, the path ends there


@pytest.mark.slow
@pytest.mark.xdist_group("transit_result")  # one worker computes the module fixture once
def test_guidance_at_1_hz_holds_its_set_points_and_berths_like_the_single_rate_loop(transit_result):
    """MissionParams.guidance_every = 10: the guidance runs at 1 Hz and its set-points are held for
    10 steps (zero-order hold) while the plant, DP and phase logic run at 10 Hz; on this mission
    it berths like the single-rate loop (same phases, time to berth within 2 %)."""
    _, r1 = transit_result
    prep = prepare(open_water_transit())
    prep.params = prep.params.replace(guidance_every=10)
    r = run_mission(prep)
    assert r["status"] == "berthed" and r["berth_position_error_m"] <= 0.5 and r["berth_heading_error_deg"] <= 0.5
    assert r["time_to_berth_s"] == pytest.approx(r1["time_to_berth_s"], rel=0.02)
    assert r["cross_track_rms_m"] == pytest.approx(r1["cross_track_rms_m"], rel=0.1, abs=0.5)
    tr = r["trajectory"]
    following = np.asarray(tr.phase) < M.BERTH
    n = (int(np.argmin(following)) // 10) * 10  # whole guidance periods before DP
    u_d = np.asarray(tr.u_d)[:n].reshape(-1, 10)
    assert n >= 1000 and np.all(u_d == u_d[:, :1]), "set-points change only at guidance ticks"
    assert len(np.unique(u_d[:, 0])) > 10  # and they do change from tick to tick
    with pytest.raises(ValueError, match="guidance_every"):
        M.simulate_mission(prep.ship, prep.world, prep.gains, prep.params, prep.x0, prep.m0, n_steps=15, dt=jnp.float32(0.1))
    with pytest.raises(ValueError, match="guidance_every must be a whole number"):
        M.simulate_mission(prep.ship, prep.world, prep.gains, prep.params.replace(guidance_every=0), prep.x0, prep.m0, n_steps=10,
                           dt=jnp.float32(0.1))


@pytest.mark.xdist_group("transit_result")  # one worker computes the module fixture once
def test_terminated_mission_is_frozen(transit_result):
    prep, r = transit_result
    tr = r["trajectory"]
    # run again with a longer duration: the result does not depend on how long is scanned after the end
    spec = open_water_transit(duration=3000.0)
    r2 = run_mission(prepare(spec))
    assert r2["status"] == "berthed"
    np.testing.assert_array_equal(np.asarray(r2["trajectory"].x.eta)[: len(tr.t)], np.asarray(tr.x.eta))
    assert r2["time_to_berth_s"] == r["time_to_berth_s"]


def _batch_of(prep, envs, n_steps, record=True, guidance=None):
    """The missions of ``prep`` in weathers ``envs`` as one batch; ``guidance`` None = as
    run_mission computes one (the two forms agree only to float rounding)."""
    world = batch_world([prep.world.replace(env=e) for e in envs])
    guidance = M.needs_guidance(prep.m0) if guidance is None else guidance
    return M.simulate_batch(prep.ship, world, prep.gains, prep.params, expand(prep.x0, len(envs)), expand(prep.m0, len(envs)),
                            n_steps=n_steps, dt=jnp.float32(0.1), record=record, guidance=guidance)


@pytest.mark.slow
def test_alone_equals_inside_a_batch_bit_for_bit():
    """Alone = run_mission (two scanned segments of 1000 steps, the second frozen past 120 s); in a
    batch = one 1200-step scan of 13 missions: equal bit for bit, so neither the batch, the
    position in it, nor the segmentation changes a trajectory."""
    spec = open_water_berth(duration=120.0, environment=dict(current_speed=0.2, current_towards_deg=30.0, wind_speed=8.0,
                                                            wind_from_deg=200.0))
    prep = prepare(spec)
    alone = run_mission(prep)  # 120 s: two segments of 1000 steps
    others = [Environment.from_degrees(0.1 * i, 40.0 * i, float(i), 17.0 * i) for i in range(12)]
    target = prep.world.env
    for pos in (0, 5, 12):  # 13 missions = two blocks of 8: first, inside the first block, in the (padded) second
        envs = others[:pos] + [target] + others[pos:]
        _, rec = _batch_of(prep, envs, 1200)
        np.testing.assert_array_equal(np.asarray(rec.x.eta[pos]), np.asarray(alone["trajectory"].x.eta))
        np.testing.assert_array_equal(np.asarray(rec.x.nu[pos]), np.asarray(alone["trajectory"].x.nu))


@pytest.mark.slow
def test_a_mission_in_dp_needs_no_path_following():
    """A mission that starts in DP never hands back, so run and montecarlo scan it with
    ``guidance=False`` (no path, VPM or speed profile computed): each step gives the same motion,
    mission state and gradients as with the dead path-following branch computed — to float
    rounding (XLA fuses the two programs differently; each is bit-identical to itself across
    batches, tested above).  Checked step by step from DP states along a real berthing."""
    spec = open_water_berth(duration=120.0, environment=dict(current_speed=0.2, current_towards_deg=30.0, wind_speed=8.0,
                                                            wind_from_deg=200.0))
    prep = prepare(spec)
    assert not M.needs_guidance(prep.m0) and M.needs_guidance(prepare(open_water_transit()).m0)
    P = pseudo_inverse(prep.ship.thrusters)
    mats = ref_model_matrices(prep.gains.ref, 0.1)
    step = jax.jit(lambda x, m, rep, guidance: M.mission_step(prep.ship, prep.world, prep.gains, prep.params, x, m, rep,
                                                              jnp.float32(0.1), False, P, mats, guidance=guidance)[:3],
                   static_argnums=3)
    x, m, rep = prep.x0, prep.m0, StepReport.idle(jnp.float32)
    for k in range(40):  # 40 steps of the berthing from rest, compared after each
        xa, ma, ra = step(x, m, rep, True)
        xb, mb, rb = step(x, m, rep, False)
        np.testing.assert_allclose(np.asarray(xa.eta), np.asarray(xb.eta), rtol=0, atol=1e-4)
        np.testing.assert_allclose(np.asarray(xa.nu), np.asarray(xb.nu), rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.asarray(ra.tau), np.asarray(rb.tau), rtol=1e-5, atol=1.0)
        for f in ("status", "phase", "dp_on", "t_enter", "n_follow", "vpm_steps"):
            np.testing.assert_array_equal(np.asarray(getattr(ma, f)), np.asarray(getattr(mb, f)), err_msg=f)
        for f in ("z", "min_clearance", "max_heading_dev"):
            np.testing.assert_allclose(np.asarray(getattr(ma, f)), np.asarray(getattr(mb, f)), rtol=1e-4, atol=1e-6, err_msg=f)
        x, m, rep = xb, mb, rb
    assert float(jnp.abs(x.nu[1])) > 1e-4  # it is moving sideways towards the berth
    # one step's gradient with respect to the DP gains, from a DP state 20 m off the reference
    x = prep.x0.replace(eta=jnp.array([0.0, 20.0, 0.05]), nu=jnp.array([0.1, 0.3, 0.001]))
    P = pseudo_inverse(prep.ship.thrusters)

    def f(dp, guidance):
        g = prep.gains.replace(dp=dp)
        x1, _, _, rec = M.mission_step(prep.ship, prep.world, g, prep.params, x, prep.m0, StepReport.idle(jnp.float32), 0.1, False, P,
                                       guidance=guidance)
        return jnp.sum(x1.nu * jnp.array([1.0, 1.0, 100.0])) + 1e-6 * jnp.sum(rec.tau_cmd)

    ga, gb = (jax.jit(jax.grad(f), static_argnums=1)(prep.gains.dp, g) for g in (True, False))
    for a, b in zip(jax.tree_util.tree_leaves(ga), jax.tree_util.tree_leaves(gb)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-12)
    assert any(np.any(np.asarray(a) != 0) for a in jax.tree_util.tree_leaves(gb))


def test_collision_with_an_obstacle_terminates_and_freezes():
    prep = prepare(open_water_berth(duration=500.0))
    # put an unforeseen obstacle where the DP step goes (the hull reaches it sideways)
    c = prep.world.circles
    circles = c.replace(centres=c.centres.at[0].set(jnp.array([0.0, 60.0])), radii=c.radii.at[0].set(15.0), mask=c.mask.at[0].set(True))
    prep.world = prep.world.replace(circles=circles)
    r = run_mission(prep)
    assert r["status"] == "collided" and r["collided"]
    assert -1.0 < r["min_clearance_m"] <= 0.0
    eta = np.asarray(r["trajectory"].x.eta)
    assert r["duration_s"] < 500.0 and len(eta) == int(round(r["duration_s"] / 0.1))


def test_non_finite_weather_diverges_cleanly():
    prep = prepare(open_water_berth(duration=50.0))
    prep.world = prep.world.replace(env=prep.world.env.replace(current_speed=jnp.asarray(jnp.nan, jnp.float32)))
    r = run_mission(prep)
    assert r["status"] == "diverged"
    assert np.all(np.isfinite(np.asarray(r["trajectory"].x.eta)))  # the last finite state is kept


def test_speed_setpoint_slows_before_a_bend_and_at_the_end():
    from berthjax.path import make_path

    params = M.MissionParams.default()
    straight = make_path(np.column_stack([np.linspace(0, 5000, 501), np.zeros(501)]))
    u, _ = M.speed_setpoint(params, straight, jnp.float32(0.0), jnp.float32(5000.0))
    assert float(u) == pytest.approx(4.0)
    u_end, _ = M.speed_setpoint(params, straight, jnp.float32(4800.0), jnp.float32(200.0))
    assert float(u_end) <= float(params.handover_speed) + 1e-6
    th = np.linspace(0, math.pi / 2, 80)
    pts = np.concatenate([np.column_stack([np.linspace(-2000, 0, 201), np.zeros(201)]),
                          np.column_stack([200 * np.sin(th), 200 - 200 * np.cos(th)])[1:],
                          np.column_stack([np.full(100, 200.0), np.linspace(205, 2200, 100)])])
    bend = make_path(pts)
    u_far, _ = M.speed_setpoint(params, bend, jnp.float32(500.0), jnp.float32(4000.0))
    u_b, _ = M.speed_setpoint(params, bend, jnp.float32(1900.0), jnp.float32(3000.0))
    assert float(u_far) == pytest.approx(4.0)
    assert float(u_b) < 2.5  # a 200 m radius needs < 2 m/s (with the margin), and the ship is 100 m before it
    assert float(M.curve_speed(params, jnp.float32(1 / 200.0))) < 2.0


@pytest.fixture(scope="module")
def step_grad():
    prep = prepare(open_water_transit(circles=[(300.0, 0.0, 40.0)]))

    def f(x):
        x1, m1, rep, rec = M.mission_step(prep.ship, prep.world, prep.gains, prep.params, x, prep.m0, StepReport.idle(),
                                          jnp.float32(0.1))
        return jnp.sum(x1.nu) + 1e-9 * jnp.sum(rec.tau_cmd) + rec.clearance * 1e-3

    return prep, jax.jit(jax.grad(f)), jax.jit(f)


@pytest.mark.slow
@pytest.mark.xdist_group("step_grad")  # one worker computes the module fixture once
def test_mission_step_gradient_matches_finite_differences(step_grad):
    """d(next ν, commanded τ, clearance)/d(pose, velocity) of one mission step against central
    differences (float32: steps of 0.5 m and 1 mrad, 5 % tolerance).  Gradients through whole
    rollouts are checked in tests/test_tuning.py (DP with TA) and tests/test_simulate.py (plant)."""
    prep, grad, f = step_grad
    x = prep.x0.replace(eta=jnp.array([100.0, 20.0, 0.05]), nu=jnp.array([2.0, 0.1, 0.001]))
    g = grad(x)
    for field, i, h in (("eta", 1, 0.5), ("eta", 2, 1e-3), ("nu", 0, 0.01)):
        base = getattr(x, field)
        up = float(f(x.replace(**{field: base.at[i].add(h)})))
        dn = float(f(x.replace(**{field: base.at[i].add(-h)})))
        fd = (up - dn) / (2 * h)
        an = float(getattr(g, field)[i])
        assert an == pytest.approx(fd, rel=0.05, abs=1e-4), (field, i, an, fd)


@pytest.mark.parametrize("case", ["zero-speed", "heading-pi", "at-obstacle", "zero-thrust"])
@pytest.mark.xdist_group("step_grad")  # one worker computes the module fixture once
def test_mission_step_gradients_are_finite_at_edge_cases(step_grad, case):
    prep, grad, _ = step_grad
    x = prep.x0
    if case == "zero-speed":
        x = x.replace(nu=jnp.zeros(3))
    elif case == "heading-pi":
        x = x.replace(eta=x.eta.at[2].set(jnp.pi))
    elif case == "at-obstacle":
        x = x.replace(eta=jnp.array([300.0 - 40.0 - 147.0, 0.0, 0.0]))  # bow exactly touching the circle
    elif case == "zero-thrust":
        x = x.replace(thr=x.thr.replace(thrust=jnp.zeros_like(x.thr.thrust)))
    g = grad(x)
    for leaf in jax.tree_util.tree_leaves(g):
        assert np.all(np.isfinite(np.asarray(leaf))), case


def test_land_aware_rotor_sends_the_ship_round_the_open_side():
    from berthjax.land import land_field

    prep = prepare(open_water_transit())
    # land east of east = 60 m; obstacle centred on the path at north 600 with radius 40: the gap to
    # the land on its east side is 20 m, too narrow; on its west side open water
    free = np.ones((400, 400), bool)
    free[:, 212:] = False  # cells of 5 m, origin (−1000, −1000): east boundary at −1000 + 212·5 = 60 m
    land = land_field(free, 5.0, (-1000.0, -1000.0))
    c = prep.world.circles
    circles = c.replace(centres=c.centres.at[0].set(jnp.array([600.0, 0.0])), radii=c.radii.at[0].set(40.0), mask=c.mask.at[0].set(True))
    world = prep.world.replace(land=land, circles=circles)
    w = jnp.array([1200.0, 0.0])
    # ship slightly east of the path: the discriminator alone would pass east (+1); land flips it to west (−1)
    from berthjax.vpm import rotor_direction

    x = jnp.array([0.0, 5.0])
    assert float(rotor_direction(x, circles.centres, w)[0]) == 1.0
    prefer = M.land_aware_rotor(world, prep.gains.vpm, x, w)
    assert float(prefer[0]) == -1.0
    assert np.all(np.asarray(prefer[1:]) == 0.0)


def test_only_obstacles_that_block_the_path_engage_the_vpm():
    prep = prepare(open_water_transit(circles=[(600.0, 30.0, 40.0), (600.0, 400.0, 40.0), (3000.0, 0.0, 40.0)]))
    w, p = prep.world, prep.params
    big = jnp.full(w.circles.radii.shape, 100.0)
    rel_c, rel_p = M.blocking_obstacles(p, w, prep.gains.vpm, jnp.float32(0.0), big, jnp.full(w.polygons.mask.shape, 100.0))
    rel_c = np.asarray(rel_c & w.circles.mask)
    assert rel_c[0] and not rel_c[1]  # on the path / 370 m off it
    assert not rel_c[2]  # beyond the path's end (1200 m)
    far = jnp.full(w.circles.radii.shape, 5000.0)
    assert not np.any(np.asarray(M.blocking_obstacles(p, w, prep.gains.vpm, jnp.float32(0.0), far, far[:4])[0]))


def test_an_obstacle_on_the_ships_own_course_engages_the_vpm_even_off_the_path():
    """A ship lagging behind a bend sweeps water the path does not: the course line counts too."""
    prep = prepare(open_water_transit(circles=[(600.0, 400.0, 40.0)]))
    w, p = prep.world, prep.params
    near = jnp.full(w.circles.radii.shape, 300.0)
    args = (p, w, prep.gains.vpm, jnp.float32(0.0), near, jnp.full(w.polygons.mask.shape, 300.0))
    assert not bool(M.blocking_obstacles(*args)[0][0])  # 370 m off the path: the path test alone ignores it
    x = jnp.array([0.0, 0.0])
    towards = jnp.arctan2(400.0, 600.0)
    assert bool(M.blocking_obstacles(*args, x, towards)[0][0])  # but the ship is heading straight at it
    assert not bool(M.blocking_obstacles(*args, x, towards - 1.0)[0][0])  # and not when it heads elsewhere


@pytest.mark.slow
def test_traffic_in_a_mission_is_avoided_and_collides_when_it_hits():
    """A target crossing the open-water transit from starboard (give way): the mission's SB-MPC
    keeps clear and still berths; the same target on the own ship's track with the ship unable to
    avoid it (no time) ends the mission as a collision, and min_cpa_m is reported."""
    ferry = dict(north=700.0, east=900.0, course_deg=270.0, speed=3.0, length=150.0, beam=25.0)
    r = run_mission(prepare(open_water_transit(traffic=[ferry], duration=700.0)), record=False)
    assert r["traffic"] == 1 and r["min_cpa_m"] is not None and r["min_cpa_m"] > 50.0 and r["status"] != "collided"
    ram = dict(north=300.0, east=0.0, course_deg=180.0, speed=3.0, length=150.0, beam=25.0)  # head-on, 300 m ahead
    r2 = run_mission(prepare(open_water_transit(traffic=[ram], duration=200.0)), record=False)
    assert r2["status"] == "collided" and r2["min_cpa_m"] <= 0.0


def test_thesis_avoidance_mode_flies_the_thesis_vpm_law():
    """``MissionGains.avoidance = "thesis"``: the mission's guidance commands the thesis's VPM law
    (berthjax.avoidance.thesis_vpm_command, the chapter-8 loop's) with the waypoint one sensor range
    ahead, where the harbour VPM — on hull distances, with its add-ons — commands something else;
    the default is untouched and an unknown mode is refused."""
    import jax
    import jax.numpy as jnp

    from berthjax.avoidance import thesis_vpm_command
    from berthjax.mission.guidance import _guidance
    from berthjax.path import arc_interp
    from berthjax.runner import prepare
    from berthjax.tuning.vpm import field_spec

    prep = prepare(field_spec(600.0, circles=[(900.0, 60.0, 80.0)]))
    x = prep.x0.replace(eta=jnp.asarray([0.0, 0.0, 0.02], jnp.float32))
    thesis = prep.gains.replace(avoidance="thesis")
    g = jax.jit(lambda gains: _guidance(prep.ship, prep.world, gains, prep.params, x, prep.m0, 0.0, 0.1, 32))
    g_t, g_h = g(thesis), g(prep.gains)
    assert bool(g_t.active) and bool(g_h.active)
    w = jnp.stack(arc_interp(prep.world.path, prep.gains.vpm.sensor_range, [prep.world.path.points[:, 0], prep.world.path.points[:, 1]]))
    r_vpm, seen = thesis_vpm_command(prep.gains.vpm, x, prep.world.circles, None, w, prep.m0.r_prev, 0.1, 0.5 * prep.ship.vessel.B)
    assert bool(seen) and float(g_t.r_d) == pytest.approx(float(jnp.clip(r_vpm, -prep.gains.vpm.omega_max, prep.gains.vpm.omega_max)), abs=1e-9)
    assert float(g_t.r_d) != float(g_h.r_d)
    with pytest.raises(ValueError, match="avoidance"):
        _guidance(prep.ship, prep.world, prep.gains.replace(avoidance="greedy"), prep.params, x, prep.m0, 0.0, 0.1, 32)


@pytest.mark.slow
def test_a_ship_at_rest_in_transit_drifting_astern_gets_under_way_again():
    """Dense field 12's deadlock (issue 20), as the state a stop-and-go leaves: at rest on the path,
    drifting 2 cm/s astern with 1 mm/s of sway, both azimuths pointing astern (where the braking
    left them).  Eq. 5.2 with β = atan2(v, u) there asked for a full turn whose sign followed the
    sway speed, and the azimuths chased it for the rest of the mission; with the heading standing in
    for the course the ship gets under way along its path."""
    import dataclasses

    from berthjax.simulate import PlantState
    from berthjax.thrusters import ThrusterState

    prep = prepare(open_water_transit(duration=600.0))
    x0 = PlantState(prep.x0.eta, jnp.asarray([-0.02, 0.001, 0.0], prep.x0.nu.dtype),
                    ThrusterState(jnp.radians(jnp.asarray([170.0, 172.0], prep.x0.nu.dtype)), jnp.zeros(3, prep.x0.nu.dtype)))
    r = run_mission(dataclasses.replace(prep, x0=x0))
    tr = r["trajectory"]
    u = np.asarray(tr.x.nu[:, 0])
    k = int(round(120.0 / float(np.asarray(tr.t)[1] - np.asarray(tr.t)[0])))
    assert u[:k].max() > 1.0, f"not under way 120 s after the start: u ≤ {u[:k].max():.3f} m/s"  # the old law: −0.02 m/s throughout
    assert u.min() > -0.05
