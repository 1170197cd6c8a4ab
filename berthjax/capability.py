"""What a ship can do, measured from its own model: the numbers that guidance, avoidance and
planning take from the ship rather than from the seed's 294 m ship.

* **Turning capability R(u)**: the steady turning radius at full yaw moment through the thrust
  allocation against surge speed (:func:`berthjax.manoeuvres.turning_circle`, speed held, circle
  fitted to the last half of 4000 s), rounded to 0.1 m.  The mission limits its yaw-rate
  commands to u/R(u) and its speed in bends with it (``MissionParams.turn_radii``).
* **ω_max, α_max** of the VPM (Table 8.2's roles): ω_max = U/R(U) at the cruise speed U, α_max =
  the largest yaw moment the allocation gives at rest over M66 = I_z + A66
  (:func:`berthjax.allocation.max_yaw_moment`).
* **Beam-derived distances**: the VPM's clustering gap B + 2·50 m (Table 8.2's role, thesis
  §6.7), the mission's blocking test B/2 + 60 m, the planner's dilation B/2 + 10 m.
* **Gain scaling** for a ship other than the seed's: the tuned DP gains and the low-level gains
  (Tables 8.1, 8.4) scaled per degree of freedom by M_ii(ship)/M_ii(seed ship), so that each loop
  keeps its natural frequency (Fossen 2011 §12.2.6: K_p = M ω², K_d = 2ζ M ω).

**Which allocation.** R(u) is measured with the scaling allocation (``Ship.allocation = "scale"``):
the largest yaw moment that leaves the surge force untouched.  A ship whose allocation
redistributes (:func:`berthjax.allocation.redistribute`) can turn tighter still — 247 m at 4 m/s
for the seed's ship against 1515 m — but only by giving up side force, the stern swinging out;
the guidance keeps that surplus as a reserve for braking and disturbances instead of planning
with it.  Measured on the random harbour fields (``experiments/mission_obstacles.py --allocation
redistribute`` with and without ``--tight-guidance``): planning with the tighter R(u) put
the stern on pier ends in 3 of 80 calm port missions (the port and its mirror image) that the
conservative R(u) berthed.

For the seed's ship (:meth:`Ship.default`) every number is the shipped one — R(u) the table
:data:`REFERENCE_TURN_RADII` (``python experiments/turning_capability.py`` measures it again and
``tests/test_capability.py`` checks it), ω_max = 4/1515 rad/s, α_max = 4·10⁻⁵ rad/s² (Table 8.2) —
so its missions are unchanged; any other ship is measured when its mission is prepared (~4 s).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import jax
import numpy as np

__all__ = ["TURN_SPEEDS", "REFERENCE_TURN_RADII", "Capability", "capability", "is_reference_ship", "turning_radii",
           "gain_scales"]

TURN_SPEEDS = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)
REFERENCE_TURN_RADII = (0.0, 43.5, 84.2, 129.1, 198.9, 328.2, 562.8, 948.9, 1515.3, 2295.8, 3332.9)
"""R(u) (m) of the seed's ship with thrust allocation at :data:`TURN_SPEEDS` (m/s)."""

REFERENCE_OMEGA_MAX = 4.0 / 1515.0  # rad/s, Table 8.2's role: U/R at 4 m/s on the 1515 m circle
REFERENCE_ALPHA_MAX = 4e-5  # rad/s², ≈ N_max/M66 of the seed's ship


@dataclass(frozen=True)
class Capability:
    """A ship's measured limits (plain floats): R(u) (m) at ``turn_speeds`` (m/s), ω_max (rad/s)
    at ``cruise_speed`` (m/s), α_max (rad/s²), and its length and beam (m)."""

    turn_speeds: tuple
    turn_radii: tuple
    cruise_speed: float
    omega_max: float
    alpha_max: float
    length: float
    beam: float

    @property
    def vpm_min_gap(self) -> float:
        """The VPM's clustering gap (m): the beam plus 50 m either side."""
        return self.beam + 2 * 50.0

    @property
    def blocking_margin(self) -> float:
        """The mission's blocking test (m): half the beam plus 60 m."""
        return self.beam / 2 + 60.0

    @property
    def planner_margin(self) -> float:
        """The planner's default obstacle dilation (m): half the beam plus 10 m."""
        return self.beam / 2 + 10.0


def _leaves(ship) -> tuple:
    """The ship's identity for its capability: every parameter's bytes.  Its allocation mode (a static
    field, not a leaf) is left out on purpose: the capability is measured with the scaling allocation
    (module docstring)."""
    return tuple(np.asarray(x).tobytes() for x in jax.tree_util.tree_leaves(ship))


@functools.lru_cache(maxsize=1)
def _reference_leaves() -> tuple:
    from .simulate import Ship

    return _leaves(Ship.default())


def is_reference_ship(ship) -> bool:
    """True when ``ship`` is the seed's ship exactly (every parameter bit for bit)."""
    return _leaves(ship) == _reference_leaves()


def _measure_radii(ship, speeds: tuple) -> tuple:
    from .manoeuvres import turning_circle

    out = []
    for u in speeds:
        if u <= 0.0:
            out.append(0.0)
            continue
        r = turning_circle(ship, speed=float(u))["turning_radius_m"]
        if r is None or not math.isfinite(r):
            raise ValueError(f"the ship's turning circle at {u} m/s diverged; check its [ship] table")
        out.append(round(float(r), 1))
    return tuple(out)


_MEASURED: dict = {}  # memo of the pure function above: (the ship's parameter bytes, mode, speeds) → R(u)


def turning_radii(ship, speeds: tuple = TURN_SPEEDS, allocation: str = "scale") -> tuple:
    """R(u) (m) of ``ship`` at ``speeds`` (m/s) with the ``allocation`` mode (default the scaling one,
    whatever the ship's own: module docstring): the shipped table for the seed's ship, else measured
    (once per ship and process)."""
    speeds = tuple(float(u) for u in speeds)
    if speeds == TURN_SPEEDS and allocation == "scale" and is_reference_ship(ship):
        return REFERENCE_TURN_RADII
    key = (_leaves(ship), allocation, speeds)
    if key not in _MEASURED:
        _MEASURED[key] = _measure_radii(ship.replace(allocation=allocation), speeds)
    return _MEASURED[key]


def capability(ship, cruise_speed: float = 4.0, allocation: str = "scale") -> Capability:
    """The ship's :class:`Capability` with the ``allocation`` mode (default the scaling one, what the
    mission plans with: module docstring), measured once per ship and process."""
    L, B = float(ship.vessel.L), float(ship.vessel.B)
    radii = turning_radii(ship, allocation=allocation)
    if allocation == "scale" and is_reference_ship(ship):
        omega, alpha = REFERENCE_OMEGA_MAX, REFERENCE_ALPHA_MAX
    else:
        from .allocation import max_yaw_moment

        R = float(np.interp(cruise_speed, TURN_SPEEDS, radii))
        omega = cruise_speed / R if R > 0 else REFERENCE_OMEGA_MAX
        n_max = float(max_yaw_moment(ship.thrusters, 0.0, 0.0))
        alpha = n_max / float(ship.vessel.Iz + ship.vessel.A66)
    return Capability(TURN_SPEEDS, radii, float(cruise_speed), omega, alpha, L, B)


def gain_scales(ship) -> tuple[np.ndarray, float, float]:
    """(M_ii(ship)/M_ii(seed) for surge, sway, yaw; M11 ratio; M66 ratio): the factors by which the
    seed ship's DP (per DOF) and low-level (surge PI, yaw rate) gains carry over to ``ship``."""
    from .simulate import Ship

    ref = Ship.default().vessel
    v = ship.vessel
    r = np.array([float(v.m + v.A11) / float(ref.m + ref.A11), float(v.m + v.A22) / float(ref.m + ref.A22),
                  float(v.Iz + v.A66) / float(ref.Iz + ref.A66)], np.float32)
    return r, float(r[0]), float(r[2])
