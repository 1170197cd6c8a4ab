"""The thesis's path-following loop (§5, §8.2) as a controller of the :mod:`berthjax.control`
protocol: the Serret–Frenet projection on the path, the path-following kinematic controller
(eqs. 5.1–5.3, :func:`berthjax.guidance.los_yaw_rate`) for the desired yaw rate r_d, and the
low-level loops under it — yaw-rate control (3.7) and the surge speed PI (3.9) — for τ = [X, 0, N].

The two layers are also exported on their own, for the laws built on them (the VPM's
:func:`berthjax.avoidance.avoidance_control`, the SB-MPC of :mod:`berthjax.encounter`):
:func:`los_command` (projection + 5.1–5.3) and :func:`berthjax.low_level.low_level_tau`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from .control import Controller, Observation, SetPoints
from .guidance import LOSParams, los_yaw_rate, los_yaw_rate_model
from .low_level import LowLevelGains, low_level_tau
from .path import Path, project
from .pytree import pytree_dataclass
from .vessel import VesselParams, damping_force

__all__ = ["PathFollowingParams", "PathFollowingState", "LOSCommand", "los_command", "cruise_integrator", "path_following",
           "los_guidance"]


@pytree_dataclass
class PathFollowingParams:
    """The loop's gains: LOS (Table 8.1: Δ, K1, …) and low level (Table 8.1: K_p^r, K_p^s, K_i^s)."""

    los: LOSParams
    low_level: LowLevelGains

    @classmethod
    def thesis(cls, ship) -> "PathFollowingParams":
        return cls(LOSParams.thesis(ship), LowLevelGains.thesis(ship))


@pytree_dataclass
class PathFollowingState:
    """The path segment last projected on (int32) and the surge PI's integral (eq. 3.9's units)."""

    idx: jnp.ndarray
    integ: jnp.ndarray


class LOSCommand(NamedTuple):
    """Projection (segment idx, cross-track error e m, path course χ_p rad, curvature κ 1/m, arc
    length s m) and the LOS law's desired yaw rate r_d (rad/s)."""

    idx: jnp.ndarray
    e: jnp.ndarray
    chi_p: jnp.ndarray
    kappa: jnp.ndarray
    s: jnp.ndarray
    r_d: jnp.ndarray


def los_command(los: LOSParams, path: Path, eta, nu, idx, window: int = 32, law: str = "thesis",
                vessel: VesselParams | None = None, back: int | None = None, e_offset=None) -> LOSCommand:
    """Project η onto the path near segment ``idx`` (``back`` segments behind, default ``window``,
    and ``window`` ahead; :func:`berthjax.path.project`) and apply eq. 5.2: ``law="thesis"`` with its
    linear sideslip model, ``"model"`` with the hull model's own
    (:func:`berthjax.guidance.los_yaw_rate_model`, needs ``vessel``).  ``e_offset`` (m) is added to
    the cross-track error the law sees — integral LOS (Børhaug, Pavlov & Pettersen 2008) passes
    its integral term here; the returned ``e`` is the projection's own."""
    idx, e, chi_p, kappa, s_arc = project(path, eta[0], eta[1], idx, window, back=back)
    e_law = e if e_offset is None else e + e_offset
    if law == "model":
        r_d, _, _ = los_yaw_rate_model(los, vessel, e_law, chi_p, kappa, eta[2], nu)
    else:
        r_d, _, _ = los_yaw_rate(los, e_law, chi_p, kappa, eta[2], nu)
    return LOSCommand(idx, e, chi_p, kappa, s_arc, r_d)


def cruise_integrator(vessel: VesselParams, ll: LowLevelGains, u_d):
    """The surge PI's integral that holds u_d (m/s) in calm water at once: the hull's surge
    resistance at u_d over K_p^s K_i^s — a ship already cruising, not one starting from rest."""
    u_d = jnp.asarray(u_d, jnp.float32)
    return (damping_force(vessel, jnp.stack([u_d, 0.0 * u_d, 0.0 * u_d]))[0] / (ll.Kp_s * ll.Ki_s)).astype(jnp.float32)


def path_following(path: Path, u_d, vessel: VesselParams, dt, window: int = 32, law: str = "thesis") -> Controller:
    """The thesis's path-following loop along ``path`` at the speed set-point ``u_d`` (m/s), with
    ``dt`` (s) the step of the surge integrator; ``vessel`` is the controller's model of the hull
    (for the cruise integrator and ``law="model"``).  Params: :class:`PathFollowingParams`.
    Info: e (m), s (m), r_d (rad/s)."""

    def init(params: PathFollowingParams, x0) -> PathFollowingState:
        return PathFollowingState(jnp.asarray(0, jnp.int32), cruise_integrator(vessel, params.low_level, u_d))

    def step(params: PathFollowingParams, state: PathFollowingState, obs: Observation):
        x = obs.x
        c = los_command(params.los, path, x.eta, x.nu, state.idx, window, law, vessel)
        tau, integ = low_level_tau(params.low_level, x.nu, c.r_d, u_d, state.integ, obs.report.scale < 1.0, dt)
        return tau, PathFollowingState(c.idx, integ), {"e": c.e, "s": c.s, "r_d": c.r_d}

    return Controller(init, step)


def los_guidance(path: Path, u_d, window: int = 32, law: str = "thesis", vessel: VesselParams | None = None) -> Controller:
    """The LOS guidance layer alone (eqs. 5.1–5.3): params :class:`~berthjax.guidance.LOSParams`,
    state the path segment last projected on, command the :class:`~berthjax.control.SetPoints`
    (u_d m/s, the LOS law's r_d rad/s) for the low-level loops —
    ``cascade(los_guidance(path, u_d), low_level_loops(dt, lambda ll: cruise_integrator(vessel, ll, u_d)))``
    is :func:`path_following`, step for step.  Info: e (m), s (m), r_d (rad/s)."""

    def init(params, x0):
        return jnp.asarray(0, jnp.int32)

    def step(params, idx, obs: Observation):
        x = obs.x
        c = los_command(params, path, x.eta, x.nu, idx, window, law, vessel)
        return SetPoints(jnp.asarray(u_d, x.eta.dtype), c.r_d), c.idx, {"e": c.e, "s": c.s, "r_d": c.r_d}

    return Controller(init, step)
