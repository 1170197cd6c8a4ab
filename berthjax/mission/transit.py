"""The mission's guidance layer as a controller of the :mod:`berthjax.control` protocol.

What the mission flies in TRANSIT and APPROACH before the DP handover (:func:`~berthjax.mission.
guidance._guidance`) — the projection on the path and LOS with integral action (5.1–5.3), the
speed profile, the VPM (6.22–6.28) in the mode :attr:`MissionGains.avoidance` names (``"harbour"``:
its harbour add-ons — hull-outline distances, course over ground, land repulsion, the bow ray to
land, the land-aware rotor, the blocking and course tests, the obstacle brake — set by
:class:`MissionParams`; ``"thesis"``: the thesis's law as it stands), and the SB-MPC against the
world's traffic — as one ``(init, step)`` pair.  Its command is the step's
:class:`~berthjax.mission.types.Guidance`: the set-points u_d (m/s) and r_d (rad/s) — what
:func:`berthjax.low_level.low_level_loops` tracks, as it tracks
:class:`~berthjax.control.SetPoints` — with the cross-track error, path course and remaining path
that the mission's own loops (:func:`~berthjax.mission.step.path_following_loops`: 3.7, 3.9, the
sway assist, the wind feed-forward) also use.  Over either it is a whole path-following and
avoidance controller of any ship in any :class:`MissionWorld`::

    guidance = transit_guidance(ship, world, params, dt)
    ctrl = cascade(guidance, path_following_loops(ship, world, params, dt, m0.integ))
    res = control.run(true_plant(ship, world), ctrl, (gains, gains), x0, n_steps, world.env, dt)

Params: the :class:`MissionGains` (its ``los``, ``vpm``, ``relax`` and ``avoidance`` are what this
layer reads).  State: :class:`TransitState`.  Info: the step's Guidance again (for the trajectory).

The mission's law calls the same guidance function; it only hands it the hull's clearances that
its collision check already computed at this pose instead of computing them again.  So the cascade
above *is* the mission's transit and approach until the DP handover: ``tests/test_control.py``
checks its trajectory past an obstacle against the mission's, bit for bit.  What the mission adds
around it is its supervisor (phases, the handover to DP, collision check, termination) — and a
stop or speed cap set between segments.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..control import Controller, Observation
from ..pytree import pytree_dataclass
from ..simulate import PlantState, Ship
from .guidance import _guidance
from .step import _clearance_parts, mission_init
from .types import MissionGains, MissionParams, MissionWorld, TrafficState

__all__ = ["TransitState", "transit_guidance"]


@pytree_dataclass
class TransitState:
    """What the guidance layer carries from step to step: step counter ``k`` (the SB-MPC decides
    every :data:`~berthjax.mission.traffic.TRAFFIC_DECIDE_EVERY` steps), path segment ``idx``,
    integral-LOS term ``e_int`` (m), the last yaw-rate command ``r_prev`` (rad/s; the VPM's rate
    limit 6.28 acts against it), ``vpm_steps`` (the VPM has steered this many steps), and the
    hull's clearances at the pose being steered from — to land ``land_d`` (m) with its outward
    normal ``land_n``, to each circle ``hull_d_c`` (K,) and polygon ``hull_d_p`` (P,) (m) —,
    ``planned_c``/``planned_p`` (the obstacles the path was planned round, which engage the VPM
    only as the last resort), ``dp_on`` (False: this layer steers) and the SB-MPC's ``traffic``
    behaviour (None without traffic).  The field names are :class:`MissionState`'s: the mission's
    state is a superset, read by the same law."""

    k: jnp.ndarray
    idx: jnp.ndarray
    e_int: jnp.ndarray
    r_prev: jnp.ndarray
    vpm_steps: jnp.ndarray
    land_d: jnp.ndarray
    land_n: jnp.ndarray
    hull_d_c: jnp.ndarray
    hull_d_p: jnp.ndarray
    planned_c: jnp.ndarray
    planned_p: jnp.ndarray
    dp_on: jnp.ndarray
    traffic: TrafficState | None = None


def transit_guidance(ship: Ship, world: MissionWorld, params: MissionParams, dt, window: int = 32) -> Controller:
    """The mission's guidance layer over ``world`` (path, obstacles, land, traffic) for ``ship``
    (the controllers' nominal model: its beam, length and yaw-rate capability) with the mission
    parameters ``params`` (speed profile, VPM trigger and activation distances, …) at the step
    ``dt`` (s); ``window`` (static): how many path segments the projection searches ahead.
    A :class:`~berthjax.control.Controller` with params :class:`MissionGains`, state
    :class:`TransitState`, command the :class:`~berthjax.mission.types.Guidance` (``.u_d``, ``.r_d``)."""

    def perceive(s: TransitState, eta) -> TransitState:
        _, land_d, land_n, d_c, d_p = _clearance_parts(ship, world, eta)
        return s.replace(land_d=land_d, land_n=land_n, hull_d_c=d_c, hull_d_p=d_p)

    def init(gains: MissionGains, x0: PlantState) -> TransitState:
        m = mission_init(ship, world, gains, x0)
        return TransitState(m.k, m.idx, m.e_int, m.r_prev, m.vpm_steps, m.land_d, m.land_n, m.hull_d_c, m.hull_d_p, m.planned_c,
                            m.planned_p, m.dp_on, m.traffic)

    def step(gains: MissionGains, s: TransitState, obs: Observation):
        s = perceive(s, obs.x.eta)
        g = _guidance(ship, world, gains, params, obs.x, s, obs.t, dt, window)
        s = s.replace(k=s.k + 1, idx=g.idx, e_int=g.e_int, r_prev=g.r_d, vpm_steps=s.vpm_steps + g.active.astype(jnp.int32),
                      traffic=g.traffic)
        return g, s, g

    return Controller(init, step)
