"""The gradient MPC (berthjax.gradient_mpc): its cost's gradient against finite differences, no NaN
at the edge cases, the solver against the sampling version on one cost, and the mission flying it
(berthjax.mission.mpc)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax import gradient_mpc as G
from berthjax.geometry import Circles, Polygons
from berthjax.land import open_water
from berthjax.path import make_path, straight_path

SPEEDS = jnp.asarray([0.5, 1.0, 2.0, 3.0, 4.0, 5.0])
RADII = jnp.asarray([150.0, 180.0, 300.0, 800.0, 1515.0, 2200.0])


def problem(p0=(0.0, 0.0), chi0=0.0, U0=4.0, U_d=4.0, circles=((1000.0, 0.0, 60.0),), polygons=None, targets=None):
    path = make_path(straight_path((0.0, 0.0), 0.0, 4000.0))
    c = np.asarray(circles, np.float32).reshape(-1, 3)
    tg_pos, tg_vel = (np.zeros((0, 2), np.float32),) * 2 if targets is None else (np.asarray(targets[0], np.float32),
                                                                                   np.asarray(targets[1], np.float32))
    return G.Problem(p0=jnp.asarray(p0, jnp.float32), chi0=jnp.float32(chi0), U0=jnp.float32(U0), U_d=jnp.float32(U_d), path=path,
                     idx=jnp.int32(0), land=open_water(), circles=Circles(jnp.asarray(c[:, :2]), jnp.asarray(c[:, 2]), jnp.ones(len(c), bool)),
                     polygons=polygons, tg_pos=jnp.asarray(tg_pos), tg_vel=jnp.asarray(tg_vel), tg_mask=jnp.ones(len(tg_pos), bool),
                     turn_speeds=SPEEDS, turn_rates=SPEEDS / RADII, L=jnp.float32(294.0), B=jnp.float32(37.9), last_offset=jnp.float32(0.0))


def test_the_cost_gradient_matches_central_differences_in_random_directions():
    p = G.GMPCParams.default()
    pr = problem(circles=((900.0, 60.0, 60.0),))
    rng = np.random.default_rng(0)
    th = jnp.asarray(G.nominal_theta(p, math.radians(10.0), 0.8) + 0.2 * rng.standard_normal((p.n_knots, 2)), jnp.float32)
    f = jax.jit(lambda t: G.cost(p, pr, t))
    g = jax.grad(lambda t: G.cost(p, pr, t))(th)
    for _ in range(3):
        v = jnp.asarray(rng.standard_normal(th.shape), jnp.float32)
        v = v / jnp.linalg.norm(v)
        h = 1e-2
        fd = (float(f(th + h * v)) - float(f(th - h * v))) / (2 * h)
        ad = float(jnp.sum(g * v))
        assert abs(fd - ad) <= 0.05 * abs(fd) + 1e-2, (fd, ad)


@pytest.mark.parametrize("case", ["at rest", "no set-point", "course at pi", "at the obstacle", "inside the obstacle", "target on top"])
def test_no_nan_in_cost_or_gradient_at_the_edge_cases(case):
    p = G.GMPCParams.default()
    kw = {"at rest": dict(U0=0.0), "no set-point": dict(U0=0.0, U_d=0.0), "course at pi": dict(chi0=math.pi),
          "at the obstacle": dict(circles=((0.0, 60.0 + 18.95, 60.0),)), "inside the obstacle": dict(circles=((0.0, 0.0, 60.0),)),
          "target on top": dict(targets=([[0.0, 0.0]], [[0.0, 0.0]]))}[case]
    pr = problem(**kw)
    th = G.nominal_theta(p)
    J, g = jax.value_and_grad(lambda t: G.cost(p, pr, t))(th)
    assert np.isfinite(float(J)) and bool(jnp.all(jnp.isfinite(g)))
    th2, J2, _ = jax.jit(G.plan)(p, pr, th)
    assert np.isfinite(float(J2)) and bool(jnp.all(jnp.isfinite(th2)))


def test_the_plan_passes_an_obstacle_dead_ahead_at_less_cost_than_the_sampling_grid():
    """A 60 m circle 1 km dead ahead at 4 m/s: the nominal schedule runs into it; the gradient
    MPC's schedule keeps the predicted hull clearance above 20 m, and its J is below the best of the
    SB-MPC-style grid of constant schedules on the same cost (it refines that grid's best)."""
    p = G.GMPCParams.default()
    pr = problem()
    assert float(G.cost_parts(p, pr, G.nominal_theta(p))["min_clearance"]) < 0.0
    th, J, Js = jax.jit(G.plan)(p, pr, G.nominal_theta(p))
    _, J_s, _ = jax.jit(G.sample_plan)(p, pr)
    parts = G.cost_parts(p, pr, th)
    assert float(parts["min_clearance"]) > 20.0
    assert float(J) < float(J_s)
    assert Js.shape == (6,) and float(J) <= float(Js[-1])  # never worse than the grid's best it holds
    # without the grid's start it still passes it, from the warm start and the fixed ones alone
    q = p.replace(grid_start=False, iterations=100)
    th_q, _, _ = jax.jit(G.plan)(q, pr, G.nominal_theta(q))
    assert float(G.cost_parts(q, pr, th_q)["min_clearance"]) > 20.0


def test_the_plan_vmaps_over_problems_as_it_solves_each_alone():
    p = G.GMPCParams.default().replace(iterations=10)
    prs = [problem(circles=((1000.0, e, 60.0),)) for e in (-80.0, 0.0, 90.0)]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *prs)
    warm = jnp.broadcast_to(G.nominal_theta(p), (3, p.n_knots, 2))
    th_b, J_b, _ = jax.jit(jax.vmap(lambda pr, w: G.plan(p, pr, w)))(batch, warm)
    for i, pr in enumerate(prs):
        th, J, _ = jax.jit(G.plan)(p, pr, warm[i])
        np.testing.assert_allclose(np.asarray(J_b[i]), np.asarray(J), rtol=1e-4)


def test_a_polygon_and_traffic_enter_the_cost():
    p = G.GMPCParams.default()
    sq = np.array([[[950.0, -50.0], [950.0, 50.0], [1050.0, 50.0], [1050.0, -50.0]]], np.float32)
    polys = Polygons(jnp.asarray(sq), jnp.ones((1, 4), bool), jnp.ones(1, bool))
    far = ((5000.0, 5000.0, 10.0),)
    th = G.nominal_theta(p)
    assert float(G.cost_parts(p, problem(circles=far, polygons=polys), th)["obstacles"]) > 100.0
    assert float(G.cost_parts(p, problem(circles=far), th)["obstacles"]) < 1e-6
    head_on = ([[1500.0, 0.0]], [[-4.0, 0.0]])
    assert float(G.cost_parts(p, problem(circles=far, targets=head_on), th)["traffic"]) > 10.0


@pytest.mark.slow
@pytest.mark.xdist_group("gmpc-channel")  # one worker: the channel's MPC and segment programs compiled once
def test_the_mission_flies_round_an_obstacle_in_the_channel_with_the_gradient_mpc():
    """The re-planning test's 600 m channel and its 100 m obstacle on the route, a scenario with
    ``avoidance = "gmpc"`` flown by :func:`berthjax.runner.run_mission` (no re-planning): berthed, the
    unforeseen obstacle passed ≥ 20 m clear, the MPC in command for part of the way, never NaN."""
    from berthjax import mission as M
    from berthjax.geometry import hull_circle_clearance
    from berthjax.mission.mpc import MPCOptions, run_batch
    from berthjax.runner import batch_world, expand, prepare, run_mission
    from berthjax.scenario_file import MissionSpec
    from test_replan import channel

    hm = channel()
    spec = MissionSpec(name="channel", duration=2600.0, circles=[(1800.0, 500.0, 100.0)], avoidance="gmpc")
    prep = prepare(spec, harbour=hm)
    assert prep.gains.avoidance == "gmpc" and prep.m0.mpc is not None
    out = run_mission(prep)
    assert out["status"] == "berthed" and out["replans"] == 0
    assert 0 < out["mpc_engaged_decisions"] < out["mpc_decisions"]
    eta = np.asarray(out["trajectory"].x.eta)
    assert np.all(np.isfinite(eta))
    d = jax.vmap(lambda e: hull_circle_clearance(e, 294.0, 37.9, jnp.asarray([[1800.0, 500.0]]), jnp.asarray([100.0]))[0])(jnp.asarray(eta))
    assert float(jnp.min(d)) >= 20.0
    # the harbour tuner's land clearance in transit (field_missions.land_clearance) against the
    # channel's walls at east = 200 m and 800 m: the hull rectangle's nearest corner, in transit
    from berthjax.field_missions import land_clearance

    tr = out["trajectory"]
    rec = jax.tree_util.tree_map(lambda a: np.asarray(a)[None], tr)
    got = land_clearance(prep, [rec])
    assert got.shape == (1,) and np.isfinite(got[0])
    transit = (np.asarray(tr.phase) == M.TRANSIT)[::10]
    e = eta[::10][transit]
    cx, cy = np.meshgrid([-147.0, 147.0], [-18.95, 18.95])
    east = e[:, 1, None] + cx.reshape(-1) * np.sin(e[:, 2, None]) + cy.reshape(-1) * np.cos(e[:, 2, None])
    want = float(np.min(np.minimum(east - 200.0, 800.0 - east)))
    assert abs(got[0] - want) <= 10.0, (got, want)  # the map's 10 m cells
    never = rec.replace(phase=np.full_like(np.asarray(rec.phase), M.BERTH))
    assert land_clearance(prep, [never])[0] == np.inf
    wb = batch_world([prep.world])
    plain = prep.gains.replace(avoidance="harbour")
    with pytest.raises(ValueError, match="avoidance must be 'gmpc'"):
        run_batch(prep.ship, wb, plain, prep.params, expand(prep.x0, 1), expand(prep.m0, 1), 10, 0.1)
    with pytest.raises(ValueError, match="method"):
        MPCOptions(method="newton")
    assert M.outcome(M.BERTHED) == "berthed"


def test_the_re_planner_refuses_gains_that_fly_the_gradient_mpc():
    from berthjax.mission import MissionGains
    from berthjax.replan import run_batch
    from berthjax.simulate import Ship

    gains = MissionGains.default(Ship.default()).replace(avoidance="gmpc")
    with pytest.raises(ValueError, match="mission.mpc.run_batch"):
        run_batch(None, None, gains, None, None, None, 0, 0.1, None, None, None)


@pytest.mark.parametrize("change, match", [(dict(lr=float("nan")), "lr"), (dict(d_safe=-1.0), "d_safe"), (dict(iterations=0), "iterations"),
                                           (dict(T_u=0.0), "T_u")])
def test_mpc_options_refuse_nonsense_parameters_in_one_line(change, match):
    from berthjax.mission.mpc import MPCOptions

    p = G.GMPCParams.default()
    bad = p.replace(**{k: (v if isinstance(v, int) else jnp.float32(v)) for k, v in change.items()})
    with pytest.raises(ValueError, match=match) as e:
        MPCOptions(params=bad)
    assert "\n" not in str(e.value)
    assert MPCOptions(params=p).params is p


@pytest.mark.slow
def test_a_pause_handed_to_the_re_planner_goes_on_along_a_route_round_what_was_sensed():
    """``MPCOptions.replan_after_s``: the shipped port in calm water with the harbour validation's
    seed-5 field 23 (an obstacle of 75 m radius 130 m off the route just after the start) and the
    tuned cost (``gmpc_tuned``): the MPC brakes and pauses within 150 s; 60 s into the pause A* plans
    round the sensed obstacles from the hold, and the mission goes on along that route — under way
    at 330 s, the path its own, the hull clear of every obstacle, never NaN.  Without ``replan``
    the option is refused in one line, and a negative period too."""
    from berthjax import mission as M
    from berthjax.field_missions import WEATHER, field_world, obstacle_clearance
    from berthjax.mission.mpc import MPCOptions, run_batch
    from berthjax.obstacle_fields import ObstacleField
    from berthjax.runner import batch_world, expand, prepare
    from berthjax.scenario_file import load_gains, load_scenario, shipped_scenarios

    spec = load_scenario(shipped_scenarios()["demo"])
    spec.circles, spec.avoidance = [], "gmpc"
    prep = prepare(spec)
    fld = ObstacleField(circles=((1672.763, 1444.915, 20.955), (2422.817, 2095.722, 28.807), (831.765, 1140.079, 74.848)))
    worlds = [field_world(prep.world, fld, WEATHER["calm"])]
    wb = batch_world(worlds)
    gains = load_gains("gmpc_tuned", prep.gains).replace(avoidance="gmpc")
    x0 = expand(prep.x0, 1)
    n = 3300
    m0 = M.init_batch(prep.ship, wb, gains, x0, n, int(prep.m0.phase), block=spec.block)
    from berthjax.replan import ReplanOptions

    opts = MPCOptions(replan_after_s=60.0, route_check=ReplanOptions(horizon_s=240.0))  # a shorter look ahead than 420 s: test time
    with pytest.raises(ValueError, match="replan=") as e:
        run_batch(prep.ship, wb, gains, prep.params, x0, m0, n, float(spec.dt), opts)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="replan_after_s"):
        MPCOptions(replan_after_s=-1.0)
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    planner = spec.planner.options(prep.harbour, float(prep.ship.vessel.B))
    (x, m, _), recs, log = run_batch(prep.ship, wb, gains, prep.params, x0, m0, n, float(spec.dt), opts, record=True,
                                     block=spec.block, replan=(prep.harbour, goal, planner))
    assert log.stops[0] == 1 and log.replans[0] == 1 and log.resumes[0] >= 1 and log.reasons[0] == ""
    m, x = jax.device_get((m, x))
    assert int(m.status[0]) == M.RUNNING and not bool(m.stop[0]) and not bool(m.dp_on[0])
    assert float(np.hypot(x.nu[0, 0], x.nu[0, 1])) > 0.5  # under way again
    eta = np.concatenate([np.asarray(r.x.eta)[:, 0] for r in recs])
    assert np.all(np.isfinite(eta))
    assert float(obstacle_clearance(prep, worlds, recs)[0]) > 20.0


@pytest.mark.slow
@pytest.mark.xdist_group("gmpc-channel")  # one worker: the channel's MPC and segment programs compiled once
def test_an_obstacle_a_route_was_planned_round_engages_the_mpc_only_as_the_last_resort():
    """``berthjax.mission.mpc.decide``: in the re-planning test's channel, an obstacle 500 m dead ahead
    engages the MPC; marked as one the route was planned round (``MissionState.planned_c``, set by
    the MPC's re-plans) it does not; one 30 m off the hull (inside ``vpm_planned_clearance``, 40 m)
    engages it either way."""
    from berthjax import mission as M
    from berthjax.mission.mpc import decide
    from berthjax.runner import batch_world, expand, prepare
    from berthjax.scenario_file import MissionSpec
    from test_replan import channel

    hm = channel()

    def engaged(circle, planned: bool) -> bool:
        prep = prepare(MissionSpec(name="channel", duration=600.0, circles=[circle], avoidance="gmpc"), harbour=hm)
        wb = batch_world([prep.world])
        x0 = expand(prep.x0, 1)
        m0 = M.init_batch(prep.ship, wb, prep.gains, x0, 6000, int(prep.m0.phase))
        m0 = m0.replace(planned_c=jnp.full_like(m0.planned_c, planned))
        p = G.with_overrides(G.GMPCParams.default(294.0, float(prep.gains.los.delta)), prep.gains.gmpc)
        warm = jnp.broadcast_to(G.nominal_theta(p), (1, p.n_knots, 2))
        known_c = jnp.ones(m0.planned_c.shape, bool)
        known_p = jnp.zeros(m0.planned_p.shape, bool)
        cmd, *_ = decide(prep.ship, wb, prep.params, p, x0, m0, warm, known_c, known_p, jnp.float32(0.0))
        assert np.all(np.isfinite(np.asarray(cmd.offset))) and np.all(np.isfinite(np.asarray(cmd.factor)))
        return bool(np.asarray(cmd.active)[0])

    ahead = (800.0, 500.0, 100.0)  # the start is at (300, 500), heading north
    assert engaged(ahead, planned=False)
    assert not engaged(ahead, planned=True)
    close = (400.0, 500.0 + 18.95 + 30.0 + 60.0, 60.0)  # 30 m off the starboard side
    assert engaged(close, planned=True)


@pytest.mark.slow
@pytest.mark.xdist_group("gmpc-channel")  # one worker: the channel's MPC and segment programs compiled once
def test_with_plan_first_the_mpc_hands_an_obstacle_it_engages_for_to_a_checked_route():
    """``MPCOptions.plan_first`` (and ``check_handback``) in the channel with a 100 m obstacle on the
    route 900 m ahead: the MPC engages for it once; A* plans round it from there, the route flies clear in
    the check and becomes the mission's path; the MPC then stands down (the obstacle was planned
    round) and the ship passes ≥ 20 m clear on the new route, never NaN."""
    from berthjax import mission as M
    from berthjax.geometry import hull_circle_clearance
    from berthjax.mission.mpc import MPCOptions, run_batch
    from berthjax.runner import batch_world, expand, prepare
    from berthjax.scenario_file import MissionSpec
    from test_replan import channel

    hm = channel()
    spec = MissionSpec(name="channel", duration=2600.0, circles=[(1200.0, 500.0, 100.0)], avoidance="gmpc")
    prep = prepare(spec, harbour=hm)
    wb = batch_world([prep.world])
    x0 = expand(prep.x0, 1)
    n = 6000
    m0 = M.init_batch(prep.ship, wb, prep.gains, x0, n, int(prep.m0.phase))
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    planner = spec.planner.options(hm, float(prep.ship.vessel.B))
    from berthjax.replan import ReplanOptions

    opts = MPCOptions(plan_first=True, check_handback=True, route_check=ReplanOptions(horizon_s=240.0))
    with pytest.raises(ValueError, match="route_check"):
        MPCOptions(route_check={"horizon_s": 240.0})
    with pytest.raises(ValueError, match="plan_first") as e:
        run_batch(prep.ship, wb, prep.gains, prep.params, x0, m0, n, float(spec.dt), opts)
    assert "\n" not in str(e.value)
    (x, m, _), recs, log = run_batch(prep.ship, wb, prep.gains, prep.params, x0, m0, n, float(spec.dt), opts, record=True,
                                     replan=(hm, goal, planner))
    assert log.planned_first[0] == 1 and log.stops[0] == 0 and log.handbacks[0] == 0
    assert 1 <= log.engaged[0] <= 2  # the decision that engaged it (and at most the next, before the route is flown)
    m = jax.device_get(m)
    assert bool(np.asarray(m.planned_c)[0, 0]) and int(m.status[0]) == M.RUNNING
    eta = np.concatenate([np.asarray(r.x.eta)[:, 0] for r in recs])
    assert np.all(np.isfinite(eta)) and eta[-1, 0] > 1200.0, eta[-1]  # abeam of it by 600 s (the route was flown slowed)
    d = jax.vmap(lambda e: hull_circle_clearance(e, 294.0, 37.9, jnp.asarray([[1200.0, 500.0]]), jnp.asarray([100.0]))[0])(jnp.asarray(eta))
    assert float(jnp.min(d)) >= 20.0


@pytest.mark.slow
@pytest.mark.xdist_group("gmpc-channel")  # one worker: the channel's MPC and segment programs compiled once
def test_a_hand_back_predicted_to_touch_is_replaced_by_a_checked_route():
    """``MPCOptions.check_handback`` (:meth:`berthjax.mission.mpc_routes.Routes.hand_over`) in the
    channel: a hand-back whose way back — the LOS on the present path — runs into a sensed 100 m
    obstacle 500 m dead ahead is predicted to touch, and A*'s route round it, checked at speed,
    becomes the path (it keeps the obstacle's clearance); with the obstacle 130 m off the path
    instead, the way back flies clear and the path stays.  Either way the hand-back is counted as
    checked, and a ship given a route restarts its projection on it."""
    from berthjax import mission as M
    from berthjax.mission.mpc import MPCLog, MPCOptions
    from berthjax.mission.mpc_routes import Pauses, Routes, Stops
    from berthjax.mission.types import MPCCommand
    from berthjax.replan import ReplanOptions
    from berthjax.runner import batch_world, expand, prepare
    from berthjax.scenario_file import MissionSpec
    from test_replan import channel

    hm = channel()
    opts = MPCOptions(check_handback=True, route_check=ReplanOptions(horizon_s=240.0))

    def hand_back(circle):
        spec = MissionSpec(name="channel", duration=600.0, circles=[circle], avoidance="gmpc")
        prep = prepare(spec, harbour=hm)
        wb = batch_world([prep.world])
        x0 = expand(prep.x0, 1)
        m0 = M.init_batch(prep.ship, wb, prep.gains, x0, 6000, int(prep.m0.phase))
        goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
        planner = spec.planner.options(hm, float(prep.ship.vessel.B))
        routes = Routes(prep.ship, prep.gains, prep.params, (hm, goal, planner), opts, wb, 1, 300, float(spec.dt), False, None, None)
        world = routes.world(wb)
        mh = jax.device_get(m0)
        st = Stops.of(mh)
        log = MPCLog(*(np.zeros(1, int),) * 4, [""])
        cmd = MPCCommand(np.zeros(1, np.float32), np.ones(1, np.float32), np.zeros(1, bool))
        known = np.ones((1, 1), bool)
        eta = np.asarray(jax.device_get(x0.eta))
        m, rerouted, kinds, checks = routes.hand_over(x0, m0, None, world, cmd, st, Pauses(log), [], [0], [], known,
                                                      np.zeros((1, 0), bool), eta, 0)
        assert checks == 1 and kinds["replans"] == [] and len(kinds["planned_first"]) == 0
        return routes, m, rerouted, kinds, cmd, known, wb

    routes, m, rerouted, kinds, cmd, known, _ = hand_back((800.0, 500.0, 100.0))  # the start is at (300, 500), heading north
    assert rerouted == [0] and kinds["handbacks"].tolist() == [0]
    pts = np.asarray(routes.paths[0].points)[: int(routes.paths[0].n_valid)]
    assert np.all(np.isfinite(pts))
    assert float(np.min(np.hypot(pts[:, 0] - 800.0, pts[:, 1] - 500.0))) > 100.0 + 18.95  # round it, not through it
    assert np.isinf(float(np.asarray(m.u_cap)[0])) or 0 in routes.slowed  # at speed, or slowed and remembered
    warm = jnp.zeros((1, 4, 2))
    m2, warm2, cmd2 = routes.mark(m.replace(idx=jnp.full_like(m.idx, 7)), warm, cmd, rerouted, known, np.zeros((1, 0), bool),
                                  jnp.ones((4, 2)))
    assert int(np.asarray(m2.idx)[0]) == 0 and bool(np.asarray(m2.planned_c)[0, 0]) and float(warm2[0, 0, 0]) == 1.0
    assert not bool(np.asarray(cmd2.active)[0])

    routes, m, rerouted, kinds, _, _, wb = hand_back((800.0, 500.0 + 130.0 + 50.0, 50.0))  # 130 m off the path: the way back is clear
    assert rerouted == [] and len(kinds["handbacks"]) == 0 and routes.paths[0] is wb.path and not routes.slowed
