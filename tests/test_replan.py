"""Unforeseen-obstacle fields (drawn, burnt in, judged passable) and the re-planning mission that
passes them or stops."""

import math

import numpy as np
import pytest

from berthjax import mission as M
from berthjax.maps import HarbourMap, Pose
from berthjax.obstacle_fields import ObstacleField, burn_in, draw_field, passable
from berthjax.planner import PlannerOptions
from berthjax.runner import batch_world, expand, prepare
from berthjax.scenario_file import MissionSpec
from berthjax.vpm import Circles

RES = 10.0


def channel(length=3600.0, west=200.0, east=800.0, width=1000.0) -> HarbourMap:
    """A straight north-going channel between east = west and east = east (m), land either side."""
    H, W = int(length / RES), int(width / RES)
    free = np.zeros((H, W), bool)
    cols = (np.arange(W) + 0.5) * RES
    free[:, (cols > west) & (cols < east)] = True
    return HarbourMap(free, RES, (0.0, 0.0), Pose(300.0, 500.0, 0.0, 3.0), Pose(3000.0, 780.0, 0.0, 0.0), name="channel")


def test_burn_in_marks_the_obstacle_cells_and_passable_asks_the_planner():
    hm = channel()
    f = ObstacleField(circles=((1500.0, 500.0, 100.0),), polygons=(((2200.0, 300.0), (2200.0, 400.0), (2300.0, 350.0)),))
    b = burn_in(hm, f)
    assert not b.is_free(1500.0, 500.0) and not b.is_free(1500.0, 590.0) and b.is_free(1500.0, 610.0)
    assert not b.is_free(2230.0, 350.0) and b.is_free(2190.0, 350.0)
    assert hm.is_free(1500.0, 500.0)  # the map itself is untouched
    assert not burn_in(hm, f, inflate=20.0).is_free(1500.0, 615.0)
    goal = (3000.0, 680.0)
    opts = PlannerOptions.for_map(hm)
    assert passable(hm, f, hm.start, goal, opts)  # 200 m of water each side of the circle
    wall = ObstacleField(circles=((1500.0, 500.0, 290.0),))  # leaves 10 m each side: less than the ship needs
    assert not passable(hm, wall, hm.start, goal, opts)


def test_random_fields_replay_from_their_seed_and_keep_clear_of_land_and_the_ends():
    hm = channel()
    route = np.column_stack([np.linspace(300.0, 3000.0, 200), np.full(200, 500.0)])
    draw = lambda seed: [draw_field(np.random.default_rng(seed), hm, route, route[0], route[-1], polygon_fraction=0.5)  # noqa: E731
                         for _ in range(1)][0]
    assert draw(3) == draw(3) and draw(3) != draw(4)
    rng = np.random.default_rng(0)
    for _ in range(30):
        f = draw_field(rng, hm, route, route[0], route[-1], polygon_fraction=0.5)
        assert 1 <= len(f) <= 3
        for (n, e, r) in f.circles:
            assert 20.0 <= r <= 80.0 and 200.0 + r + 60.0 - RES <= e <= 800.0 - r - 60.0 + RES
            assert min(math.hypot(n - route[0, 0], e - route[0, 1]), math.hypot(n - route[-1, 0], e - route[-1, 1])) >= 400.0 + r
        for poly in f.polygons:
            v = np.asarray(poly)
            assert 3 <= len(v) <= 6
            cross = [(b - a)[0] * (c - b)[1] - (b - a)[1] * (c - b)[0] for a, b, c in zip(v, np.roll(v, -1, 0), np.roll(v, -2, 0))]
            assert all(x > 0 for x in cross) or all(x < 0 for x in cross)  # convex


@pytest.mark.slow
def test_the_mission_replans_round_a_sensed_obstacle_and_stops_before_a_blocked_channel():
    """In a 600 m channel: a 100 m obstacle on the route is passed on a re-planned route (the
    unforeseen obstacle never touched, clearance ≥ 20 m), and a 290 m one that leaves less than
    the ship's beam each side stops the ship — braked, held by DP, ``stopped`` with the obstacle
    named — well clear of it."""
    from berthjax.replan import run_batch

    hm = channel()
    spec = MissionSpec(name="channel", duration=2600.0, circles=[(1800.0, 500.0, 100.0)])
    prep = prepare(spec, harbour=hm)
    c = prep.world.circles
    w_pass = prep.world
    w_block = prep.world.replace(circles=Circles(c.centres, c.radii.at[0].set(290.0), c.mask))
    wb = batch_world([w_pass, w_block])
    opts = PlannerOptions.for_map(hm, ship_beam=float(prep.ship.vessel.B))
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    n = int(round(spec.duration / spec.dt))
    (x, m, _), _, log = run_batch(prep.ship, wb, prep.gains, prep.params, expand(prep.x0, 2), expand(prep.m0, 2), n, 0.1, hm, goal,
                                     opts, record=False)  # unrecorded: the look-ahead's program, compiled once
    status = [M.outcome(s) for s in np.asarray(m.status)]
    assert status == ["berthed", "stopped"], (status, log.reasons)
    assert log.replans[0] >= 1 and log.reasons == ["", "passage blocked by obstacle 1"]
    # the hull's clearance to every obstacle, tracked every step of both missions (mission.collision)
    assert float(np.asarray(m.min_clearance)[0]) >= 0.0 and float(np.asarray(m.min_clearance)[1]) >= 0.0
    # the stopped ship holds where it stopped, short of the obstacle
    assert float(np.asarray(x.eta)[1, 0]) < 1800.0 - 290.0 - 0.5 * 294.0 - 20.0
    assert abs(float(np.asarray(x.nu)[1, 0])) < 0.1


@pytest.mark.parametrize("reason, final", [(M.STOP_BLOCKED, M.STOPPED), (M.STOP_PAUSE, M.RUNNING)])
def test_a_stop_asked_for_brakes_holds_and_ends_stopped_unless_it_is_a_pause(reason, final):
    """MissionState.stop set from outside the scan: the ship brakes with its heading held, DP holds
    it where it came to rest, and the mission ends ``stopped`` after berth_dwell — or, for the
    re-planner's stop-and-go pause, holds on (still running) until the host resumes it.  Through
    the program `run_mission` compiles (a batch of one, 100 s segments)."""
    import jax.numpy as jnp


    from test_mission import open_water_transit

    prep = prepare(open_water_transit(duration=600.0))
    world1 = batch_world([prep.world])
    x, m = expand(prep.x0), M.init_batch(prep.ship, world1, prep.gains, expand(prep.x0), 6000, M.TRANSIT)
    m = m.replace(stop=jnp.ones((1,), bool), stop_reason=jnp.full((1,), reason, jnp.int32))
    rep = None
    for _ in range(6):
        (x, m, rep), _ = M.simulate_batch(prep.ship, world1, prep.gains, prep.params, x, m, rep, n_steps=1000, dt=jnp.float32(0.1))
    assert int(m.status[0]) == final and bool(m.dp_on[0])
    assert float(np.hypot(*np.asarray(x.nu)[0, :2])) < 0.05
    hold = np.asarray(m.hold)[0]
    eta = np.asarray(x.eta)[0]
    assert np.hypot(*(eta[:2] - hold[:2])) < 5.0 and 50.0 < hold[0] < 600.0  # it stopped within a few hundred metres
    assert abs(eta[2]) < np.radians(2.0)  # heading held while braking
    if reason != M.STOP_PAUSE:
        return
    # a paused ship turns on the spot when the host moves its DP heading set-point (ReplanOptions.turn_on_spot_deg):
    # the check of that turn ("turn") and the turn itself, 90° to starboard about the hold point
    from berthjax import lookahead
    from berthjax.replan import ReplanOptions

    K = int(world1.circles.mask.shape[-1])
    axes = (None, M.WORLD_AXES, None, None)
    sc = lookahead.rollout(prep.ship, world1, prep.gains, prep.params, x, m, rep, [0], {0: (None, -1)}, "turn", np.zeros((1, K), bool),
                           np.zeros((1, 0), bool), False, ReplanOptions(horizon_s=500.0), 1000, 0.1, False, axes, M.BLOCK, None,
                           new_path=False, hold_at={0: (hold[0], hold[1], float(hold[2]) + np.pi / 2)})
    assert np.isfinite(sc[0]) and sc[0] > 100.0  # open water: the swept hull keeps well clear of everything
    m = m.replace(hold=m.hold.at[0, 2].add(np.pi / 2), k_stop=m.k_stop + 5000)
    for _ in range(5):
        (x, m, rep), _ = M.simulate_batch(prep.ship, world1, prep.gains, prep.params, x, m, rep, n_steps=1000, dt=jnp.float32(0.1))
    eta = np.asarray(x.eta)[0]
    assert int(m.status[0]) == M.RUNNING and bool(m.dp_on[0])
    assert abs(eta[2] - (hold[2] + np.pi / 2)) < np.radians(5.0)  # turned …
    assert np.hypot(*(eta[:2] - hold[:2])) < 20.0  # … on the spot
    # a step off (ReplanOptions.step_off_m): the position set-point moved 60 m abeam, the heading
    # kept; checked ahead the same way, and flown: the ship sways there and holds
    from berthjax.mission.types import STOP_HOLD_RADIUS

    h = np.asarray(m.hold)[0]
    to = h + 60.0 * np.array([np.cos(h[2] + np.pi / 2), np.sin(h[2] + np.pi / 2), 0.0])
    sc = lookahead.rollout(prep.ship, world1, prep.gains, prep.params, x, m, rep, [0], {0: (None, -1)}, "turn", np.zeros((1, K), bool),
                           np.zeros((1, 0), bool), False, ReplanOptions(horizon_s=500.0), 1000, 0.1, False, axes, M.BLOCK, None,
                           new_path=False, hold_at={0: to})
    assert np.isfinite(sc[0]) and sc[0] > 100.0
    m = m.replace(hold=jnp.asarray(to[None], m.hold.dtype), k_stop=m.k_stop + 6000)
    for _ in range(6):
        (x, m, rep), _ = M.simulate_batch(prep.ship, world1, prep.gains, prep.params, x, m, rep, n_steps=1000, dt=jnp.float32(0.1))
    eta, nu = np.asarray(x.eta)[0], np.asarray(x.nu)[0]
    assert int(m.status[0]) == M.RUNNING and bool(m.dp_on[0])
    assert np.hypot(*(eta[:2] - to[:2])) < STOP_HOLD_RADIUS and np.hypot(*nu[:2]) < 0.1  # there, and at rest (replan's end test)
    assert abs(eta[2] - to[2]) < np.radians(2.0)  # heading kept while it swayed


def test_route_course_looks_past_the_first_bend():
    from berthjax.replan import route_course

    pts = np.array([[0.0, 0.0], [10.0, 10.0], [100.0, 10.0], [200.0, 10.0], [300.0, 10.0]])  # [north, east]
    assert route_course(pts, 150.0) == pytest.approx(np.arctan2(10.0, 200.0))
    assert route_course(pts, 1e6) == pytest.approx(np.arctan2(10.0, 300.0))  # shorter than that: the last point
    assert route_course(np.array([[0.0, 0.0], [0.0, -500.0]]), 100.0) == pytest.approx(-np.pi / 2)  # due west



def test_a_paused_ship_takes_the_widest_land_margin_that_leaves_a_route():
    # a passage 160 m wide between an obstacle on the west bank and the east bank: the planner's
    # margin + 60 m leaves no route through it, + 40 m does (seed 1's port field 29, between a pier
    # and an obstacle, in miniature)
    from berthjax.replan import ReplanOptions
    from berthjax.stop_and_go import route_off_land

    hm = channel()
    opts = PlannerOptions.for_map(hm)
    start, goal = np.array([300.0, 500.0, 0.0]), (3000.0, 680.0)
    narrow = ObstacleField(circles=((1500.0, 200.0, 600.0 - 160.0),))
    route, extra = route_off_land(hm, opts, narrow, start, goal, ReplanOptions())
    assert extra == 40.0
    abreast = route[np.abs(route[:, 0] - 1500.0) < 30.0]
    assert len(abreast) and np.all(800.0 - abreast[:, 1] >= opts.safety_margin + 40.0 - RES)  # that far off the east bank
    assert route_off_land(hm, opts, narrow, start, goal, ReplanOptions(resume_land_margin_m=60.0)) is None
    wide = ObstacleField(circles=((1500.0, 200.0, 600.0 - 200.0),))
    assert route_off_land(hm, opts, wide, start, goal, ReplanOptions())[1] == 60.0  # the widest first

def test_a_ship_held_too_close_steps_off_straight_away_from_the_nearest_thing():
    from berthjax.stop_and_go import away_from_nearest

    L, north = 294.0, np.array([0.0, 0.0, 0.0])  # at the origin, heading north
    inf = np.inf
    # a circle abeam to port (west): sway to starboard (east)
    u = away_from_nearest(north, L, 500.0, (1.0, 0.0), [40.0, inf], [(0.0, -150.0), (0.0, 0.0)])
    assert u == pytest.approx([0.0, 1.0])
    # one ahead of the bow: back astern (from the bow, the hull's point nearest to it)
    u = away_from_nearest(north, L, 500.0, (1.0, 0.0), [30.0], [(300.0, 10.0)])
    assert u[0] < -0.99 and np.hypot(*u) == pytest.approx(1.0)
    # abaft the stern on the starboard quarter, heading west (ψ = −90°: the stern lies to the east): away to the south-west
    u = away_from_nearest(np.array([0.0, 0.0, -np.pi / 2]), L, 500.0, (1.0, 0.0), [15.0], [(100.0, 250.0)])
    assert u[0] < 0 and u[1] < 0
    # land nearest: its outward normal; a polygon nearest: away from its centre
    assert away_from_nearest(north, L, 10.0, (0.6, 0.8), [40.0], [(0.0, -150.0)]) == pytest.approx([0.6, 0.8])
    u = away_from_nearest(north, L, 500.0, (1.0, 0.0), [inf], [(0.0, 0.0)], d_p=[12.0], p_cen=[(-400.0, 0.0)])
    assert u == pytest.approx([1.0, 0.0])  # a polygon astern of the stern: ahead

def test_a_stop_in_a_current_is_handed_to_dp_by_its_speed_through_the_water():
    """A ship at rest in the water of a 0.35 m/s beam current drifts with it over ground: asked to
    stop, it is handed to DP at once (below STOP_HOLD_SPEED = 0.3 m/s through the water,
    ν_r = ν − ν_c) and held where it was — judged over ground it was still "too fast" to hold
    (the mirrored-Kiel stop that drifted onto its obstacle, experiments/replay_failures.py)."""
    import jax.numpy as jnp

    from berthjax.environment import Environment, current_body
    from test_mission import open_water_transit

    prep = prepare(open_water_transit(duration=600.0))
    env = Environment.from_degrees(current_speed=0.35, current_towards_deg=90.0)
    world1 = batch_world([prep.world.replace(env=env)])
    u_c, v_c = current_body(env, prep.x0.eta[2])
    x0 = prep.x0.replace(nu=jnp.stack([u_c, v_c, 0.0]).astype(prep.x0.nu.dtype))  # drifting with the water
    x, m = expand(x0), M.init_batch(prep.ship, world1, prep.gains, expand(x0), 6000, M.TRANSIT)
    m = m.replace(stop=jnp.ones((1,), bool), stop_reason=jnp.full((1,), M.STOP_PAUSE, jnp.int32))
    (x, m, rep), _ = M.simulate_batch(prep.ship, world1, prep.gains, prep.params, x, m, None, n_steps=10, dt=jnp.float32(0.1))
    assert bool(m.dp_on[0])  # within the first second
    hold = np.asarray(m.hold)[0]
    assert np.hypot(*(hold[:2] - np.asarray(x0.eta[:2]))) < 1.0
    for _ in range(3):
        (x, m, rep), _ = M.simulate_batch(prep.ship, world1, prep.gains, prep.params, x, m, rep, n_steps=1000, dt=jnp.float32(0.1))
    eta = np.asarray(x.eta)[0]
    assert np.hypot(*(eta[:2] - hold[:2])) < 15.0  # held against the current, not drifting on with it (105 m in 300 s)


@pytest.mark.slow
def test_a_stop_in_a_crosswind_and_current_holds_its_sway_while_it_brakes():
    """A ship path following north at 4 m/s in a 0.3 m/s beam current and a 10 m/s beam wind (both
    setting east; it crabs at ~0.8 m/s of sway) is asked to stop: it brakes with its heading held
    and its sway speed over ground damped (M.STOP_SWAY_RATE), comes to rest, is handed to DP and
    held.  Measured with the redistributing allocation the harbour studies fly: set 30 m east from
    where the stop began; left free in sway (the law before) 68 m — the ship that came to rest 1.1 m
    off its obstacle on seed 1's mirrored port in the wind."""
    import jax.numpy as jnp

    from berthjax.environment import Environment
    from test_mission import open_water_transit

    prep = prepare(open_water_transit(duration=600.0, start={"north": 0.0, "east": 0.0, "heading_deg": 0.0, "speed": 4.0}))
    ship = prep.ship.replace(allocation="redistribute")
    env = Environment.from_degrees(current_speed=0.3, current_towards_deg=90.0, wind_speed=10.0, wind_from_deg=270.0)
    world1 = batch_world([prep.world.replace(env=env)])
    x, m = expand(prep.x0), M.init_batch(ship, world1, prep.gains, expand(prep.x0), 6000, M.TRANSIT)
    (x, m, rep), _ = M.simulate_batch(ship, world1, prep.gains, prep.params, x, m, None, n_steps=600, dt=jnp.float32(0.1))
    eta0 = np.asarray(x.eta)[0]
    assert float(np.asarray(x.nu)[0, 0]) > 3.0 and float(np.asarray(x.nu)[0, 1]) > 0.5  # at speed, crabbing east
    m = m.replace(stop=jnp.ones((1,), bool), stop_reason=jnp.full((1,), M.STOP_PAUSE, jnp.int32))
    for _ in range(3):
        (x, m, rep), _ = M.simulate_batch(ship, world1, prep.gains, prep.params, x, m, rep, n_steps=1000, dt=jnp.float32(0.1))
    eta = np.asarray(x.eta)[0]
    assert bool(m.dp_on[0]) and int(m.status[0]) == M.RUNNING  # held, a pause: still running
    assert float(np.hypot(*np.asarray(x.nu)[0, :2])) < 0.1
    assert eta[1] - eta0[1] < 45.0, f"set {eta[1] - eta0[1]:.1f} m sideways while stopping"
    assert abs(eta[2] - eta0[2]) < np.radians(3.0)  # heading held


def test_replan_options_refuse_a_period_that_is_not_a_positive_number_of_seconds():
    from berthjax.replan import ReplanOptions

    for bad in (float("nan"), 0.0, -30.0, float("inf")):
        with pytest.raises(ValueError, match="recheck_every_s"):
            ReplanOptions(recheck_every_s=bad)
    assert ReplanOptions(lift_every_s=30.0).lift_every_s == 30.0
    for bad in (float("nan"), -1.0, float("inf"), (), (60.0, float("nan")), (40.0, -1.0), "60", (True,)):
        with pytest.raises(ValueError, match="resume_land_margin_m"):
            ReplanOptions(resume_land_margin_m=bad)
    # a number is one margin; a tuple (or list) the margins tried in turn, widest first by default
    assert ReplanOptions(resume_land_margin_m=0.0).resume_land_margin_m == (0.0,)
    assert ReplanOptions(resume_land_margin_m=[60, 30]).resume_land_margin_m == (60.0, 30.0)
    assert ReplanOptions().resume_land_margin_m == (60.0, 40.0, 20.0)
    for bad in (float("nan"), 0.0, -60.0, float("inf"), True, "60"):
        with pytest.raises(ValueError, match="step_off_m"):
            ReplanOptions(step_off_m=bad)
    assert ReplanOptions().step_off_m == 60.0 and ReplanOptions(step_off_m=None).step_off_m is None
    for bad in (float("nan"), 0.0, -10.0, 200.0, "30"):
        with pytest.raises(ValueError, match="turn_on_spot_deg"):
            ReplanOptions(turn_on_spot_deg=bad)
    with pytest.raises(ValueError, match="turn_tolerance_deg"):
        ReplanOptions(turn_tolerance_deg=0.0)
    assert ReplanOptions().turn_on_spot_deg is None and ReplanOptions(turn_on_spot_deg=30).turn_on_spot_deg == 30


@pytest.mark.slow
def test_the_check_flies_only_the_missions_it_checks_and_predicts_contact_on_a_route_through_an_obstacle():
    """The re-planner's predictive check (:func:`berthjax.lookahead.rollout`, the receding-horizon
    re-check's "keep" and the stop's "stop"): mission 0 heads at 2 m/s for an obstacle of 250 m radius
    33 m off its bow, mission 1 has open water ahead.  Kept on its route, mission 0 is predicted to touch
    (margin < 0) and mission 1 not; braked, mission 0 keeps farther off it.  Checked alone, a
    mission's margin is bit-identical to that of the whole batch flown (:func:`check_rows`)."""
    import jax
    import jax.numpy as jnp

    from berthjax import lookahead
    from berthjax.replan import ReplanOptions
    from test_mission import open_water_transit

    preps = [prepare(open_water_transit(duration=600.0, circles=[c])) for c in [(430.0, 0.0, 250.0), (1000.0, 2000.0, 50.0)]]
    prep = preps[0]
    world = batch_world([p.world for p in preps])
    world = world.replace(path=jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (2,) + a.shape), prep.world.path))
    axes = (None, M.WORLD_AXES.replace(path=0), None, None)
    x = expand(prep.x0, 2)
    m = M.init_batch(prep.ship, world, prep.gains, x, 6000, M.TRANSIT, axes=axes[:3])
    known = np.ones((2, 1), bool)
    opts = ReplanOptions(horizon_s=200.0)

    def check(ids, mode, whole=False):
        if whole:  # the whole batch flown, as before checks flew only what they check
            orig, lookahead.check_rows = lookahead.check_rows, lambda *a: None
        try:
            return lookahead.rollout(prep.ship, world, prep.gains, prep.params, x, m, None, ids, {i: (None, -1) for i in ids}, mode,
                                     known, np.zeros((2, 0), bool), False, opts, 1000, 0.1, False, axes, 1, None, new_path=False)
        finally:
            if whole:
                lookahead.check_rows = orig

    assert lookahead.check_rows([1], 2, 1, None).tolist() == [1] and lookahead.check_rows([0, 1], 2, 1, None) is None
    assert lookahead.check_rows([5], 40, 8, None).tolist() == [5] * 8
    assert lookahead.check_rows(list(range(9)), 40, 8, None).tolist() == list(range(9)) + [0] * 7  # two blocks of 8
    assert len(lookahead.check_rows(list(range(17)), 40, 8, None)) == 32  # three blocks, rounded up to four
    assert lookahead.check_rows(list(range(33)), 40, 8, None) is None  # eight blocks: more than the batch's five
    keep = check([0, 1], "keep")
    assert keep[0] < 0.0 < keep[1], keep
    alone = check([0], "keep")
    assert alone[0] == keep[0]  # bit-identical: the batch of two flew both, this one flew mission 0 only
    stop = check([0], "stop")
    assert stop[0] > keep[0], (stop, keep)
    assert check([1], "stop", whole=True)[1] == check([1], "stop")[1]
