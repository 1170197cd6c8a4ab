"""What the controllers do not know: plant-model error and wind gusts.

Both are pytrees that ride in :class:`berthjax.mission.MissionWorld`, so a
Monte-Carlo batch gives every mission its own (``vmap`` over their leaves).
The controllers (DP gains, allocation pseudo-inverse, wind feed-forward,
surge integrator preset) keep using the *nominal* ship; only the plant
integrated by :func:`berthjax.simulate.step` is perturbed.

``ModelError``
    Relative scale factors (1 = nominal) on the rigid-body inertia (m, I_z),
    the added mass (A11, A22, A26, A66), all hydrodynamic damping (the
    low-speed linear terms D11, D22, D66, the manoeuvring derivatives Yv, Yr,
    Nv, Nr, the cross-flow drag coefficient and the frictional surge
    resistance through the wetted surface) and the thrust every thruster
    actually delivers (propeller efficiency, thrust loss).

``Gusts``
    The slowly varying part of the wind speed as a harmonic superposition:
    ``V_w(t) = V̄_w + σ_g·√(2/K)·Σ_k cos(ω_k·t + φ_k)`` with ``K`` fixed
    frequencies log-spaced between 0.005 and 0.3 rad/s (periods of 21 s to
    21 min, the band of wind gusts that matters for a DP vessel; Fossen 2021,
    §10.2.2) and phases φ_k drawn per mission.  The amplitudes are equal, so
    the standard deviation of the gust is σ_g, but the spectrum is flat over
    the band — a simplification of the Harris/NORSOK spectra, stated here
    rather than hidden.  The wind direction stays constant; the feed-forward
    sees only the mean wind (the gust is an unmodelled disturbance).
"""

from __future__ import annotations

import numpy as np
import jax.numpy as jnp

from . import trig
from .pytree import pytree_dataclass
from .vessel import VesselParams

__all__ = ["ModelError", "Gusts", "GUST_FREQUENCIES", "N_GUST"]

N_GUST = 8
GUST_FREQUENCIES = np.geomspace(0.005, 0.3, N_GUST).astype(np.float32)
"""ω_k of the gust components (rad/s)."""


@pytree_dataclass
class ModelError:
    """Scale factors of the true plant against the controllers' nominal model (1 = exact)."""

    mass: jnp.ndarray
    added_mass: jnp.ndarray
    damping: jnp.ndarray
    thrust: jnp.ndarray

    @classmethod
    def nominal(cls) -> "ModelError":
        one = jnp.asarray(1.0, jnp.float32)
        return cls(one, one, one, one)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelError":
        """From a scenario file's ``[model]`` table (keys ``mass``, ``added_mass``, ``damping``,
        ``thrust``; absent = 1)."""
        return cls(*(jnp.asarray(float(d.get(k, 1.0)), jnp.float32) for k in ("mass", "added_mass", "damping", "thrust")))

    def apply(self, vp: VesselParams) -> VesselParams:
        """The perturbed hull parameters."""
        m, a, d = self.mass, self.added_mass, self.damping
        return vp.replace(m=vp.m * m, Iz=vp.Iz * m, A11=vp.A11 * a, A22=vp.A22 * a, A26=vp.A26 * a, A66=vp.A66 * a,
                          D11=vp.D11 * d, D22=vp.D22 * d, D66=vp.D66 * d, Yv=vp.Yv * d, Yr=vp.Yr * d, Nv=vp.Nv * d,
                          Nr=vp.Nr * d, Cd2d=vp.Cd2d * d, S_w=vp.S_w * d)


@pytree_dataclass
class Gusts:
    """Gust standard deviation ``std`` (m/s) and the phases ``phase`` (N_GUST,) of its components (rad)."""

    std: jnp.ndarray
    phase: jnp.ndarray

    @classmethod
    def none(cls) -> "Gusts":
        return cls(jnp.asarray(0.0, jnp.float32), jnp.zeros(N_GUST, jnp.float32))

    @classmethod
    def from_values(cls, std: float, phases_deg) -> "Gusts":
        ph = np.radians(np.asarray(phases_deg, np.float64)).astype(np.float32)
        if ph.shape != (N_GUST,):
            raise ValueError(f"gust phases: expected {N_GUST} values, got {ph.size}")
        return cls(jnp.asarray(float(std), jnp.float32), jnp.asarray(ph))

    def speed(self, t):
        """Gust part of the wind speed at time t (s), m/s."""
        # written out component by component: a (K,) reduction per mission would be ordered
        # differently by XLA for different batch shapes
        s = jnp.zeros_like(jnp.asarray(t, jnp.float32))
        for k in range(N_GUST):
            s = s + trig.cos(float(GUST_FREQUENCIES[k]) * t + self.phase[k])
        return self.std * float(np.sqrt(2.0 / N_GUST)) * s
