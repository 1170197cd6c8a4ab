"""Other ships as moving obstacles: constant-velocity targets, CPA / TCPA, projected obstacle areas.

Targets are padded arrays (M ships) with a mask, like the VPM's obstacles.  Positions are NED
[north, east] (m), courses χ (rad, clockwise from north), speeds U (m/s), lengths and beams (m).

* Closest point of approach (constant velocities): with relative position r = p_t − p_o and
  relative velocity v = v_t − v_o, t_CPA = −(r·v)/|v|² (s, clipped at 0) and
  d_CPA = |r + v t_CPA| (m, centre to centre).
* Projected obstacle area (POA; after Larson, Bruch & Ebken 2006, "Autonomous navigation and
  obstacle avoidance for unmanned surface vehicles", SPIE 6230): the target's hull rectangle
  swept along its own velocity over a horizon h = min(max(t_CPA, 0), h_max), widened by a margin —
  the water the target will occupy before the two ships are closest.  It is a 4-vertex polygon
  the VPM treats like a static obstacle (re-computed every step).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from . import trig
from ._xp import safe_norm2
from .pytree import pytree_dataclass
from .geometry import Polygons

__all__ = ["Targets", "propagate", "cpa", "poa_polygons"]


@pytree_dataclass
class Targets:
    """Padded target ships: position (M, 2) [north, east] m, course (M,) rad, speed (M,) m/s,
    length (M,) m, beam (M,) m, mask (M,) bool."""

    position: jnp.ndarray
    course: jnp.ndarray
    speed: jnp.ndarray
    length: jnp.ndarray
    beam: jnp.ndarray
    mask: jnp.ndarray

    @classmethod
    def from_lists(cls, ships, n_max: int | None = None) -> "Targets":
        """From dicts with keys north, east, course_deg, speed, length, beam (SI units, degrees)."""
        M = max(1, len(ships) if n_max is None else n_max)
        pos = np.zeros((M, 2), np.float32)
        crs, spd = np.zeros(M, np.float32), np.zeros(M, np.float32)
        L, B = np.ones(M, np.float32), np.ones(M, np.float32)
        for i, s in enumerate(ships):
            pos[i] = (s["north"], s["east"])
            crs[i] = np.radians(s["course_deg"])
            spd[i] = s["speed"]
            L[i], B[i] = s["length"], s["beam"]
        mask = np.arange(M) < len(ships)
        return cls(jnp.asarray(pos), jnp.asarray(crs), jnp.asarray(spd), jnp.asarray(L), jnp.asarray(B), jnp.asarray(mask))

    def velocity(self):
        """(M, 2) NED velocity (m/s)."""
        return self.speed[:, None] * jnp.stack([trig.cos(self.course), trig.sin(self.course)], axis=-1)


def propagate(t: Targets, dt) -> Targets:
    """The targets after ``dt`` s at constant course and speed."""
    return t.replace(position=t.position + dt * t.velocity())


def cpa(t: Targets, p_own, v_own):
    """(t_CPA (M,) s ≥ 0, d_CPA (M,) m centre to centre, range (M,) m) for own position p_own (2,)
    and NED velocity v_own (2,) (m/s)."""
    r = t.position - p_own[None, :]
    v = t.velocity() - v_own[None, :]
    vv = jnp.sum(v * v, axis=-1)
    t_cpa = jnp.maximum(-jnp.sum(r * v, axis=-1) / jnp.maximum(vv, 1e-9), 0.0)
    q = r + v * t_cpa[:, None]
    return t_cpa, safe_norm2(q[:, 0], q[:, 1]), safe_norm2(r[:, 0], r[:, 1])


def poa_polygons(t: Targets, t_cpa, horizon_max, margin) -> Polygons:
    """Each target's projected obstacle area as a polygon: its L × B rectangle (widened by
    ``margin`` m on every side) swept forward along its course for h = min(t_CPA, horizon_max) s."""
    h = jnp.clip(t_cpa, 0.0, horizon_max)
    u = jnp.stack([trig.cos(t.course), trig.sin(t.course)], axis=-1)  # along the target's course
    n = jnp.stack([-u[:, 1], u[:, 0]], axis=-1)  # to its starboard
    aft = t.position - (0.5 * t.length + margin)[:, None] * u
    fwd = t.position + (0.5 * t.length + margin + t.speed * h)[:, None] * u
    w = (0.5 * t.beam + margin)[:, None] * n
    verts = jnp.stack([aft - w, fwd - w, fwd + w, aft + w], axis=1)
    return Polygons(verts, jnp.ones(verts.shape[:2], bool), t.mask)
