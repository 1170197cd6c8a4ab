"""Path-following kinematic controller (thesis eqs. 5.1–5.3; Fossen 2011 §10.4.2), s = 0 design.

With the virtual target at the closest point of the path (s = 0), the error
states are the cross-track error e and the SF course error χ̃ = χ_SF − χ_d, where
χ_SF = χ − χ_p is the course over ground relative to the path tangent and

    χ_d = atan(−e / Δ)                                                (5.1)
    r_d = (1 − (m − X_u̇)/(m − Y_v̇))⁻¹ [χ̇_d + κ U_d − K1 χ̃
                                       − Y_v/(m − Y_v̇) (tan β − v_c/(U cos β))]   (5.2)

with χ̇_d = −Δ ė / (Δ² + e²), ė = U sin χ_SF (the SF kinematics at s = 0),
U_d = U cos χ_SF (5.3, K2 = 0) and β = atan2(v, u).  The sideslip/current term
fades out below ``u_low`` (the thesis disables it at low speed).  ``k_kappa``
scales the curvature feed-forward κU_d (1 in the thesis; the thesis suspected
a gain here would remove its steady offset on circles).
"""

from __future__ import annotations

import jax.numpy as jnp

from ._xp import safe_atan2, safe_norm2, wrap_angle
from .pytree import pytree_dataclass

__all__ = ["LOSParams", "los_yaw_rate"]


@pytree_dataclass
class LOSParams:
    """Δ lookahead (m), K1 (1/s), k_kappa (-), the model constants M11 = m − X_u̇, M22 = m − Y_v̇ (kg),
    Y_v per unit speed (N·s/m per m/s) and the low-speed fade u_low (m/s)."""

    delta: jnp.ndarray
    K1: jnp.ndarray
    k_kappa: jnp.ndarray
    M11: jnp.ndarray
    M22: jnp.ndarray
    Yv_U: jnp.ndarray
    u_low: jnp.ndarray

    @classmethod
    def thesis(cls, ship) -> "LOSParams":
        """Table 8.1: Δ = 600 m, K1 = 0.01; model constants from the ship."""
        v = ship.vessel
        return cls(jnp.asarray(600.0), jnp.asarray(0.01), jnp.asarray(1.0), v.m + v.A11, v.m + v.A22, v.Yv, jnp.asarray(1.0))


def los_yaw_rate(p: LOSParams, e, chi_p, kappa, psi, nu, v_c=0.0):
    """Desired yaw rate r_d (rad/s) from eq. 5.2, and (χ_d, χ̃) for logging."""
    u, v = nu[0], nu[1]
    U = safe_norm2(u, v)
    beta = safe_atan2(v, u)
    chi_sf = wrap_angle(psi + beta - chi_p)
    chi_d = jnp.arctan(-e / p.delta)
    chi_tilde = wrap_angle(chi_sf - chi_d)
    e_dot = U * jnp.sin(chi_sf)
    chi_d_dot = -p.delta * e_dot / (p.delta**2 + e * e)
    U_d = U * jnp.cos(chi_sf)
    fade = jnp.clip(u / p.u_low, 0.0, 1.0)
    Yv = p.Yv_U * U
    side = -(Yv / p.M22) * (jnp.tan(beta) - v_c / (U * jnp.cos(beta))) * fade
    gain = 1.0 / (1.0 - p.M11 / p.M22)
    r_d = gain * (chi_d_dot + p.k_kappa * kappa * U_d - p.K1 * chi_tilde + side)
    return r_d, chi_d, chi_tilde
