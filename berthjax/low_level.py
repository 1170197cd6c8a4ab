"""Low-level controllers (thesis §3.2): yaw rate (eq. 3.7) and surge speed PI (eq. 3.9).

Both output generalised forces for the thrust allocation.
"""

from __future__ import annotations

import jax.numpy as jnp

from .pytree import pytree_dataclass

__all__ = ["LowLevelGains", "yaw_rate_control", "surge_speed_pi", "low_level_tau", "low_level_loops"]


@pytree_dataclass
class LowLevelGains:
    """Kp_r (N·m·s/rad): yaw-rate gain K_p^r; N_r (N·m·s/rad): the −N_r = D66 damping compensation;
    M66 (kg·m²): for the optional ṙ_d feed-forward (weight ``ff``, 0 or 1);
    Kp_s (N·s/m) and Ki_s (1/s): surge PI, X = K_p^s((u_d − u) + K_i^s ∫(u_d − u) dt)."""

    Kp_r: jnp.ndarray
    N_r: jnp.ndarray
    M66: jnp.ndarray
    ff: jnp.ndarray
    Kp_s: jnp.ndarray
    Ki_s: jnp.ndarray

    @classmethod
    def thesis(cls, ship) -> "LowLevelGains":
        """Table 8.1: K_p^r = 1e11, K_p^s = 2e6, K_i^s = 0.01; −N_r and M66 from the ship's model."""
        v = ship.vessel
        return cls(jnp.asarray(1e11), jnp.asarray(-v.D66), v.Iz + v.A66, jnp.asarray(0.0), jnp.asarray(2e6), jnp.asarray(0.01))


def yaw_rate_control(g: LowLevelGains, r, r_d, r_d_dot=0.0):
    """τ_N = −N_r r − K_p^r (r − r_d) [+ M66 ṙ_d] (eq. 3.7, with optional feed-forward), N·m."""
    return -g.N_r * r - g.Kp_r * (r - r_d) + g.ff * g.M66 * r_d_dot


def surge_speed_pi(g: LowLevelGains, u, u_d, integ, saturated, dt):
    """X = K_p^s((u_d − u) + K_i^s ∫(u_d − u) dt) (eq. 3.9, on force).  Returns (X, integ⁺);
    the integrator is frozen while the allocation reports saturation (anti-windup)."""
    e = u_d - u
    X = g.Kp_s * (e + g.Ki_s * integ)
    return X, jnp.where(saturated, integ, integ + e * dt)


def low_level_tau(g: LowLevelGains, nu, r_d, u_d, integ, saturated, dt):
    """Both loops under a guidance law: τ = [X, 0, N] (N, N, N·m) with N from the yaw-rate
    controller (3.7) tracking r_d (rad/s) and X from the surge PI (3.9) tracking u_d (m/s);
    returns (τ, the surge integrator after this step)."""
    N = yaw_rate_control(g, nu[2], r_d)
    X, integ = surge_speed_pi(g, nu[0], u_d, integ, saturated, dt)
    return jnp.stack([X, jnp.zeros_like(X), N]), integ


def low_level_loops(dt, integ0=0.0):
    """The two loops as a controller of :mod:`berthjax.control`: params :class:`LowLevelGains`,
    state the surge integrator (from ``integ0``, a number or a function of the params —
    ``lambda ll: cruise_integrator(vessel, ll, u_d)`` for a ship already at speed), ``obs.reference`` the :class:`~berthjax.control.SetPoints`
    (u_d m/s, r_d rad/s) a guidance layer commands (:func:`berthjax.control.cascade`); the
    integrator freezes while the allocation saturates.  Info: {}."""
    from .control import Controller

    def init(params, x0):
        return jnp.asarray(integ0(params) if callable(integ0) else integ0, x0.eta.dtype)

    def step(params, integ, obs):
        sp = obs.reference
        tau, integ = low_level_tau(params, obs.x.nu, sp.r_d, sp.u_d, integ, obs.report.scale < 1.0, dt)
        return tau, integ, {}

    return Controller(init, step)
