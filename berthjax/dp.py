"""Nonlinear MIMO PID dynamic-positioning controller (thesis eqs. 7.2–7.6; Fossen 2011 §12.2.10).

In vessel-parallel coordinates, with the NED error η̃ = η − η_d (heading
wrapped to [−π, π)) and R = R(ψ):

    τ = −τ̂_wind − Kp Rᵀ η̃ − Kd (ν − Rᵀ η̇_d) − Ki Rᵀ z + [M Rᵀ η̈_d],   ż = η̃,

with diagonal gains per DOF (surge, sway, yaw).  The thesis had to set Ki = 0
with thrust allocation because its allocation was a black box without a
saturation signal; here the integrator uses **conditional integration**: it
is frozen in every step whose previous allocation report was saturated
(``scale < 1``), the standard anti-windup for a clamped actuator.  The wind
feed-forward τ̂_wind and the reference-acceleration feed-forward M Rᵀ η̈_d are
optional (off in the thesis).

:func:`dp_tracking` is the DP controller of the :mod:`berthjax.control` protocol: the third-order
reference model (7.1, :mod:`berthjax.reference_model`) driven to a set-point, followed by this law.
"""

from __future__ import annotations

import jax.numpy as jnp

from . import trig
from ._xp import wrap_angle
from .control import Controller
from .pytree import pytree_dataclass
from .reference_model import RefModelParams, RefModelState, ref_model_init, ref_model_matrices, ref_model_step
from .vessel import wind_force

__all__ = ["DPGains", "dp_control", "hold_force_limit", "approach_force_limit", "DPTrackingParams", "DPTrackingState", "dp_tracking"]


@pytree_dataclass
class DPGains:
    """Diagonal gains per DOF [surge, sway, yaw]: Kp (N/m, N/m, N·m/rad), Kd (N·s/m, N·s/m, N·m·s/rad),
    Ki (N/(m·s), N/(m·s), N·m/(rad·s)), and the reference-acceleration feed-forward weight (0 or 1)."""

    Kp: jnp.ndarray
    Kd: jnp.ndarray
    Ki: jnp.ndarray
    accel_ff: jnp.ndarray

    @classmethod
    def thesis_with_ta(cls) -> "DPGains":
        """Table 8.4 (with TA): Kp = diag(2e5, 2e5, 6e7), Kd = diag(6e6, 6e6, 6e5), Ki = 0."""
        return cls(jnp.array([2e5, 2e5, 6e7]), jnp.array([6e6, 6e6, 6e5]), jnp.zeros(3), jnp.asarray(0.0))

    @classmethod
    def thesis_without_ta(cls) -> "DPGains":
        """Table 8.3 (without TA): Kp = diag(2e6, 2e6, 2e9), Kd = diag(3e7, 3e7, 3e7), Ki = diag(3e5, 3e5, 5e4)."""
        return cls(jnp.array([2e6, 2e6, 2e9]), jnp.array([3e7, 3e7, 3e7]), jnp.array([3e5, 3e5, 5e4]), jnp.asarray(0.0))


    @classmethod
    def tuned_with_ta(cls) -> "DPGains":
        """Gains tuned by gradient descent through the simulator with thrust allocation in the loop
        (``python experiments/tune_dp.py``: 150 Adam steps × 16 randomised sway steps of 50–150 m,
        heading steps ±10°, current ≤ 0.3 m/s and wind ≤ 10 m/s, from :meth:`pole_placement`).
        On the thesis's 100 m step: max |ψ − ψ_d| 0.03° (0° step) / 0.07° (10° step), against
        1.0° / 6.0° with Table 8.4.  Use together with :meth:`RefModelParams.tuned`.  On held-out
        steps it arrives within 5 m of the berth at up to 0.123 m/s (38 of 100 over 0.1 m/s); the
        shipped gains file ``dp_quay`` (``--gains dp_quay``, tuned from this set with the loss's
        quay-speed hinge) keeps 0.084 m/s on the same steps."""
        return cls(jnp.array([5.1409e5, 1.3011e5, 1.4606e10]), jnp.array([9.0630e6, 5.2065e6, 4.5794e11]),
                   jnp.array([1.3526e2, 9.3029e2, 2.2901e7]), jnp.asarray(0.0))

    @classmethod
    def pole_placement(cls, vessel, omega=0.05, zeta: float = 1.0, ki_factor: float = 0.1, accel_ff: float = 0.0) -> "DPGains":
        """Per-DOF pole placement on the mass-dominated low-speed model M_ii ẍ = τ (Fossen 2011 §12.2.6):
        Kp = M_ii ω², Kd = 2ζ M_ii ω, Ki = ki_factor · ω · Kp, with M_ii the diagonal of M = M_RB + M_A.

        ``omega`` (rad/s, scalar or per DOF) is the closed-loop natural frequency; 0.05 rad/s is
        three times the reference model's 1/60 rad/s, so the ship follows the reference closely,
        and keeps the demanded forces within the thrusters' capacity for the thesis's 100 m step.
        """
        from .vessel import mass_matrix

        M = mass_matrix(vessel)
        Md = jnp.stack([M[0, 0], M[1, 1], M[2, 2]])
        w = jnp.broadcast_to(jnp.asarray(omega, Md.dtype), (3,))
        Kp = Md * w**2
        return cls(Kp, 2.0 * zeta * Md * w, ki_factor * w * Kp, jnp.asarray(accel_ff, Md.dtype))


def dp_control(gains: DPGains, eta, nu, ref: RefModelState, z, saturated, dt, M_diag=None, tau_wind_hat=None, tau_max=None):
    """One step of the DP law.  Returns (τ = [X, Y, N], z⁺).

    Args:
        eta, nu: measured pose (m, m, rad) and body velocity (m/s, m/s, rad/s).
        ref: reference-model state (η_d, η̇_d, η̈_d) in NED.
        z: integrator state ∫η̃ dt in NED (m·s, m·s, rad·s).
        saturated: bool, the previous step's allocation saturated (freezes the integrator).
        M_diag: (3,) diagonal of M for the acceleration feed-forward (needed if gains.accel_ff ≠ 0).
        tau_wind_hat: (3,) estimated wind load to cancel, or None.
        tau_max: (3,) limits |X| ≤ tau_max[0] N, |Y| ≤ tau_max[1] N, |N| ≤ tau_max[2] N·m on the
            command (after the feed-forwards), or None (no limit).  A step whose command was limited
            does not integrate either (the same conditional integration as ``saturated``).  See
            :func:`hold_force_limit` for why a station-keeping ship needs one.
    """
    psi = eta[2]
    c, s = trig.cos(psi), trig.sin(psi)

    def to_body(v):  # Rᵀ(ψ) v for v = [N, E, ψ]-like
        return jnp.stack([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])

    e = jnp.stack([eta[0] - ref.eta_d[0], eta[1] - ref.eta_d[1], wrap_angle(eta[2] - ref.eta_d[2])])
    nu_tilde = nu - to_body(ref.nu_d)
    tau = -gains.Kp * to_body(e) - gains.Kd * nu_tilde - gains.Ki * to_body(z)
    if M_diag is not None:
        tau = tau + gains.accel_ff * M_diag * to_body(ref.a_d)
    if tau_wind_hat is not None:
        tau = tau - tau_wind_hat
    if tau_max is not None:
        limited = jnp.any(jnp.abs(tau) > tau_max)
        tau = jnp.clip(tau, -tau_max, tau_max)
        saturated = saturated | limited
    z_next = jnp.where(saturated, z, z + e * dt)
    return tau, z_next


def hold_force_limit(thr) -> jnp.ndarray:
    """The force limit of a DP *hold* (station keeping where a stop ended), [X, Y, N] in N, N, N·m:
    |X| ≤ 0.8 · Σ (the azimuths' astern thrust), Y and N unlimited.

    Why.  The azimuths give astern thrust by reversing the propeller only up to their astern rating
    (``ThrusterParams.az_rev``, 1.2 MN each on the seed's ship, against 2 MN ahead); the allocation
    (:func:`berthjax.allocation.allocate`) meets a larger astern demand by turning the azimuth
    through 180°, which at 5°/s takes 36 s.  With the gains the mission berths with, a ship handed
    to DP while still moving demands far more than that (Kd·u = 9 MN at 1 m/s), so every sign change
    of X becomes a 36 s half-turn of both azimuths: a delay in the surge loop that, from some
    hand-over states, grows into a limit cycle at full thrust (measured: ±3.4 m/s, period ~210 s,
    ±110 m along the hull; one of them came 3 m off an obstacle in a harbour mission).  In 0.3 m/s
    current and 10 m/s wind, from random hand-over states (speed ≤ 1 or ≤ 0.4 m/s, any heading,
    azimuth angles and thrusts), 71 of 1,280 were still more than 5 m off or faster than 0.2 m/s
    in the last 500 s of 2000 s.  Capped at 80 % of what the propellers give either way without
    turning (the rest left for the yaw moment's differential thrust), the surge loop is a
    saturated PD with only the propeller lag: 0 of the 1,280, the largest excursion 52 m
    (``python experiments/dp_hold.py``; ``tests/test_dp.py`` flies eight of them).
    Holding against the weather needs far less surge force: 10 m/s wind and 0.3 m/s current
    head-on load the seed's ship with 0.05 MN (abeam they load its sway, 0.95 MN, which is not
    limited).  The approach's DP, handed over farther from its target, needs sway and yaw limited
    too: :func:`approach_force_limit`."""
    big = jnp.asarray(jnp.finfo(jnp.asarray(thr.az_rev).dtype).max, jnp.asarray(thr.az_rev).dtype)
    return jnp.stack([0.8 * jnp.sum(thr.az_rev), big, big])


def approach_force_limit(thr) -> jnp.ndarray:
    """The force limit of the approach's DP (the ship handed over at ``handover_distance`` of path
    left and driven to the initial berthing point P_b^i), [X, Y, N] in N, N, N·m: |X| as
    :func:`hold_force_limit`, and |Y|, |N| within 80 % of what the thrusters give in that axis
    alone — the tunnel at full thrust ``tun_max``, the azimuths' side force balancing its yaw
    moment (Y) or its sway force (N):

        Y ≤ 0.8 · f_t · |1 − x_t / x_a|,   N ≤ 0.8 · min(tun_max, Σ az_max) · (x_t − x_a)

    with x_t the tunnel's and x_a the azimuths' (mean) lever in {b} (m, aft negative) and f_t the
    tunnel thrust, ``tun_max`` or less where the azimuths' side force Σ az_max cannot balance it
    (the seed's ship: 1.92 MN, 1.54 MN, 208 MN·m; an axis whose bound comes out 0 is not limited).

    Why.  Handed over while still moving, often at 1 m/s and turned off the berth's heading, the
    approach's DP demands far more than the thrusters give (Kd·u = 9 MN in surge at 1 m/s; tens of
    MN in sway and hundreds of MN·m in yaw once the ship lags its reference).  Unlimited, a surge
    demand beyond the azimuths' astern rating turns them through 180° at every sign change, as in
    the hold: from random approach hand-overs 250 m short of the target in 0.3 m/s current and
    10 m/s wind (``python experiments/dp_hold.py --approach 250 --no-limit``, 512 at seed 3, speeds ≤
    1 m/s) 94 did not settle; a harbour mission (the mirrored Kiel's seed-5 field 10 in the wind,
    handed over 260 m short at 1 m/s, 50° off the berth's heading) limit-cycled at ±4.6 m/s for an
    hour.  With the surge force alone limited, the sway and yaw demands still saturate the
    allocation, which scales the whole command down — the surge force with it, to 1 % — and 2 of
    the 512 coasted off at 3 m/s (3.2 km).  With all three limited, 0 of 1,024 (seeds 2 and 3) are
    unsettled, the largest excursion 297 m from the target (it starts 250 m off), and the mission
    berths."""
    x_a = jnp.mean(thr.az_x)  # the azimuths' lever (m, signed; aft is negative)
    side = jnp.sum(thr.az_max)  # their side force at most (N)
    # pure sway: f_t·x_t + f_a·x_a = 0, each force within its rating
    ratio = jnp.abs(thr.tun_x) / jnp.maximum(jnp.abs(x_a), 1e-6)
    f_t = jnp.minimum(thr.tun_max, side / jnp.maximum(ratio, 1e-6))
    y = jnp.abs(f_t * (1.0 - thr.tun_x / jnp.where(jnp.abs(x_a) > 1e-6, x_a, -1e-6)))
    # pure yaw: f_a = −f_t (ThrusterParams requires the tunnel forward of the azimuths: x_t > x_a)
    n = jnp.minimum(thr.tun_max, side) * (thr.tun_x - x_a)
    big = jnp.finfo(jnp.asarray(thr.az_rev).dtype).max
    return jnp.stack([0.8 * jnp.sum(thr.az_rev), jnp.where(y > 0, 0.8 * y, big), jnp.where(n > 0, 0.8 * n, big)]).astype(
        jnp.asarray(thr.az_rev).dtype)


@pytree_dataclass
class DPTrackingParams:
    """The DP controller's gains (7.5) and its reference model's ω_n, ζ (7.1)."""

    dp: DPGains
    ref: RefModelParams


@pytree_dataclass
class DPTrackingState:
    """The reference model's state, the integrator ∫η̃ dt (NED), and the reference model's exact
    zero-order-hold matrices (Φ, Γ) for the step dt (computed once, by ``init``)."""

    ref: RefModelState
    z: jnp.ndarray
    mats: tuple


def dp_tracking(target, dt, vessel=None, env=None, wind_ff=None, tau_max=None):
    """DP to the set-point ``target`` = [N, E, ψ] (m, m, rad) through the reference model, as a
    :mod:`berthjax.control` controller (thesis §7, §8.4).  With ``wind_ff`` (0…1), the wind load the
    controller measures in ``env`` on ``vessel`` is fed forward, scaled by it (as the mission's
    BERTH phase does); ``tau_max`` (3,) limits the command (:func:`dp_control`; for station keeping
    :func:`hold_force_limit`).  Params: :class:`DPTrackingParams`.  Info: ``ref``, the reference state."""
    def init(params: DPTrackingParams, x0) -> DPTrackingState:
        return DPTrackingState(ref_model_init(x0.eta), jnp.zeros(3), ref_model_matrices(params.ref, dt))

    def step(params: DPTrackingParams, state: DPTrackingState, obs):
        x = obs.x
        ref = ref_model_step(params.ref, state.ref, target, dt, state.mats)
        w = None if wind_ff is None else wind_ff * wind_force(vessel, env, x.eta[2], x.nu)
        tau, z = dp_control(params.dp, x.eta, x.nu, ref, state.z, obs.report.scale < 1.0, dt, tau_wind_hat=w, tau_max=tau_max)
        return tau, DPTrackingState(ref, z, state.mats), {"ref": ref}

    return Controller(init, step)
