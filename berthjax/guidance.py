"""Path-following kinematic controller (thesis eqs. 5.1–5.3; Fossen 2011 §10.4.2), s = 0 design.

With the virtual target at the closest point of the path (s = 0), the error
states are the cross-track error e and the SF course error χ̃ = χ_SF − χ_d, where
χ_SF = χ − χ_p is the course over ground relative to the path tangent and

    χ_d = atan(−e / Δ)                                                (5.1)
    r_d = (1 − (m − X_u̇)/(m − Y_v̇))⁻¹ [χ̇_d + κ U_d − K1 χ̃
                                       − Y_v/(m − Y_v̇) (tan β − v_c/(U cos β))]   (5.2)

with χ̇_d = −Δ ė / (Δ² + e²), ė = U sin χ_SF (the SF kinematics at s = 0),
U_d = U cos χ_SF (5.3, K2 = 0) and β = atan2(v, u).  The sideslip/current term
fades out below ``u_low`` (the thesis disables it at low speed).

Without headway (u ≤ 0) the course over ground is no guide for a law that steers the bow: at
u = −2 cm/s, β = atan2(v, u) puts χ about 180° from the heading, so χ̃ ≈ ±π and the sign of r_d
follows the sign of a 1 mm/s sway speed — a ship at rest after a stop never turns its azimuths
ahead again.  There the heading stands in for the course (β = 0; the sideslip term is faded out
there already).  For u > 0 the law is eq. 5.2 unchanged, bit for bit.

``k_kappa`` scales the curvature feed-forward κU_d (1 in the thesis; the thesis suspected
a gain here would remove its steady offset on circles).
"""

from __future__ import annotations

import jax.numpy as jnp

from . import trig
from ._xp import safe_atan2, safe_norm2, wrap_angle
from .pytree import pytree_dataclass

__all__ = ["LOSParams", "los_yaw_rate", "los_yaw_rate_model"]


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


def _sf_errors(p: LOSParams, e, chi_p, kappa, psi, nu):
    """U, β, χ_d (5.1), χ̃, the desired course rate χ̇_d + k_κ κ U_d − K1 χ̃, and the low-speed fade."""
    u, v = nu[0], nu[1]
    U = safe_norm2(u, v)
    beta = jnp.where(u > 0.0, safe_atan2(v, u), 0.0)  # no headway: the heading stands in for the course
    chi_sf = wrap_angle(psi + beta - chi_p)
    chi_d = trig.atan(-e / p.delta)
    chi_tilde = wrap_angle(chi_sf - chi_d)
    e_dot = U * trig.sin(chi_sf)
    chi_d_dot = -p.delta * e_dot / (p.delta**2 + e * e)
    U_d = U * trig.cos(chi_sf)
    fade = jnp.clip(u / p.u_low, 0.0, 1.0)
    return U, beta, chi_d, chi_tilde, chi_d_dot + p.k_kappa * kappa * U_d - p.K1 * chi_tilde, fade


def los_yaw_rate(p: LOSParams, e, chi_p, kappa, psi, nu, v_c=0.0):
    """Desired yaw rate r_d (rad/s) from eq. 5.2, and (χ_d, χ̃) for logging."""
    U, beta, chi_d, chi_tilde, chi_dot_des, fade = _sf_errors(p, e, chi_p, kappa, psi, nu)
    Yv = p.Yv_U * U
    side = -(Yv / p.M22) * (trig.tan(beta) - v_c / (U * trig.cos(beta))) * fade
    gain = 1.0 / (1.0 - p.M11 / p.M22)
    r_d = gain * (chi_dot_des + side)
    return r_d, chi_d, chi_tilde


def los_yaw_rate_model(p: LOSParams, vessel_params, e, chi_p, kappa, psi, nu, c_north=0.0, c_east=0.0):
    """Eq. 5.2 with the sideslip dynamics taken from the hull model itself instead of
    its linear approximation.

    Eq. 5.2 solves χ̇ = r + β̇ = χ̇_des for r with the linear sway model
    M22 v̇ = Y_v v − M11 U r, which gives the (1 − M11/M22)⁻¹ factor and the
    Y_v tan β term.  Here v̇(ν) and a = ∂v̇/∂r come from the full model
    (:func:`berthjax.vessel.hull_derivative`, with no thruster force) by
    forward-mode differentiation, and r_d = (χ̇_des − (v̇ − a r)/U) / (1 + a/U);
    for the linear model this is eq. 5.2 exactly.
    """
    import jax

    from .vessel import hull_derivative

    U, _, chi_d, chi_tilde, chi_dot_des, fade = _sf_errors(p, e, chi_p, kappa, psi, nu)
    u, v = nu[0], nu[1]
    eta = jnp.stack([jnp.zeros_like(psi), jnp.zeros_like(psi), psi])

    def v_dot(r):
        return hull_derivative(vessel_params, eta, jnp.stack([u, v, r]), jnp.zeros(3), c_north, c_east)[1][1]

    vd, a = jax.jvp(v_dot, (nu[2],), (jnp.ones_like(nu[2]),))
    Us = jnp.maximum(U, 0.1)
    r_d = (chi_dot_des - fade * (vd - a * nu[2]) / Us) / (1.0 + fade * a / Us)
    return r_d, chi_d, chi_tilde
