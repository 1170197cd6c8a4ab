"""COLREGS encounter classification and the own ship's action, as pure JAX functions.

For own ship O (position, course χ_o, speed U_o) and a target T (position, course χ_t,
speed U_t), with β the relative bearing of T from O's bow and β_t that of O from T's bow
(both wrapped to (−180°, 180°]) and Δχ = χ_t − χ_o (wrapped):

* **no risk** when the target is farther than ``range_max`` or its CPA (:func:`berthjax.traffic.cpa`)
  is wider than ``d_safe`` or already passed (t_CPA = 0);
* **Rule 13, overtaking**: O is more than 22.5° abaft T's beam (|β_t| > 112.5°) and faster — O is
  the give-way ship; **being overtaken**: T is more than 22.5° abaft O's beam (|β| > 112.5°) and
  faster — O stands on;
* **Rule 14, head-on**: nearly reciprocal courses (|Δχ| > 180° − ``head_on``) with either ship
  nearly ahead of the other (|β| or |β_t| < ``head_on``) — both give way, each altering to starboard (port-to-port passing);
* **Rule 15, crossing**: otherwise, T on O's starboard side (0 < β ≤ 112.5°) — O gives way and
  passes astern of T by altering to starboard; T on O's port side — O stands on (where the
  sides do not single out one ship, :func:`classify` decides so that both ships agree);
* **Rule 17, stand-on**: keep course and speed until the give-way ship evidently fails to act —
  here, when the CPA has shrunk below ``d_emergency`` within ``t_emergency`` s; then O acts too,
  to starboard (17(c): not to port for a ship on its own port side).

Thresholds after the usual reading of the rules in the COLREGS-compliant collision-avoidance
literature (e.g. Tam & Bucknall 2010, "Collision risk assessment for ships", J. Mar. Sci. Technol.
15; the 112.5° sector boundaries are Rule 21's sternlight arc); they are parameters, not facts.
The own ship's action is a rotor direction for the VPM (:func:`berthjax.vpm.rotor_accel`'s
``prefer``): +1 passes an obstacle on the side of the waypoint direction rotated by +90°, which
for a target ahead is the starboard alteration.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ._xp import safe_atan2, wrap_angle
from .pytree import pytree_dataclass

__all__ = ["SAFE", "OVERTAKING", "OVERTAKEN", "HEAD_ON", "CROSSING_GIVE_WAY", "CROSSING_STAND_ON", "ENCOUNTERS", "ColregsParams",
           "classify", "give_way", "rotor_preference"]

SAFE, OVERTAKING, OVERTAKEN, HEAD_ON, CROSSING_GIVE_WAY, CROSSING_STAND_ON = range(6)
ENCOUNTERS = ("safe", "overtaking (13, give way)", "overtaken (13, stand on)", "head-on (14)", "crossing, give way (15)",
              "crossing, stand on (15/17)")


@pytree_dataclass
class ColregsParams:
    """range_max (m): encounters are assessed inside it; d_safe (m): a CPA wider than this is no
    risk; head_on (rad): half-width of the head-on sector (bearing and reciprocal course);
    d_emergency (m) and t_emergency (s): Rule 17's point at which the stand-on ship acts."""

    range_max: jnp.ndarray
    d_safe: jnp.ndarray
    head_on: jnp.ndarray
    d_emergency: jnp.ndarray
    t_emergency: jnp.ndarray

    @classmethod
    def default(cls, ship_length: float = 294.0) -> "ColregsParams":
        """Traffic assessed within 6 km (ships sensed with position and velocity); a CPA under two
        ship lengths is a risk; head-on within ±15°; the stand-on ship acts when the CPA is under
        two ship lengths less than 10 minutes ahead (a 294 m ship at 4 m/s needs minutes to turn)."""
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return cls(f(6000.0), f(2.0 * ship_length), f(math.radians(15.0)), f(2.0 * ship_length), f(900.0))


def classify(p: ColregsParams, p_own, chi_own, u_own, p_t, chi_t, u_t, t_cpa, d_cpa):
    """Encounter code (int32, one of the module's constants) for one target; broadcasts over
    targets.  Angles in rad, positions in m, speeds in m/s.

    The classification of a pair agrees from both ships' sides (``classify`` with the ships
    swapped gives the counterpart: overtaking ↔ overtaken, head-on ↔ head-on, give way ↔ stand on,
    safe ↔ safe), exactly, in floating point — every quantity it uses is computed symmetrically:

    * head-on (Rule 14) needs nearly reciprocal courses and the other ship nearly ahead *from
      either side* (14(c): when in doubt, assume head-on), not only from the own ship's;
    * in a crossing (Rule 15) the ship that has the other on its starboard side (0 < β ≤ 112.5°)
      gives way; where that does not single one out — both have the other to starboard, or both
      to port, which near-reciprocal courses allow — the ship that has the other more nearly
      ahead (smaller |β|) gives way, and an exact tie is treated as head-on (both alter to starboard).
    """
    rel = p_t - p_own
    rng = jnp.sqrt(jnp.sum(rel * rel, axis=-1) + 1e-12)
    beta = wrap_angle(safe_atan2(rel[..., 1], rel[..., 0]) - chi_own)
    beta_t = wrap_angle(safe_atan2(-rel[..., 1], -rel[..., 0]) - chi_t)
    d = chi_t - chi_own
    dchi = 0.5 * (jnp.abs(wrap_angle(d)) + jnp.abs(wrap_angle(-d)))  # |Δχ|, the same sum from either side
    abaft = math.radians(112.5)
    risk = (rng <= p.range_max) & (d_cpa < p.d_safe) & (t_cpa > 0.0)
    overtaking = (jnp.abs(beta_t) > abaft) & (u_own > u_t)
    overtaken = (jnp.abs(beta) > abaft) & (u_t > u_own)
    starboard = (beta > 0.0) & (beta <= abaft)  # the target on the own ship's starboard side
    starboard_t = (beta_t > 0.0) & (beta_t <= abaft)  # the own ship on the target's
    ambiguous = starboard == starboard_t
    tie = ambiguous & (jnp.abs(beta) == jnp.abs(beta_t))
    head_on = ((dchi > jnp.pi - p.head_on) & ((jnp.abs(beta) < p.head_on) | (jnp.abs(beta_t) < p.head_on))) | tie
    gives_way = jnp.where(ambiguous, jnp.abs(beta) < jnp.abs(beta_t), starboard)
    code = jnp.where(overtaking, OVERTAKING,
                     jnp.where(overtaken, OVERTAKEN,
                               jnp.where(head_on, HEAD_ON, jnp.where(gives_way, CROSSING_GIVE_WAY, CROSSING_STAND_ON))))
    return jnp.where(risk, code, SAFE).astype(jnp.int32)


def give_way(p: ColregsParams, code, t_cpa, d_cpa):
    """Whether the own ship manoeuvres (bool): as give-way ship (13, 14, 15), or as stand-on ship
    once Rule 17's emergency point is reached."""
    must = (code == OVERTAKING) | (code == HEAD_ON) | (code == CROSSING_GIVE_WAY)
    stand_on = (code == OVERTAKEN) | (code == CROSSING_STAND_ON)
    emergency = stand_on & (d_cpa < p.d_emergency) & (t_cpa < p.t_emergency)
    return must | emergency


def rotor_preference(p: ColregsParams, code, t_cpa, d_cpa):
    """The VPM rotor direction the rules ask for (+1 = alter to starboard, 0 = no preference /
    no action): every give-way action and every Rule 17 action is to starboard."""
    return jnp.where(give_way(p, code, t_cpa, d_cpa), 1.0, 0.0)
