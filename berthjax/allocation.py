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

**The redistributing alternative** (``mode="redistribute"``, :func:`redistribute`; a ship's
``Ship.allocation``).  Scaling the whole vector has a cost at speed: the tunnel keeps 5.9 % of its
side force at 4 m/s, so a yaw demand it cannot meet scales the *surge* force down with it — a ship
that has to turn and brake at once does neither (measured in the harbour missions: X ≈ −0.5 MN
produced against −4.8 MN commanded).  The redistributed pseudo-inverse (Virnig & Bodson 2000;
compared with the optimal methods in Bodson 2002, "Evaluation of optimization methods for control
allocation", J. Guid. Control Dyn. 25(4)) instead clips each thruster that exceeds its capacity to that capacity
(an azimuth keeps its direction), freezes it, and re-allocates the remainder τ_r = τ_cmd − B f_frozen
to the free thrusters; repeated a fixed number of times (3 = the number of thrusters), then every
thruster is clipped to its capacity.  Redistribution is not optimal — a thruster frozen early can
make a component overshoot — so the result is kept only where it meets τ_cmd at least as well as
the scaled s·τ_cmd in the metric below (on 20,000 random demands: better on 99.5 % of the
saturated ones, median error 18 % of scaling's; ``tests/test_allocation.py``).  The re-allocation is the weighted least-squares solution

    f_free = argmin ‖Q (τ_r − B_free f)‖² + λ ‖f‖²_W,  Q = diag(q_X, q_Y, q_N / ℓ),

ℓ the lever arm between the tunnel and the azimuths (N·m → N), λ = 10⁻³ (a feasible remainder is
met to ~0.1 %, an infeasible one as well as the free thrusters can in Q's metric).  With
``priority`` q = (1, 0.1, 1) surge force and yaw moment come first and the side force gives way —
what a master does when turning hard (the stern is pushed sideways as the bow swings).  A τ_cmd
within capacity gives exactly the pseudo-inverse's f (the same set-points bit for bit: the
redistribution is selected by ``where`` only when some thruster saturates); ``scale`` keeps its
meaning (the direction-preserving factor s, < 1 iff saturated) for anti-windup.  The 5×5 normal
equations are solved by an unrolled Cholesky factorisation (element-wise operations that vectorise
under ``vmap`` on XLA:CPU, unlike a batched LAPACK call).
"""

from __future__ import annotations

from ._xp import safe_atan2, safe_norm2, wrap_angle, xp_of
from .pytree import pytree_dataclass
from .thrusters import ThrusterParams, ThrusterState, configuration_matrix, tunnel_effectiveness

import jax.numpy as jnp

__all__ = ["Allocation", "MODES", "pseudo_inverse", "allocate", "redistribute", "max_yaw_moment"]

MODES = ("scale", "redistribute")  # Ship.allocation: direction-preserving scaling (the thesis-calibrated default) or redistribution
PRIORITY = (1.0, 0.1, 1.0)  # q_X, q_Y, q_N of the redistribution (see the module docstring)


@pytree_dataclass
class Allocation:
    """Result of :func:`allocate`.

    Attributes:
        alpha_c: (2,) azimuth angle set-points, rad.
        thrust_c: (3,) thrust set-points, N (azimuths, tunnel propeller).
        tau_alloc: (3,) the generalised force the set-points give in steady
            state (N, N, N·m): s·τ_cmd when scaling, B f when redistributing.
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


def _clip(f, cap_az, cap_t):
    """Each thruster of f = [f_x0, f_y0, f_x1, f_y1, f_t] clipped to its capacity (an azimuth's
    force vector scaled to |f_i| ≤ cap_az[i], keeping its direction); returns (f, saturated (3,))."""
    xp = xp_of(f)
    mag = safe_norm2(xp.stack([f[0], f[2]]), xp.stack([f[1], f[3]]))
    k_az = xp.minimum(1.0, cap_az / mag)
    k_t = xp.minimum(1.0, cap_t / xp.sqrt(f[4] * f[4] + 1e-18))
    k = xp.stack([k_az[0], k_az[0], k_az[1], k_az[1], k_t])
    return f * k, xp.stack([mag[0] > cap_az[0], mag[1] > cap_az[1], xp.abs(f[4]) > cap_t])


def _spd_solve(A, b):
    """x = A⁻¹ b for a symmetric positive definite n×n A by an unrolled Cholesky factorisation
    (n small and static: element-wise operations only)."""
    xp = xp_of(A, b)
    n = b.shape[0]
    Lm = [[None] * n for _ in range(n)]
    for j in range(n):
        d = A[j, j] - sum(Lm[j][k] * Lm[j][k] for k in range(j))
        Lm[j][j] = xp.sqrt(xp.maximum(d, 1e-30))
        for i in range(j + 1, n):
            Lm[i][j] = (A[i, j] - sum(Lm[i][k] * Lm[j][k] for k in range(j))) / Lm[j][j]
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - sum(Lm[i][k] * y[k] for k in range(i))) / Lm[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(Lm[k][i] * x[k] for k in range(i + 1, n))) / Lm[i][i]
    return xp.stack(x)


def _priority_weights(thr: ThrusterParams, dtype, priority=PRIORITY):
    """q = (q_X, q_Y, q_N / ℓ) (1/N, 1/N, 1/(N·m)·m): the priority metric's weights, ℓ the lever arm
    between the tunnel and the azimuths (m)."""
    xp = xp_of(thr.az_x)
    lever = thr.tun_x - 0.5 * (thr.az_x[0] + thr.az_x[1])
    return xp.stack([xp.asarray(priority[0], dtype), xp.asarray(priority[1], dtype), (priority[2] / lever).astype(dtype)])


def redistribute(thr: ThrusterParams, tau_cmd, f0, cap_az, cap_t, priority=PRIORITY, iterations: int = 3, lam: float = 1e-3):
    """The redistributed pseudo-inverse (module docstring; Virnig & Bodson 2000, Bodson 2002): from the
    pseudo-inverse's f0 (5,), clip and freeze the saturated thrusters and re-allocate the remainder of
    τ_cmd (N, N, N·m) to the free ones by weighted least squares with priorities q = ``priority``
    (X, Y, N per lever arm), ``iterations`` times; then clip all.  Returns f (5,) within capacity."""
    xp = xp_of(tau_cmd, f0, thr.az_x)
    B = configuration_matrix(thr)
    q = _priority_weights(thr, tau_cmd.dtype, priority)
    Bq = B * q[:, None]  # Q B
    reg = lam * thr.weights / xp.min(thr.weights)
    frozen = xp.zeros(5, bool)
    f = f0
    for _ in range(iterations):
        fc, sat = _clip(f, cap_az, cap_t)
        frozen = frozen | xp.stack([sat[0], sat[0], sat[1], sat[1], sat[2]])
        f_fix = xp.where(frozen, fc, 0.0)
        r = q * (tau_cmd - B @ f_fix)  # the remainder, weighted
        Bf = Bq * (~frozen)[None, :]
        A = Bf.T @ Bf + xp.diag(reg)
        f = xp.where(frozen, fc, _spd_solve(A, Bf.T @ r))
    return _clip(f, cap_az, cap_t)[0]


def allocate(thr: ThrusterParams, tau_cmd, u, state: ThrusterState, P=None, mode: str = "scale") -> Allocation:
    """Allocate τ_cmd (N, N, N·m) at surge speed u (m/s) given the actuators' state.

    ``P`` is :func:`pseudo_inverse` (thr), computed here if not given; rollouts pass
    it in so it is computed once, outside the scanned step.  ``mode`` (static, :data:`MODES`):
    ``"scale"`` scales the whole vector into capacity (direction-preserving); ``"redistribute"``
    re-allocates what saturated thrusters cannot give to the others (:func:`redistribute`).
    """
    if mode not in MODES:
        raise ValueError(f"allocation mode must be one of {MODES}, got {mode!r}")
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
    if mode == "scale":
        fx, fy, ft, mag = scale * fx, scale * fy, scale * ft, scale * mag
        tau_alloc = scale * tau_cmd
    else:
        B = configuration_matrix(thr)
        fr = redistribute(thr, tau_cmd, f, cap_az, cap_t)
        # safeguard: never worse than scaling in the priority metric (redistribution can overshoot
        # a component when a thruster frozen early points the wrong way: 0.5 % of random demands)
        q = _priority_weights(thr, tau_cmd.dtype)
        better = xp.sum((q * (B @ fr - tau_cmd)) ** 2) <= (1.0 - scale) ** 2 * xp.sum((q * tau_cmd) ** 2)
        f = xp.where(scale < 1.0, xp.where(better, fr, scale * f), f)
        fx, fy, ft = xp.stack([f[0], f[2]]), xp.stack([f[1], f[3]]), f[4]
        mag = safe_norm2(fx, fy)
        tau_alloc = xp.where(scale < 1.0, B @ f, tau_cmd)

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
        tau_alloc=tau_alloc,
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
