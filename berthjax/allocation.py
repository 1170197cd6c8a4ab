"""Thrust allocation: τ_cmd = [X, Y, N] → azimuth angles and thrusts.

Method (justified in the README's design notes):

1. **Extended-thrust weighted pseudo-inverse** (Sørdalen 1997; Fossen 2011
   §12.3.2).  Each azimuth is written as two force components (f_x, f_y), the
   tunnel as its side force f_t, so τ = B f with a *constant* 3×5 matrix B and

       f = W⁻¹Bᵀ(B W⁻¹ Bᵀ)⁻¹ τ_cmd,

   the minimum of Σ w_j f_j² subject to B f = τ_cmd.  P = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹
   depends only on the layout and weights: a feasible τ is reproduced
   exactly, in closed form, with smooth gradients.
2. **Direction-preserving saturation**: if any thruster would exceed its
   capacity (azimuth |f_i| ≤ F_max; tunnel |f_t| ≤ η_t(u)·F_t,max, which
   shrinks with speed), the whole vector is scaled by
   s = min(1, cap_j / |f_j|).  The achieved τ = s·τ_cmd keeps the commanded
   *direction*: a commanded Y = 0 stays 0, so an unbounded yaw demand at
   speed is capped by what the tunnel still delivers there — the mechanism
   behind the seed's 1500 m turning circle.  ``scale`` = s is the saturation
   report controllers use for anti-windup.
3. **Azimuth set-points**: α_c = atan2(f_y, f_x), F_c = |f|; when the reversed
   representation (α_c + π, −F_c) is nearer the present angle and within the
   astern limit, it is used instead; with (almost) no thrust the angle is
   held (below 10⁻⁶ of capacity, ~2 N, with no thrust).  While an azimuth is still turning, its thrust set-point is reduced
   by max(cos(α − α_c), 0) so it does not push the wrong way (standard
   practice for slow azimuths).  The tunnel set-point is f_t / η_t(u).

Slew limits and propeller lag act afterwards, in :func:`berthjax.thrusters.actuate`.
"""

from __future__ import annotations

from ._xp import safe_atan2, safe_norm2, wrap_angle, xp_of
from .pytree import pytree_dataclass
from .thrusters import ThrusterParams, ThrusterState, configuration_matrix, tunnel_effectiveness

import jax.numpy as jnp

__all__ = ["Allocation", "pseudo_inverse", "allocate", "max_yaw_moment"]


@pytree_dataclass
class Allocation:
    """Result of :func:`allocate`.

    Attributes:
        alpha_c: (2,) azimuth angle set-points, rad.
        thrust_c: (3,) thrust set-points, N (azimuths, tunnel propeller).
        tau_alloc: (3,) the generalised force the set-points give in steady
            state, s·τ_cmd (N, N, N·m).
        scale: saturation factor s ∈ (0, 1]; 1 = no saturation.
    """

    alpha_c: jnp.ndarray
    thrust_c: jnp.ndarray
    tau_alloc: jnp.ndarray
    scale: jnp.ndarray


def pseudo_inverse(thr: ThrusterParams):
    """P = W⁻¹Bᵀ(B W⁻¹ Bᵀ)⁻¹ (5×3), W = diag(weights)."""
    xp = xp_of(thr.az_x)
    B = configuration_matrix(thr)
    Winv = 1.0 / thr.weights
    BW = B * Winv[None, :]
    return BW.T @ xp.linalg.inv(BW @ B.T)


def _capacities(thr: ThrusterParams, u):
    return thr.az_max, tunnel_effectiveness(thr, u) * thr.tun_max


def allocate(thr: ThrusterParams, tau_cmd, u, state: ThrusterState, P=None) -> Allocation:
    """Allocate τ_cmd (N, N, N·m) at surge speed u (m/s) given the actuators' state.

    ``P`` is :func:`pseudo_inverse` (thr), computed here if not given; rollouts pass
    it in so it is computed once, outside the scanned step.
    """
    xp = xp_of(tau_cmd, u, state.alpha, thr.az_x)
    P = pseudo_inverse(thr) if P is None else P
    f = P @ tau_cmd
    fx = xp.stack([f[0], f[2]])
    fy = xp.stack([f[1], f[3]])
    ft = f[4]
    cap_az, cap_t = _capacities(thr, u)
    mag = safe_norm2(fx, fy)
    ratio_az = cap_az / mag
    ratio_t = cap_t / xp.sqrt(ft * ft + 1e-18)
    scale = xp.minimum(1.0, xp.minimum(xp.minimum(ratio_az[0], ratio_az[1]), ratio_t))
    fx, fy, ft, mag = scale * fx, scale * fy, scale * ft, scale * mag

    alpha_f = safe_atan2(fy, fx)
    err_f = xp.abs(wrap_angle(alpha_f - state.alpha))
    use_rev = (err_f > 0.5 * xp.pi) & (mag <= thr.az_rev)
    alpha_c = xp.where(use_rev, wrap_angle(alpha_f + xp.pi), alpha_f)
    F_c = xp.where(use_rev, -mag, mag)
    idle = mag < 1e-6 * thr.az_max  # ~2 N: no direction to point at; hold the angle, no thrust
    alpha_c = xp.where(idle, state.alpha, alpha_c)
    F_c = xp.where(idle, 0.0, F_c * xp.maximum(xp.cos(state.alpha - alpha_c), 0.0))
    T_c = ft / tunnel_effectiveness(thr, u)
    return Allocation(
        alpha_c=alpha_c,
        thrust_c=xp.concatenate([F_c, T_c[None]]),
        tau_alloc=scale * tau_cmd,
        scale=scale,
    )


def max_yaw_moment(thr: ThrusterParams, X, u, P=None):
    """Largest yaw moment N ≥ 0 (N·m) that :func:`allocate` delivers unscaled
    together with surge force X (N) and Y = 0, at surge speed u (m/s).

    With f = P[:,0]·X + P[:,2]·N = a + b·N, each azimuth's |a_i + b_i N| ≤
    F_max,i and the tunnel's |a_t + b_t N| ≤ η_t(u)·F_t,max are quadratic
    (linear) in N; the answer is the smallest upper root.  This is the seed's
    "TA asked for an unbounded yaw moment" made explicit.
    """
    xp = xp_of(X, u, thr.az_x)
    P = pseudo_inverse(thr) if P is None else P
    a = P[:, 0] * X
    b = P[:, 2]
    cap_az, cap_t = _capacities(thr, u)
    roots = []
    for i, (jx, jy) in enumerate(((0, 1), (2, 3))):
        bb = b[jx] ** 2 + b[jy] ** 2
        ab = a[jx] * b[jx] + a[jy] * b[jy]
        aa = a[jx] ** 2 + a[jy] ** 2
        disc = xp.maximum(ab * ab - bb * (aa - cap_az[i] ** 2), 0.0)
        roots.append((-ab + xp.sqrt(disc + 1e-30)) / bb)
    bt = xp.abs(b[4])
    roots.append((cap_t - xp.sign(b[4]) * a[4]) / bt)
    out = roots[0]
    for r_ in roots[1:]:
        out = xp.minimum(out, r_)
    return xp.maximum(out, 0.0)
