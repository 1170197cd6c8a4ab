"""Smooth relaxations of the VPM's switches, for gradient tuning (the hard law is the default).

The transit's collision avoidance is piecewise smooth: an obstacle enters and leaves the local
space (sensor range, field of view), the course test and the blocking test admit it or not, the
rotor turns one way or the other (the sign of the discriminator's cross product, 6.17–6.18) and is
switched off once the obstacle is passed (r_i > 0), the VPM takes over the yaw command from the LOS
law when any obstacle engages it, and the yaw-rate command saturates (6.27).  Automatic
differentiation of that loop is exact between switches and blind to them.  A
:class:`Relaxation` in :attr:`berthjax.mission.MissionGains.relax` replaces each of these switches
by a smooth form with a temperature:

* a threshold test ``x ≤ c`` becomes the weight σ((c − x)/s) ∈ (0, 1) (σ the logistic sigmoid), with
  s = ``distance`` (m) for the sensor range, the blocking test (``vpm_trigger``, ``vpm_activation``)
  and the course test (B/2 + ``pass_margin``), s = ``cosine`` for the field of view (a cosine test,
  :func:`berthjax.vpm.local_space`); tests joined by "or" become 1 − Π(1 − wᵢ), by "and" Π wᵢ;
* an obstacle's terms in the VPM's acceleration (6.5, 6.15) are weighted by its weight instead of
  being kept or dropped; the VPM's share of the yaw command is the soft "any", w = 1 − Π_i(1 − w_i),
  r_d = w·r_VPM + (1 − w)·r_LOS, and the VPM's speed limit is blended the same way;
* the rotor's direction sign(ζ) becomes tanh(ζ/``sign``) and its switch-off after the obstacle is
  passed (r_i > 0) the factor σ(−r_i/``sign``) (ζ and r_i are dimensionless, in [−1, 1]; ζ is the
  sine of the angle between the waypoint and the ship seen from the obstacle, so ``sign`` = 0.02 keeps
  the rotor at full strength but for a ship within 2 % of the obstacle's distance of the head-on line);
* the limit |r_c| ≤ ω_max (6.27) and the rate limit |r_c − r_prev| ≤ α_max·dt (6.28) become the soft
  clip x − s·softplus((x − hi)/s) + s·softplus((lo − x)/s) with s = ``clip`` times the limit's
  half-range (ω_max, α_max·dt): a width beyond the half-range would flatten the clip's middle.

Kept hard (documented, not relaxed): shadowing (a clustered field is merged first), the
land-aware rotor's flip, the land probe ahead, the re-planned-obstacle mask, the obstacle brake
and the integral-LOS freeze (they read the weights as masks at ½), the choice of the previous
command, polygons' tests (the tuner's fields are circles), the SB-MPC against traffic, phase
changes and the DP handover.  Every relaxed form tends to its hard law as the
temperatures go to 0 (tested in ``tests/test_relaxation.py``), so a tuner anneals them and reports
the loss of the hard loop — ``MissionGains.relax = None`` (the default) is the mission's own code
path, untouched.  After the smoothing-by-relaxation idea of Suh, Simchowitz, Zhang & Tedrake (ICML
2022, §2, "smoothing of the dynamics" as opposed to randomised smoothing of the objective).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .pytree import pytree_dataclass

__all__ = ["Relaxation", "soft_le", "soft_or", "soft_any", "soft_sign", "soft_clip"]


@pytree_dataclass
class Relaxation:
    """Temperatures of the relaxed switches: ``distance`` (m) for distance thresholds, ``cosine``
    (dimensionless) for the field of view's cosine test, ``sign`` (dimensionless) for the rotor's
    direction and passed test, ``clip`` (a fraction of each limit's half-range) for the yaw-rate
    limits.  Leaves, so a tuner anneals them without recompiling."""

    distance: jnp.ndarray
    cosine: jnp.ndarray
    sign: jnp.ndarray
    clip: jnp.ndarray

    @classmethod
    def at(cls, tau) -> "Relaxation":
        """One dimensionless temperature τ (> 0) on berthjax's scales: 50 m·τ, 0.05·τ, 0.02·τ, 0.2·τ
        (τ = 1: an obstacle 50 m beyond a distance threshold still weighs 27 %; 0.05 in cosine is
        about 4° at the ±45° field of view's edge)."""
        t = jnp.asarray(tau, jnp.float32)
        return cls(50.0 * t, 0.05 * t, 0.02 * t, 0.2 * t)


def soft_le(x, c, s):
    """σ((c − x)/s): the relaxed indicator of x ≤ c."""
    return jax.nn.sigmoid((c - x) / s)


def soft_or(a, b):
    """1 − (1 − a)(1 − b): the relaxed "a or b" of two weights in [0, 1]."""
    return 1.0 - (1.0 - a) * (1.0 - b)


def soft_any(w, axis=None):
    """1 − Π(1 − w): the relaxed "any" of weights in [0, 1] (through logs of 1 − w, floored)."""
    return 1.0 - jnp.exp(jnp.sum(jnp.log(jnp.clip(1.0 - w, 1e-30, 1.0)), axis=axis))


def soft_sign(x, s):
    """tanh(x/s): the relaxed sign."""
    return jnp.tanh(x / s)


def soft_clip(x, lo, hi, s):
    """x − s·softplus((x − hi)/s) + s·softplus((lo − x)/s): the relaxed clip(x, lo, hi); within
    s·ln 2 of the clip at the limits, exact as s → 0."""
    return x - s * jax.nn.softplus((x - hi) / s) + s * jax.nn.softplus((lo - x) / s)
