"""Array-namespace dispatch and gradient-safe elementary functions.

The physics in :mod:`berthjax.vessel`, :mod:`berthjax.thrusters` and
:mod:`berthjax.allocation` is written once, with operations that numpy and
``jax.numpy`` share.  With JAX arrays (or tracers) it is jittable and
differentiable; with numpy arrays the very same code runs as a plain numpy
model, which is what the numpy baseline in ``experiments/`` measures.

The ``safe_*`` helpers avoid the NaN gradients that plain ``jax.numpy`` gives at
the edge cases a ship meets (zero speed, zero thrust, a ship exactly at an
obstacle): ``sqrt``/``norm`` at zero (infinite derivative), ``atan2(0, 0)`` and
division by zero — by an ε under the root, or by the double-``where`` form (the
singular argument replaced before the function sees it, so neither branch's
gradient is evaluated there).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

TWO_PI = 2.0 * math.pi


class _JaxNumpy:
    """``jax.numpy`` with the vectorised float32 trigonometry of :mod:`berthjax.trig`
    (``sin``, ``cos``, ``arctan2``) in place of its own (scalar on XLA:CPU)."""

    def __init__(self):
        from . import trig

        self.sin, self.cos, self.arctan2 = trig.sin, trig.cos, trig.atan2

    def __getattr__(self, name):
        return getattr(jnp, name)


JNP = _JaxNumpy()


def xp_of(*xs):
    """The array namespace of the arguments: ``jax.numpy`` (with :mod:`berthjax.trig`'s sin, cos
    and arctan2) if any is a JAX array or tracer, else ``numpy``."""
    for x in xs:
        if isinstance(x, jax.Array):
            return JNP
    return np


def safe_norm2(a, b, eps: float = 1e-9):
    """√(a² + b²) with a finite gradient at the origin (returns ≈ eps there)."""
    xp = xp_of(a, b)
    return xp.sqrt(a * a + b * b + eps * eps)


def smooth_abs(x, eps: float = 1e-6):
    """|x| smoothed within ``eps`` of zero: √(x² + eps²) − eps (zero at zero)."""
    xp = xp_of(x)
    return xp.sqrt(x * x + eps * eps) - eps


def safe_atan2(y, x, tiny: float = 1e-12):
    """``atan2`` whose value and gradient stay finite at (0, 0) (returns 0 there)."""
    xp = xp_of(y, x)
    zero = (x * x + y * y) < tiny
    x_safe = xp.where(zero, 1.0, x)
    y_safe = xp.where(zero, 0.0, y)
    return xp.arctan2(y_safe, x_safe)


@jax.custom_jvp
def _recip_jax(x):
    return 1.0 / x


@_recip_jax.defjvp
def _recip_jvp(primals, tangents):
    (x,), (t,) = primals, tangents
    r = 1.0 / x
    return r, -(t * r) * r


def recip(x):
    """1/x with a derivative that stays finite in float32 for large |x|.

    JAX differentiates 1/x as −t·x⁻², and x² overflows float32 above |x| ≈ 1.8·10¹⁹ — the
    determinant of the ship's sway–yaw mass block is ~3·10¹⁹ kg²·m², so ∂ν̇/∂A66 came out as
    exactly 0.  Here the tangent is −(t·r)·r with r = 1/x (same primal value, bit for bit)."""
    xp = xp_of(x)
    return _recip_jax(x) if xp is JNP else 1.0 / x


def wrap_angle(a):
    """Wrap an angle (rad) to [−π, π); the gradient is 1 everywhere."""
    xp = xp_of(a)
    return xp.mod(a + math.pi, TWO_PI) - math.pi


def ordered_sum(a, axis: int = 0):
    """Sum along ``axis`` as a fixed left-to-right chain of additions.

    XLA may reorder a reduction differently for different batch shapes (so a mission
    alone and the same mission inside a ``vmap`` batch would differ in the last bit);
    an unrolled chain of element-wise adds is evaluated the same way at every batch size.
    Meant for the short axes (≤ a few dozen) of obstacle and vertex lists.
    """
    xp = xp_of(a)
    a = xp.moveaxis(a, axis, 0)
    out = a[0]
    for k in range(1, a.shape[0]):
        out = out + a[k]
    return out


def interp(x, xp, fps, method: str = "scan_unrolled", index=None):
    """Piecewise-linear interpolation like ``jnp.interp`` of one or several tables ``fps`` (a
    sequence of arrays shaped like ``xp``) at ``x``, with one search for all of them; constant
    beyond the ends.  ``xp`` must be non-decreasing (repeated values — a padded path — are fine).

    ``method`` is :func:`jax.numpy.searchsorted`'s: the default unrolled binary search keeps the
    mission step free of inner while-loops, whose per-iteration cost dominated small batches on
    XLA:CPU; "compare_all" suits tables of a dozen entries.  ``index``: the search's result
    clip(searchsorted(xp, x, side="right"), 1, n − 1), when the caller has it already
    (:func:`berthjax.path.arc_interp`)."""
    import jax.numpy as jnp

    n = xp.shape[0]
    i = jnp.clip(jnp.searchsorted(xp, x, side="right", method=method), 1, n - 1) if index is None else index
    x0, x1 = xp[i - 1], xp[i]
    dx = x1 - x0
    pos = dx > 0
    t = jnp.where(pos, (x - x0) / jnp.where(pos, dx, 1.0), 0.0)
    lo, hi = x <= xp[0], x >= xp[n - 1]
    out = []
    for fp in fps:
        f0 = fp[i - 1]
        f = f0 + t * (fp[i] - f0)
        out.append(jnp.where(lo, fp[0], jnp.where(hi, fp[n - 1], f)))
    return out


def first_argmin(a):
    """``jnp.argmin`` of a 1-D array (the first index of the minimum) as two plain reductions
    (min of the values, then min of the indices where the value equals it): XLA:CPU runs jnp.argmin's
    variadic (value, index) reduction several times slower.  Same index for finite input."""
    import jax.numpy as jnp

    n = a.shape[0]
    k = jnp.min(jnp.where(a == jnp.min(a), jnp.arange(n, dtype=jnp.int32), n))
    return jnp.minimum(k, n - 1)

