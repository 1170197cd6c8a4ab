"""sin, cos and atan2 for float32 that XLA:CPU vectorises.

On XLA:CPU (jaxlib 0.10.2) ``jnp.sin``, ``jnp.cos`` and ``jnp.arctan2`` are evaluated one
element at a time — 7 ns (sin, cos) and 24 ns (atan2) per element on these 2-core machines,
against 0.3–1 ns for ``exp``, ``tanh``, ``sqrt`` or a division — and a fused loop that contains
one of them is not vectorised as a whole.  The mission step evaluates ~45 of them per vessel and
step (heading rotations, RK4 stages, azimuth angles, wind angles, gusts), so they set its speed.

The functions here are written with the operations XLA does vectorise:

- sin, cos: Cody–Waite reduction of x by π/2 in three parts (Cody & Waite 1980, *Software Manual
  for the Elementary Functions*, ch. 8), then the minimax polynomials of Moshier's Cephes
  ``sinf``/``cosf`` on [−π/4, π/4] (Moshier 1989, *Methods and Programs for Mathematical
  Functions*), and the quadrant's sign and swap.  Error ≤ 1.2 × 10⁻⁷ for |x| ≤ 10⁴ rad
  (tests/test_trig.py), i.e. within an ulp of ``jnp.sin``.
- atan2: the ratio min(|x|, |y|)/max(|x|, |y|) ∈ [0, 1], reduced once more about tan(π/8) with
  atan a = π/4 + atan((a − 1)/(a + 1)), Cephes ``atanf``'s polynomial, then the octant.  Error
  ≤ 2.4 × 10⁻⁷ rad; atan2(0, 0) = 0 like ``jnp.arctan2``.

The polynomials are what the program computes on XLA:CPU only: on other backends (GPU, TPU), which
vectorise the library functions, ``jax.lax.platform_dependent`` lowers the same call to
``jnp.sin``/``jnp.cos``/``jnp.arctan2`` (the choice is made per platform when the program is
lowered; a CPU program holds no branch).

Derivatives are the exact ones (``jax.custom_jvp``): d sin = cos dx, d cos = −sin dx,
d atan2(y, x) = (x dy − y dx)/(x² + y²) — not the polynomial's.  Other dtypes (float64 with
``jax_enable_x64``) use ``jax.numpy``'s functions, numpy arrays numpy's.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["sin", "cos", "tan", "sincos", "atan2", "arctan2", "atan"]

_TWO_OVER_PI = np.float32(2.0 / math.pi)
# π/2 = _P1 + _P2 + _P3, _P1 and _P2 with few significant bits so that j·_P1 and j·_P2 are exact
_P1 = np.float32(1.5703125)
_P2 = np.float32(4.837512969970703125e-4)
_P3 = np.float32(7.54978995489188216e-8)
_S1, _S2, _S3 = np.float32(-1.6666654611e-1), np.float32(8.3321608736e-3), np.float32(-1.9515295891e-4)
_C1, _C2, _C3 = np.float32(4.166664568298827e-2), np.float32(-1.388731625493765e-3), np.float32(2.443315711809948e-5)
_A1, _A2, _A3, _A4 = (np.float32(-3.33329491539e-1), np.float32(1.99777106478e-1), np.float32(-1.38776856032e-1),
                      np.float32(8.05374449538e-2))
_TAN_PI_8 = np.float32(0.41421356237309503)
_PI_4, _PI_2, _PI = np.float32(math.pi / 4), np.float32(math.pi / 2), np.float32(math.pi)


def _sincos_poly(x):
    j = jnp.round(x * _TWO_OVER_PI)
    y = ((x - j * _P1) - j * _P2) - j * _P3
    z = y * y
    s = ((_S3 * z + _S2) * z + _S1) * z * y + y
    c = ((_C3 * z + _C2) * z + _C1) * z * z - 0.5 * z + 1.0
    q = j.astype(jnp.int32) & 3
    sin_ = jnp.where(q == 0, s, jnp.where(q == 1, c, jnp.where(q == 2, -s, -c)))
    cos_ = jnp.where(q == 0, c, jnp.where(q == 1, -s, jnp.where(q == 2, -c, s)))
    return sin_, cos_


def _sincos_backend(x):
    """The polynomials where the program runs on XLA:CPU, the library's sin/cos elsewhere (GPU, TPU:
    they vectorise them) — chosen by ``jax.lax.platform_dependent`` when the program is lowered
    for its platform, so a CPU program holds only the polynomials."""
    return jax.lax.platform_dependent(x, cpu=_sincos_poly, default=lambda x: (jnp.sin(x), jnp.cos(x)))


@jax.custom_jvp
def _sincos32(x):
    return _sincos_backend(x)


@_sincos32.defjvp
def _sincos32_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos_backend(x)
    return (s, c), (c * dx, -s * dx)


def _atan2_poly(y, x):
    ax, ay = jnp.abs(x), jnp.abs(y)
    a = jnp.minimum(ax, ay) / jnp.maximum(jnp.maximum(ax, ay), np.float32(1e-30))
    big = a > _TAN_PI_8
    t = jnp.where(big, (a - 1.0) / (a + 1.0), a)
    z = t * t
    p = (((_A4 * z + _A3) * z + _A2) * z + _A1) * z * t + t
    r = jnp.where(big, _PI_4 + p, p)
    r = jnp.where(ay > ax, _PI_2 - r, r)
    r = jnp.where(x < 0, _PI - r, r)
    return jnp.where(y < 0, -r, r)


def _atan2_backend(y, x):
    """The polynomial on XLA:CPU, ``jnp.arctan2`` elsewhere (as :func:`_sincos_backend`)."""
    return jax.lax.platform_dependent(y, x, cpu=_atan2_poly, default=jnp.arctan2)


@jax.custom_jvp
def _atan2_32(y, x):
    return _atan2_backend(y, x)


@_atan2_32.defjvp
def _atan2_32_jvp(primals, tangents):
    (y, x), (dy, dx) = primals, tangents
    return _atan2_backend(y, x), (x * dy - y * dx) / (x * x + y * y)


def _is_jax(*xs) -> bool:
    return any(isinstance(x, jax.Array) for x in xs)


def sincos(x):
    """(sin x, cos x); float32 JAX input through the vectorised polynomials."""
    if not _is_jax(x):
        return np.sin(x), np.cos(x)
    x = jnp.asarray(x)
    if x.dtype != jnp.float32:
        return jnp.sin(x), jnp.cos(x)
    return _sincos32(x)


def sin(x):
    """sin x (x in rad)."""
    return sincos(x)[0]


def cos(x):
    """cos x (x in rad)."""
    return sincos(x)[1]


def atan2(y, x):
    """The angle of (x, y) in [−π, π] (rad), like ``jnp.arctan2``."""
    if not _is_jax(y, x):
        return np.arctan2(y, x)
    y, x = jnp.asarray(y), jnp.asarray(x)
    if jnp.result_type(y, x) != jnp.float32:
        return jnp.arctan2(y, x)
    y, x = jnp.broadcast_arrays(y.astype(jnp.float32), x.astype(jnp.float32))
    return _atan2_32(y, x)


arctan2 = atan2


def atan(x):
    """atan x (rad) = atan2(x, 1)."""
    if not _is_jax(x):
        return np.arctan(x)
    return atan2(x, jnp.ones_like(jnp.asarray(x)))


def tan(x):
    """tan x = sin x / cos x."""
    s, c = sincos(x)
    return s / c
