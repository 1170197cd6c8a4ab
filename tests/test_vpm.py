"""VPM core laws (thesis eqs. 6.4–6.28) on constructed cases."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax.vpm import (Circles, Polygons, VPMParams, circle_geometry, cluster, local_space, obstacle_accel, rotor_accel,
                          vpm_accel, waypoint_accel, yaw_rate_command)

P = VPMParams.thesis()


def circles(*specs):
    c = np.array([[n, e] for n, e, _ in specs], np.float32)
    r = np.array([rad for _, _, rad in specs], np.float32)
    return Circles(jnp.asarray(c), jnp.asarray(r), jnp.ones(len(specs), bool))


def test_potential_gradients_hand_computed():
    d, n = jnp.array([400.0]), jnp.array([[-1.0, 0.0]])
    a = obstacle_accel(1000.0, d, n)
    np.testing.assert_allclose(np.asarray(a)[0], [-1000.0 / 400.0**2 * math.exp(2.5), 0.0], rtol=1e-5)
    x, w = jnp.array([0.0, 0.0]), jnp.array([30.0, 40.0])  # 50 m away: linear region (d_w0 = 100)
    np.testing.assert_allclose(np.asarray(waypoint_accel(0.3, 100.0, x, w)), [0.3 * 0.5 * 0.6, 0.3 * 0.5 * 0.8], rtol=1e-5)
    w = jnp.array([3000.0, 4000.0])  # saturated
    np.testing.assert_allclose(np.asarray(waypoint_accel(0.3, 100.0, x, w)), [0.18, 0.24], rtol=1e-5)


def test_obstacle_accel_is_finite_at_the_boundary():
    a = obstacle_accel(1000.0, jnp.array([0.0, -5.0]), jnp.array([[1.0, 0.0], [0.0, 1.0]]))
    assert np.all(np.isfinite(np.asarray(a)))
    g = jax.grad(lambda x: jnp.sum(vpm_accel(P, x, 0.0, circles((500.0, 0.0, 100.0)), jnp.array([3000.0, 0.0]))[0]))(
        jnp.array([400.0, 0.0]))  # exactly on the boundary
    assert np.all(np.isfinite(np.asarray(g)))


@pytest.mark.parametrize("w_east, expect_sign", [(50.0, +1.0), (-50.0, -1.0)])
def test_rotor_goes_the_short_way_round(w_east, expect_sign):
    """Ship south of an obstacle heading north; waypoint beyond it, slightly east (west):
    the rotor pushes east (west)."""
    obs = circles((1000.0, 0.0, 100.0))
    x, w = jnp.array([500.0, 0.0]), jnp.array([3000.0, w_east])
    d, n, _ = circle_geometry(x, obs)
    a = np.asarray(rotor_accel(2000.0, d, n, obs.centres, w))[0]
    assert np.sign(a[1]) == expect_sign and abs(a[0]) < 1e-6 * abs(a[1])


def test_rotor_is_off_once_the_obstacle_is_passed():
    obs = circles((1000.0, 0.0, 100.0))
    x, w = jnp.array([1300.0, 10.0]), jnp.array([3000.0, 0.0])  # north of it, waypoint further north
    d, n, _ = circle_geometry(x, obs)
    assert np.all(np.asarray(rotor_accel(2000.0, d, n, obs.centres, w)) == 0.0)


def test_local_space_range_fov_and_shadow():
    obs = circles((800.0, 0.0, 100.0),    # ahead, visible
                  (1400.0, 0.0, 50.0),    # behind the first, completely shadowed
                  (2000.0, 0.0, 100.0),   # out of range
                  (0.0, 600.0, 100.0),    # abeam: outside ±45°
                  (700.0, 500.0, 80.0))   # ahead-right at ~35°: visible
    vis = np.asarray(local_space(P, jnp.array([0.0, 0.0]), 0.0, obs))
    assert vis.tolist() == [True, False, False, False, True]
    # turn the ship east: the abeam obstacle comes into view, the first leaves it
    vis = np.asarray(local_space(P, jnp.array([0.0, 0.0]), math.pi / 2, obs))
    assert vis[3] and not vis[0]


def test_clustering_merges_narrow_gaps_only():
    obs = circles((1000.0, -60.0, 50.0), (1000.0, 60.0, 50.0), (1000.0, 2000.0, 50.0))  # gap 20 m; far one apart
    merged = cluster(P, obs)
    m = np.asarray(merged.mask)
    assert m.tolist() == [True, False, True]
    assert float(merged.radii[0]) >= 110.0 - 1e-3  # encloses both
    np.testing.assert_allclose(np.asarray(merged.centres[0]), [1000.0, 0.0], atol=1e-3)
    assert float(merged.radii[2]) == 50.0


def test_yaw_rate_command_limits():
    a = jnp.array([0.0, 0.3])  # hard to starboard
    r = yaw_rate_command(P, a, 0.0, 4.0, 0.0, 0.1)
    assert float(r) == pytest.approx(float(P.alpha_max) * 0.1)  # rate-limited from 0
    r = yaw_rate_command(P, a, 0.0, 4.0, float(P.omega_max), 0.1)
    assert float(r) == pytest.approx(float(P.omega_max))  # saturated at ω_max
    assert float(yaw_rate_command(P, jnp.array([0.0, -0.3]), 0.0, 4.0, 0.0, 0.1)) < 0


def test_hull_clearance_uses_the_outline():
    from berthjax.geometry import hull_circle_clearance

    eta = jnp.array([0.0, 0.0, 0.0])  # heading north, hull 294 × 37.9
    c = jnp.array([[0.0, 100.0], [200.0, 0.0], [0.0, 10.0]])
    r = jnp.array([50.0, 10.0, 5.0])
    np.testing.assert_allclose(np.asarray(hull_circle_clearance(eta, 294.0, 37.9, c, r)),
                               [100.0 - 18.95 - 50.0, 200.0 - 147.0 - 10.0, -(18.95 - 10.0) - 5.0], atol=1e-3)
    # turned 90°: the beam side now faces north
    eta = jnp.array([0.0, 0.0, math.pi / 2])
    assert float(hull_circle_clearance(eta, 294.0, 37.9, c, r)[1]) == pytest.approx(200.0 - 18.95 - 10.0, abs=1e-3)


@pytest.mark.parametrize("ideal", [True, False])
def test_vpm_single_avoids_the_obstacle(ideal):
    from berthjax.scenarios import run_scenario

    res = run_scenario("vpm-single", ideal)
    assert res["collided"] is False and res["min_clearance_m"] > 20.0
    assert res["status"] == "arrived" and res["vpm_active_s"] > 0
    assert res["cross_track_max_m"] < 1000.0


@pytest.mark.parametrize("name", ["vpm-cluster", "vpm-narrow", "vpm-planned"])
def test_vpm_scenarios_with_ta_end_without_collision(name):
    from berthjax.scenarios import run_scenario

    res = run_scenario(name, ideal=False)
    assert res["status"] == "arrived" and res["collided"] is False and res["min_clearance_m"] > 20.0


@pytest.mark.slow
def test_cluster_without_clustering_collides_like_the_thesis():
    """Fig. 8.13: the rotor fields of close obstacles steer the ship between them."""
    from berthjax.scenarios import _vpm_cluster

    assert _vpm_cluster(ideal=True, clustering=False)["collided"] is True
    assert _vpm_cluster(ideal=True, clustering=True)["collided"] is False


def test_polygon_geometry():
    from berthjax.vpm import Polygons, polygon_geometry

    sq = Polygons.from_lists([[[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]],
                              [[500.0, 0.0], [600.0, 0.0], [550.0, 80.0]]], n_max=3, v_max=5)
    d, n, c, rho, half = polygon_geometry(jnp.array([50.0, 130.0]), sq)
    assert float(d[0]) == pytest.approx(30.0, abs=1e-4)
    np.testing.assert_allclose(np.asarray(n[0]), [0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(np.asarray(c[0]), [50.0, 50.0], atol=1e-4)
    d, n, *_ = polygon_geometry(jnp.array([50.0, 90.0]), sq)  # inside, 10 m from the east side
    assert float(d[0]) == pytest.approx(-10.0, abs=1e-4)
    np.testing.assert_allclose(np.asarray(n[0]), [0.0, 1.0], atol=1e-6)  # inside: pushes out through the nearest side
    assert not bool(sq.mask[2])


def test_vpm_with_a_polygon_repels_and_sees_it():
    from berthjax.vpm import Polygons

    poly = Polygons.from_lists([[[900.0, -100.0], [900.0, 100.0], [1100.0, 100.0], [1100.0, -100.0]]])
    none = circles((1e6, 1e6, 1.0))
    a, vis = vpm_accel(P, jnp.array([500.0, 20.0]), 0.0, none, jnp.array([3000.0, 0.0]), polygons=poly)
    assert np.asarray(vis).tolist() == [False, True]
    a0, _ = vpm_accel(P, jnp.array([500.0, 20.0]), 0.0, none, jnp.array([3000.0, 0.0]))
    assert float(a[0]) < float(a0[0])  # pushed back from the polygon


def test_hull_polygon_clearance():
    from berthjax.geometry import hull_polygon_clearance
    from berthjax.vpm import Polygons

    sq = Polygons.from_lists([[[200.0, -50.0], [200.0, 50.0], [300.0, 50.0], [300.0, -50.0]]])
    eta = jnp.array([0.0, 0.0, 0.0])  # bow at north = 147 m
    assert float(hull_polygon_clearance(eta, 294.0, 37.9, sq)[0]) == pytest.approx(53.0, abs=1e-3)
    eta = jnp.array([100.0, 0.0, 0.0])  # bow 47 m into the square
    assert float(hull_polygon_clearance(eta, 294.0, 37.9, sq)[0]) < -40.0


def test_course_relevance_keeps_only_obstacles_near_the_course_line():
    from berthjax.vpm import course_relevance

    p = VPMParams.thesis(pass_margin=50.0)
    x = jnp.array([0.0, 0.0])
    # circles (R 100) 1 km ahead at lateral offsets 0, 150, 180 m (boundary 50, 80 m off the line) and one behind
    obs = Circles(jnp.array([[1000.0, 0.0], [1000.0, 150.0], [1000.0, 180.0], [-500.0, 0.0]]), jnp.full(4, 100.0), jnp.ones(4, bool))
    m = np.asarray(course_relevance(p, x, 0.0, 19.0, obs))
    assert list(m) == [True, True, False, False]  # 50 < 69 ≤ 80; the one behind: 400 m from the segment's start
    # beyond the sensor range the segment ends: a circle on the line 2 km ahead is 400 m from its end
    far = Circles(jnp.array([[2000.0, 0.0]]), jnp.array([100.0]), jnp.array([True]))
    assert not bool(course_relevance(p, x, 0.0, 19.0, far)[0])
    # turning the course towards the offset circle makes it relevant
    assert bool(course_relevance(p, x, np.arctan2(180.0, 1000.0), 19.0, obs)[2])
    # Table 8.2's values: everything counts
    assert np.all(np.asarray(course_relevance(VPMParams.thesis(), x, 0.0, 19.0, obs)))
    # polygons: a square crossed by the line, one beside it (80 m off), and the ship inside one
    sq = lambda n, e, h: [[n - h, e - h], [n - h, e + h], [n + h, e + h], [n + h, e - h]]  # noqa: E731
    polys = Polygons.from_lists([sq(800.0, 0.0, 50.0), sq(800.0, 130.0, 50.0), sq(0.0, 0.0, 10.0)])
    pm = np.asarray(course_relevance(p, x, 0.0, 19.0, polys))
    assert list(pm) == [True, False, True]
    pm2 = np.asarray(course_relevance(p.replace(pass_margin=jnp.float32(70.0)), x, 0.0, 19.0, polys))
    assert list(pm2) == [True, True, True]
