"""berthjax.trig: the vectorised float32 sin, cos and atan2 against float64 numpy, their exact
derivatives, and their edge cases."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from berthjax import trig


def _angles():
    return np.concatenate([np.linspace(-10.0, 10.0, 20001), np.linspace(-1e4, 1e4, 20001),
                           np.pi / 2 * np.arange(-64, 65), [0.0, -0.0, np.pi, -np.pi]]).astype(np.float32)


def test_sin_and_cos_are_within_an_ulp_of_float64():
    x = _angles()
    s, c = trig.sincos(jnp.asarray(x))
    assert s.dtype == jnp.float32 and c.dtype == jnp.float32
    xd = x.astype(np.float64)
    assert np.max(np.abs(np.asarray(s, np.float64) - np.sin(xd))) < 1.2e-7
    assert np.max(np.abs(np.asarray(c, np.float64) - np.cos(xd))) < 1.2e-7
    np.testing.assert_array_equal(np.asarray(trig.sin(jnp.asarray(x))), np.asarray(s))
    np.testing.assert_array_equal(np.asarray(trig.cos(jnp.asarray(x))), np.asarray(c))


def test_atan2_matches_float64_in_every_octant_and_at_the_origin():
    rng = np.random.default_rng(0)
    n = 100_000
    y = (rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)).astype(np.float32)
    x = (rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)).astype(np.float32)
    a = np.asarray(trig.atan2(jnp.asarray(y), jnp.asarray(x)), np.float64)
    assert np.max(np.abs(a - np.arctan2(y.astype(np.float64), x.astype(np.float64)))) < 2.6e-7
    axes = jnp.asarray([0.0, 1.0, 0.0, -1.0, 1.0, -1.0, 1.0, -1.0], jnp.float32), jnp.asarray([1.0, 0.0, -1.0, 0.0, 1.0, 1.0, -1.0, -1.0], jnp.float32)
    np.testing.assert_allclose(np.asarray(trig.atan2(*axes)), np.arctan2(np.asarray(axes[0]), np.asarray(axes[1])), atol=2e-7)
    assert float(trig.atan2(jnp.float32(0.0), jnp.float32(0.0))) == 0.0


@settings(max_examples=50, deadline=None)
@given(st.floats(-50.0, 50.0, allow_nan=False, width=32))
def test_derivatives_are_the_exact_ones(x):
    x = jnp.float32(x)
    assert float(jax.grad(trig.sin)(x)) == pytest.approx(np.cos(float(x)), abs=2e-7)
    assert float(jax.grad(trig.cos)(x)) == pytest.approx(-np.sin(float(x)), abs=2e-7)
    gy, gx = jax.grad(trig.atan2, argnums=(0, 1))(x, jnp.float32(1.5))
    r2 = float(x) ** 2 + 2.25
    assert float(gy) == pytest.approx(1.5 / r2, rel=1e-5) and float(gx) == pytest.approx(-float(x) / r2, rel=1e-5, abs=1e-9)
    assert float(jax.grad(trig.atan)(x)) == pytest.approx(1.0 / (1.0 + float(x) ** 2), rel=1e-5)


def test_other_dtypes_and_numpy_take_the_library_functions():
    assert isinstance(trig.sin(np.float64(0.3)), np.floating) and trig.sin(0.3) == np.sin(0.3)
    assert trig.atan2(1.0, -2.0) == np.arctan2(1.0, -2.0)
    with jax.enable_x64(True):
        x = jnp.asarray(0.3, jnp.float64)
        assert trig.sin(x).dtype == jnp.float64 and float(trig.sin(x)) == float(np.sin(0.3))
        assert float(trig.atan2(x, jnp.asarray(-2.0, jnp.float64))) == float(np.arctan2(0.3, -2.0))


def test_the_same_bits_at_every_batch_size():
    """What makes a mission bit-identical alone and in a batch: compiled at any shape, the same
    input gives the same output (vectorised loop body or scalar remainder alike)."""
    x = jnp.asarray(_angles()[:1000])
    y = x[::-1] * 0.37
    full_s, full_a = np.asarray(jax.jit(trig.sin)(x)), np.asarray(jax.jit(trig.atan2)(y, x))
    for n in (1, 3, 7, 8, 9, 257):
        np.testing.assert_array_equal(np.asarray(jax.jit(jax.vmap(trig.sin))(x[:n])), full_s[:n])
        np.testing.assert_array_equal(np.asarray(jax.jit(jax.vmap(trig.atan2))(y[:n], x[:n])), full_a[:n])
    np.testing.assert_array_equal(np.asarray([float(jax.jit(trig.cos)(v)) for v in x[:5]]), np.asarray(jax.jit(trig.cos)(x))[:5])


def test_the_polynomials_are_the_cpu_program_only():
    """XLA:CPU gets the polynomials (no sine, cosine or atan2 op, no branch left after compiling);
    a program lowered for a GPU calls the library functions, which GPUs vectorise (issue 24:
    the CPU-specific choice is taken by the backend)."""
    import re

    from jax import export

    from berthjax import trig

    f = jax.jit(lambda x: trig.sin(x) * trig.cos(x) + trig.atan2(x, x + 1.0))
    arg = jax.ShapeDtypeStruct((4,), jnp.float32)
    cpu = export.export(f, platforms=("cpu",))(arg).mlir_module()
    gpu = export.export(f, platforms=("cuda",))(arg).mlir_module()
    assert not re.search(r"stablehlo\.(sine|cosine|atan2)", cpu)
    assert "stablehlo.sine" in gpu and "stablehlo.cosine" in gpu and "stablehlo.atan2" in gpu
    compiled = f.lower(jnp.ones(4, jnp.float32)).compile().as_text()
    assert "conditional" not in compiled and not re.search(r" (sine|cosine|atan2)\(", compiled)
