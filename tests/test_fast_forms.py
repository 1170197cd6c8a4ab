"""The mission step's fast forms give the same answers as the plain ones they replaced
(``berthjax bench``'s profile is why they exist): the O(1) arc-length lookup, the
argmin as two reductions, the flat-gather bilinear SDF sample, the cosine form of the
VPM's local space, and a world without polygon slots."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from berthjax._xp import first_argmin, interp
from berthjax.land import land_field, sample_sdf
from berthjax.path import arc_interp, circle_path, make_path, straight_path
from berthjax.vpm import Circles, VPMParams, _angular_local_space, _circle_local_space, obstacle_geometry


def _paths():
    rng = np.random.default_rng(0)
    uneven = np.cumsum(rng.uniform(2.0, 20.0, (300, 2)), axis=0)  # spacing varying 10:1
    return [make_path(circle_path((0.0, 0.0), 1500.0, turns=0.5), n_max=600),
            make_path(straight_path((0.0, 0.0), 30.0, 2000.0), n_max=260),  # padded
            make_path(uneven, n_max=320)]


@pytest.mark.parametrize("k", [0, 1, 2])
def test_arc_interp_is_the_binary_search_exactly(k):
    path = _paths()[k]
    assert path.s_window > 0  # the table is in use
    rng = np.random.default_rng(k)
    s = np.asarray(path.s)
    s_end = float(s[int(path.n_valid) - 1])
    # random queries, every sample exactly, just above and below it, beyond both ends
    x = np.concatenate([rng.uniform(-100.0, s_end + 100.0, 5000), s, np.nextafter(s, np.inf, dtype=np.float32),
                        np.nextafter(s, -np.inf, dtype=np.float32), [0.0, s_end, -1e-30, 1e9]]).astype(np.float32)
    tables = [path.kappa, path.points[:, 0], path.points[:, 1]]
    fast = jax.jit(lambda q: arc_interp(path, q, tables))(x)
    ref = jax.jit(lambda q: interp(q, path.s, tables))(x)
    for a, b in zip(fast, ref):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_arc_interp_falls_back_on_a_very_uneven_path():
    pts = np.array([[0.01 * i, 0.0] for i in range(30)] + [[100.0 * i, 0.0] for i in range(1, 11)])  # 30 samples in 0.3 m
    path = make_path(pts)
    assert path.s_window == 0 and path.s_base is None
    x = jnp.linspace(-5.0, 1100.0, 997)
    np.testing.assert_array_equal(np.asarray(arc_interp(path, x, [path.points[:, 0]])[0]),
                                  np.asarray(interp(x, path.s, [path.points[:, 0]])[0]))


def test_first_argmin_matches_argmin_with_ties():
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = jnp.asarray(rng.integers(0, 5, 17).astype(np.float32))  # many ties
        assert int(first_argmin(a)) == int(jnp.argmin(a))


def test_flat_gather_sdf_sample_is_the_bilinear_formula():
    rng = np.random.default_rng(4)
    free = rng.uniform(size=(40, 50)) > 0.3
    f = land_field(free, 10.0, origin=(-50.0, 20.0))
    n = jnp.asarray(rng.uniform(-200.0, 600.0, 2000), jnp.float32)
    e = jnp.asarray(rng.uniform(-200.0, 700.0, 2000), jnp.float32)
    got = np.asarray(jax.jit(lambda a, b: sample_sdf(f, a, b))(n, e))
    # the bilinear formula written out in numpy (float32, the same operation order)
    H, W = f.sdf.shape
    res, org, sdf = np.float32(f.resolution), np.asarray(f.origin), np.asarray(f.sdf)
    col = np.clip((np.asarray(e) - org[1]) / res - np.float32(0.5), 0, W - 1)
    row = np.clip(np.float32(H - 0.5) - (np.asarray(n) - org[0]) / res, 0, H - 1)
    r0 = np.clip(np.floor(row), 0, H - 2).astype(int)
    c0 = np.clip(np.floor(col), 0, W - 2).astype(int)
    fr, fc = (row - r0).astype(np.float32), (col - c0).astype(np.float32)
    top = (1 - fc) * sdf[r0, c0] + fc * sdf[r0, c0 + 1]
    bot = (1 - fc) * sdf[r0 + 1, c0] + fc * sdf[r0 + 1, c0 + 1]
    np.testing.assert_allclose(got, (1 - fr) * top + fr * bot, rtol=1e-6, atol=1e-3)
    one = sample_sdf(f, n[7], e[7])  # scalars in, a scalar out, the same value (to float rounding)
    assert one.shape == () and float(one) == pytest.approx(float(got[7]), abs=1e-3)
    grid = sample_sdf(f, n[:12].reshape(3, 4), e[:12].reshape(3, 4))
    np.testing.assert_allclose(np.asarray(grid).ravel(), got[:12], atol=1e-3)


def test_cosine_local_space_is_the_angle_form():
    """Same visible set as bearings + asin half-widths + angle wrapping, on random clusters
    around the ship — except where the angle form wraps round ±π (an interval on the far side
    counted as inside a near obstacle's): those cases are listed and must be such wraps."""
    p = VPMParams.thesis()
    rng = np.random.default_rng(5)
    K = 16
    cos_f = jax.jit(lambda x, psi, c: _circle_local_space(p, x, psi, c))
    ang_f = jax.jit(lambda x, psi, c: _angular_local_space(p, x, psi, c.mask, *(lambda g: (g[0], g[2], g[3], g[4]))(
        obstacle_geometry(x, c))))
    wraps = 0
    for t in range(300):
        cen = rng.uniform(-1500.0, 1500.0, (K, 2)).astype(np.float32)
        rad = rng.uniform(20.0, 300.0, K).astype(np.float32)
        mask = rng.uniform(size=K) < 0.9
        c = Circles(jnp.asarray(cen), jnp.asarray(rad), jnp.asarray(mask))
        x = jnp.asarray(rng.uniform(-300.0, 300.0, 2), jnp.float32)
        psi = jnp.float32(rng.uniform(-math.pi, math.pi))
        a, b = np.asarray(cos_f(x, psi, c)), np.asarray(ang_f(x, psi, c))
        if not np.array_equal(a, b):
            # the only allowed difference: the angle form shadows j behind an i that is round the far side
            d = a & ~b  # visible in the cosine form, hidden by the angle form
            assert not np.any(b & ~a), f"trial {t}: the cosine form hides an obstacle the angle form sees"
            rel = cen - np.asarray(x)
            for j in np.flatnonzero(d):
                bj = math.atan2(rel[j, 1], rel[j, 0])
                far = [abs(math.remainder(math.atan2(rel[i, 1], rel[i, 0]) - bj, 2 * math.pi)) > math.pi / 2
                       for i in range(K) if i != j and mask[i]]
                assert any(far), f"trial {t}: obstacle {j} differs without a wrap-around"
            wraps += 1
    assert wraps < 30  # rare


def test_world_without_polygons_has_no_polygon_slots():
    """A scenario without polygons gets no polygon slots (the mission step then traces no polygon
    geometry); its clearances equal those of the same world with four masked-out slots."""
    from berthjax import mission as M
    from berthjax.runner import prepare
    from berthjax.scenario_file import MissionSpec
    from berthjax.vpm import Polygons

    spec = MissionSpec(name="t", duration=40.0, start_phase="berth", start={"north": 0.0, "east": 0.0, "heading_deg": 0.0},
                       berth={"north": 0.0, "east": 100.0, "heading_deg": 0.0}, circles=[(900.0, 30.0, 120.0)])
    prep = prepare(spec)
    assert prep.world.polygons.mask.shape == (0,) and prep.m0.hull_d_p.shape == (0,)
    padded = prep.world.replace(polygons=Polygons(jnp.zeros((4, 8, 2)), jnp.zeros((4, 8), bool), jnp.zeros(4, bool)))
    f = jax.jit(M.clearance)
    for eta in ([0.0, 0.0, 0.0], [700.0, 30.0, 0.3], [900.0, 200.0, -2.0]):
        eta = jnp.asarray(eta, jnp.float32)
        assert float(f(prep.ship, prep.world, eta)) == float(f(prep.ship, padded, eta))
