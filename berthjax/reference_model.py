"""Third-order reference model for DP set-points (thesis eq. 7.1; Fossen 2011 §10.2.1).

Per degree of freedom i (north, east, heading):

    η_d,i / r_i (s) = ω_i³ / (s³ + (2ζ_i + 1) ω_i s² + (2ζ_i + 1) ω_i² s + ω_i³),

a first-order low-pass filter in cascade with a mass–damper–spring system,
giving smooth position, velocity and acceleration references.  The state
x_i = [η_d, η̇_d, η̈_d] obeys ẋ = A x + b r with A in companion form; it is
advanced *exactly* over a step of dt for a piecewise-constant set-point r
(zero-order hold): x⁺ = Φ x + Γ r with Φ = e^{A dt}, Γ = ∫₀^dt e^{Aσ} dσ b,
both from one matrix exponential of the augmented 4×4 matrix [[A, b], [0, 0]].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._xp import wrap_angle
from .pytree import pytree_dataclass

__all__ = ["RefModelParams", "RefModelState", "ref_model_init", "ref_model_step", "ref_model_matrices", "step_response"]


@pytree_dataclass
class RefModelParams:
    """ω_n (3,) natural frequencies (rad/s) and ζ (3,) relative damping ratios, per DOF [N, E, ψ]."""

    omega: jnp.ndarray
    zeta: jnp.ndarray

    @classmethod
    def thesis(cls) -> "RefModelParams":
        """Table 8.5: ω_n = 1/60 rad/s, ζ = 1 in every DOF."""
        return cls(jnp.full(3, 1.0 / 60.0), jnp.ones(3))

    @classmethod
    def tuned(cls) -> "RefModelParams":
        """ω_n tuned with :meth:`berthjax.dp.DPGains.tuned_with_ta` (bounded to ≤ 1/50 rad/s, which keeps
        the sway speed within 5 m of the berth ≤ 0.1 m/s); ζ = 1."""
        return cls(jnp.array([1.0 / 60.0, 0.019596, 0.018453]), jnp.ones(3))


@pytree_dataclass
class RefModelState:
    """η_d (3,) [m, m, rad], ν_d = η̇_d (3,) and a_d = η̈_d (3,) in NED."""

    eta_d: jnp.ndarray
    nu_d: jnp.ndarray
    a_d: jnp.ndarray


def ref_model_init(eta) -> RefModelState:
    """At rest at pose η (the DP controller's starting point)."""
    eta = jnp.asarray(eta)
    z = jnp.zeros_like(eta)
    return RefModelState(eta, z, z)


def ref_model_matrices(params: RefModelParams, dt):
    """(Φ, Γ): (3, 3, 3) and (3, 3) exact ZOH transition per DOF."""

    def one(w, z):
        a2 = (2 * z + 1) * w
        a1 = (2 * z + 1) * w * w
        a0 = w**3
        aug = jnp.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [-a0, -a1, -a2, a0], [0.0, 0.0, 0.0, 0.0]], dtype=jnp.result_type(w, float))
        E = jax.scipy.linalg.expm(aug * dt)
        return E[:3, :3], E[:3, 3]

    return jax.vmap(one)(params.omega, params.zeta)


def ref_model_step(params: RefModelParams, state: RefModelState, r, dt, matrices=None) -> RefModelState:
    """Advance one step towards the set-point r = [N, E, ψ] (m, m, rad).

    The heading set-point is taken the short way round: the filter tracks
    η_d,ψ + wrap(r_ψ − η_d,ψ), so a set-point across ±π does not spin the ship.
    Pass ``matrices`` (from :func:`ref_model_matrices`) to avoid recomputing them.
    """
    Phi, Gam = ref_model_matrices(params, dt) if matrices is None else matrices
    r = jnp.asarray(r)
    r = r.at[2].set(state.eta_d[2] + wrap_angle(r[2] - state.eta_d[2]))
    x = jnp.stack([state.eta_d, state.nu_d, state.a_d], axis=1)  # (3 DOF, 3)
    # Φ x per DOF as explicit multiply-adds (an einsum's reduction order may change with the batch shape)
    x = Phi[:, :, 0] * x[:, None, 0] + Phi[:, :, 1] * x[:, None, 1] + Phi[:, :, 2] * x[:, None, 2] + Gam * r[:, None]
    return RefModelState(x[:, 0], x[:, 1], x[:, 2])


def step_response(omega: float, t):
    """Analytic unit-step response for ζ = 1: ω³/(s + ω)³ ⇒ 1 − e^{−ωt}(1 + ωt + (ωt)²/2)."""
    wt = omega * jnp.asarray(t)
    return 1.0 - jnp.exp(-wt) * (1.0 + wt + 0.5 * wt * wt)
