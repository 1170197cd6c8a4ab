"""Land signed-distance field and hull-to-land clearance."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from berthjax.land import hull_land_clearance, hull_perimeter_body, land_field, sample_sdf

RES = 5.0


def _quay_map():
    """Water south of a straight east-west quay at north = 500 m (100 × 100 cells of 5 m)."""
    free = np.ones((100, 100), bool)
    free[:20, :] = False  # rows 0..19 = north 400..500 m... row 0 is the north edge: north 500 m = top
    return land_field(free, RES, (0.0, 0.0))


def test_sdf_sign_and_distance_to_a_straight_quay():
    f = _quay_map()
    # the land boundary is at north = (100 - 20) * 5 = 400 m
    for north, expect in ((300.0, 100.0), (390.0, 10.0), (420.0, -20.0)):
        d = float(sample_sdf(f, jnp.float32(north), jnp.float32(250.0)))
        assert abs(d - expect) <= 0.5 * RES + 1e-3, (north, d)


def test_hull_clearance_parallel_and_heeled_to_the_quay():
    f = _quay_map()
    L, B = 294.0, 37.9
    per = jnp.asarray(hull_perimeter_body(L, B))
    # parallel to the quay (heading east), side 20 m off
    eta = jnp.array([400.0 - B / 2 - 20.0, 250.0, math.pi / 2])
    assert abs(float(hull_land_clearance(f, eta, per)) - 20.0) < 0.5 * RES
    # 5° of heading: the bow corner comes (L/2)·sin 5° + (B/2)(cos 5° − 1) ≈ 12.7 m closer
    eta5 = eta.at[2].set(math.pi / 2 - math.radians(5.0))
    expect = 20.0 - (L / 2 * math.sin(math.radians(5.0)) + B / 2 * (math.cos(math.radians(5.0)) - 1.0))
    assert abs(float(hull_land_clearance(f, eta5, per)) - expect) < 0.5 * RES + 0.5


def test_clearance_gradient_is_finite_on_the_quay():
    f = _quay_map()
    per = jnp.asarray(hull_perimeter_body(294.0, 37.9))
    g = jax.grad(lambda e: hull_land_clearance(f, e, per))(jnp.array([400.0 - 37.9 / 2, 250.0, math.pi / 2]))
    assert np.all(np.isfinite(np.asarray(g)))
    assert float(g[0]) < 0.0  # moving north brings the hull closer to the quay


def test_perimeter_spacing():
    p = hull_perimeter_body(294.0, 37.9, spacing=10.0)
    assert np.all(np.abs(p[:, 0]) <= 147.0 + 1e-4) and np.all(np.abs(p[:, 1]) <= 18.95 + 1e-4)
    # every corner present
    for cx in (-147.0, 147.0):
        for cy in (-18.95, 18.95):
            assert np.min(np.hypot(p[:, 0] - cx, p[:, 1] - cy)) < 1e-3


def test_ray_to_land_finds_the_quay_and_misses_open_water():
    from berthjax.land import ray_to_land

    f = _quay_map()
    north = jnp.array([1.0, 0.0])
    east = jnp.array([0.0, 1.0])
    t = float(ray_to_land(f, jnp.array([100.0, 250.0]), north, jnp.float32(1000.0)))
    assert abs(t - 300.0) <= RES  # the quay is at north = 400 m
    t_wide = float(ray_to_land(f, jnp.array([100.0, 250.0]), north, jnp.float32(1000.0), radius=20.0))
    assert abs(t_wide - 280.0) <= RES
    assert float(ray_to_land(f, jnp.array([100.0, 250.0]), east, jnp.float32(150.0))) == 150.0  # along the quay: no hit
