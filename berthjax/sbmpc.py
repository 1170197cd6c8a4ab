"""Scenario-based MPC for traffic: choose a course offset and a speed factor by simulating candidates.

After Johansen, Perez & Cristofaro (2016), "Ship collision avoidance and COLREGS compliance
using simulation-based control behavior selection with predictive hazard assessment", IEEE
Trans. Intell. Transp. Syst. 17(12), 3407–3422 (SB-MPC).  A finite set of control behaviours —
a course offset χ_ca added to the path-following course command and a propulsion factor P
scaling the speed set-point — is evaluated over a prediction horizon against the targets'
constant-velocity predictions, and the one of least hazard is applied until the next decision.

Prediction (per candidate k, samples t_j = j·Δt, j = 1…n): the own ship turns from its course
χ_0 toward χ_LOS + χ_ca at the ship's maximum turn rate ω_max (rad/s) and its speed relaxes
from U_0 to P·U_d with time constant T_u (s); positions are the cumulative sum — a sluggish
ship's turn matters at these scales (90° takes 10 minutes here).  Targets go straight on.

Hazard (Johansen et al. 2016, eqs. 9–13 in structure; the normalisations are berthjax's):

    H(k) = max_i pmean_j C_i(t_j) R_i(t_j)  +  κ μ(k)  +  f(P, χ_ca)  +  g(P, χ_ca)

* the risk of target i is a power mean over the horizon, (mean_j (C_i R_i)^4)^(1/4), rather than
  Johansen et al.'s maximum: once a close target is already inside d_safe, the near-term maximum
  is the same for every candidate and would leave the choice to the small penalty terms, while a
  plain mean would make a brief close pass cheap;
* collision risk R_i(t) = (t_ref / t)^p (d_safe / d_i(t))^q while d_i(t) ≤ d_safe (centre
  distance, m), else 0; collision cost C_i = K_coll (1 + |v_o − v_i|² / U_ref²) — Johansen et al.
  take it ∝ |v_o − v_i|², which all but ignores ships converging slowly on near-parallel courses
  (Imazu's fine crossings: a 294 m ship abeam at 800 m closing at 0.7 m/s), so berthjax adds a
  floor: a close pass costs K_coll however slow;
* COLREGS: μ(k) = 1 for a course to port of the planned one while any target is a COLREGS risk — a
  give-way ship alters to starboard (Rules 14, 15), a stand-on ship that must act does not turn
  to port for a ship on its port side (17(c));
* f = k_P (1 − P) + k_χ χ_ca² (k_χ larger for port than for starboard offsets), and
  g = k_ΔP |P − P_last| + k_Δχ (χ_ca − χ_ca,last)² (hysteresis against chattering).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from . import trig
from ._xp import safe_norm2, wrap_angle
from .pytree import pytree_dataclass, static_field

__all__ = ["SBMPCParams", "predict_own", "hazard", "select_behaviour"]

RATIO_MAX = 20.0  # d_safe / d is capped here (d < 50 m for d_safe = 1 km is a collision whatever the number)
POWER = 4.0  # the power mean over the horizon (1 = mean, ∞ = Johansen et al.'s maximum)


@pytree_dataclass
class SBMPCParams:
    """Candidates ``offsets`` (K,) rad × ``factors`` (K,) (their Cartesian product, flattened);
    prediction ``n_samples`` × ``dt_pred`` s; own-ship model ``omega_max`` (rad/s) and ``T_u`` (s);
    hazard weights as in the module docstring (d_safe m, t_ref s, the rest dimensionless)."""

    offsets: jnp.ndarray
    factors: jnp.ndarray
    dt_pred: jnp.ndarray
    omega_max: jnp.ndarray
    T_u: jnp.ndarray
    d_safe: jnp.ndarray
    t_ref: jnp.ndarray
    p: jnp.ndarray
    q: jnp.ndarray
    K_coll: jnp.ndarray
    U_ref: jnp.ndarray
    kappa: jnp.ndarray
    k_P: jnp.ndarray
    k_chi_stbd: jnp.ndarray
    k_chi_port: jnp.ndarray
    k_dP: jnp.ndarray
    k_dchi: jnp.ndarray
    n_samples: int = static_field(60)

    @classmethod
    def default(cls, ship_length: float = 294.0, omega_max: float = 0.0026) -> "SBMPCParams":
        """Offsets −30°…+90° in 15° steps, P ∈ {1, 0.5, 0}; 900 s ahead in 15 s samples; d_safe =
        2 L + 412 m = 1000 m centre to centre for L = 294 m (hull to hull that leaves one ship length
        even bow to bow, plus room for the prediction's errors);
        the yaw limit of the VPM (ω_max 0.0026 rad/s) and T_u = 300 s for this 44,000 t ship."""
        offs = np.radians(np.arange(-30.0, 91.0, 15.0))
        fac = np.array([1.0, 0.5, 0.0])
        o, f = np.meshgrid(offs, fac, indexing="ij")
        a = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        d_safe = 2.0 * ship_length + 412.0
        return cls(a(o.ravel()), a(f.ravel()), a(15.0), a(omega_max), a(300.0), a(d_safe), a(60.0), a(0.5), a(4.0), a(1.0),
                   a(4.0), a(4.0), a(1.0), a(0.5), a(3.0), a(1.0), a(0.3), 60)


def predict_own(p: SBMPCParams, p0, chi0, U0, chi_cmd, P, U_d):
    """Own positions (K, n, 2) m and NED velocities (K, n, 2) m/s of the K candidates (course
    commands ``chi_cmd`` (K,) rad, factors ``P`` (K,)) from position p0 (2,), course χ0, speed U0."""
    t = p.dt_pred * jnp.arange(1, p.n_samples + 1, dtype=jnp.float32)  # (n,)
    d = wrap_angle(chi_cmd - chi0)[:, None]  # (K, 1)
    chi = chi0 + jnp.sign(d) * jnp.minimum(p.omega_max * t[None, :], jnp.abs(d))
    U_end = (P * U_d)[:, None]
    U = U_end + (U0 - U_end) * jnp.exp(-t[None, :] / p.T_u)
    v = U[..., None] * jnp.stack([trig.cos(chi), trig.sin(chi)], axis=-1)
    pos = p0 + jnp.cumsum(v * p.dt_pred, axis=1)
    return pos, v, t


def hazard(p: SBMPCParams, pos, v, t, tg_pos, tg_vel, tg_mask, colregs_risk, offsets, factors, last_offset, last_factor, port):
    """H (K,) of eq. (module docstring) for own predictions ``pos``/``v`` (K, n, 2) against targets
    at ``tg_pos`` (M, 2) m moving with ``tg_vel`` (M, 2) m/s; ``colregs_risk`` (M,) bool; ``port`` (K,)
    bool: the candidate's course is to port of the path's course."""
    q = tg_pos[None, :, None, :] + tg_vel[None, :, None, :] * t[None, None, :, None]  # (1, M, n, 2)
    rel = pos[:, None, :, :] - q  # (K, M, n, 2)
    d = safe_norm2(rel[..., 0], rel[..., 1])
    dv = v[:, None, :, :] - tg_vel[None, :, None, :]
    C = p.K_coll * (1.0 + jnp.sum(dv * dv, axis=-1) / p.U_ref**2)
    ratio = p.d_safe / jnp.maximum(d, p.d_safe / RATIO_MAX)
    R = jnp.where(d <= p.d_safe, (p.t_ref / t[None, None, :]) ** p.p * ratio**p.q, 0.0)
    CR = jnp.where(tg_mask[None, :, None], C * R, 0.0)
    top = jnp.maximum(jnp.max(CR, axis=2, keepdims=True), 1e-12)  # scaled, so the power cannot overflow
    risk = jnp.max(top[..., 0] * jnp.mean((CR / top) ** POWER, axis=2) ** (1.0 / POWER), axis=1)
    mu = port & jnp.any(colregs_risk & tg_mask)
    k_chi = jnp.where(offsets < 0.0, p.k_chi_port, p.k_chi_stbd)
    f = p.k_P * (1.0 - factors) + k_chi * offsets**2
    g = p.k_dP * jnp.abs(factors - last_factor) + p.k_dchi * (offsets - last_offset) ** 2
    return risk + p.kappa * mu + f + g


def select_behaviour(p: SBMPCParams, p0, chi0, U0, chi_ref, U_d, tg_pos, tg_vel, tg_mask, colregs_risk, last_offset, last_factor,
                     chi_path=None, extra_cost=None):
    """The behaviour of least hazard — course offset from the reference course ``chi_ref`` (rad) and
    propulsion factor: (χ_ca rad, P, H of the choice).  ``chi_path`` (rad, default ``chi_ref``) is the
    planned course against which a candidate counts as a turn to port.  ``extra_cost(pos, t)`` (optional)
    adds a cost (K,) from the predicted own positions (K, n, 2) at times t (n,) — e.g. grounding."""
    chi_path = chi_ref if chi_path is None else chi_path
    chi_cmd = chi_ref + p.offsets
    pos, v, t = predict_own(p, p0, chi0, U0, chi_cmd, p.factors, U_d)
    port = wrap_angle(chi_cmd - chi_path) < -1e-3
    H = hazard(p, pos, v, t, tg_pos, tg_vel, tg_mask, colregs_risk, p.offsets, p.factors, last_offset, last_factor, port)
    if extra_cost is not None:
        H = H + extra_cost(pos, t)
    k = jnp.argmin(H)
    return p.offsets[k], p.factors[k], H[k]

