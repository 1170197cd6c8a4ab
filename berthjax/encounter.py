"""Encounters with moving traffic: the avoidance loop against constant-velocity target ships.

Each step (pure JAX, one ``lax.scan``): the targets move on at constant course and speed; for
each, the CPA with the own ship (:func:`berthjax.traffic.cpa`) and the COLREGS encounter
(:func:`berthjax.colregs.classify`) are computed; the targets the own ship must give way to
(Rules 13–15, or as stand-on ship past Rule 17's emergency point, :func:`berthjax.colregs.give_way`)
become projected obstacle areas (:func:`berthjax.traffic.poa_polygons`) in the VPM's local
space, each with the rotor direction the rules ask for (a starboard alteration); the others are
ignored — a stand-on ship keeps course and speed.  Underneath is the thesis's avoidance loop
(:func:`berthjax.avoidance.avoidance_control`: LOS path following, the VPM while its local space
is non-empty, the yaw-rate and surge controllers).

Recorded per step: own η, the targets' positions, the hull-to-hull clearance to each target
(the own L × B rectangle against each target's L × B rectangle), the encounter codes and
whether the own ship is acting on each.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .avoidance import avoidance_control, avoidance_init
from .collision import hull_polygon_clearance
from .colregs import (CROSSING_GIVE_WAY, CROSSING_STAND_ON, ENCOUNTERS, HEAD_ON, OVERTAKEN, OVERTAKING, SAFE, ColregsParams, classify,
                      give_way, rotor_preference)
from .environment import Environment
from .guidance import LOSParams
from .low_level import LowLevelGains
from .path import make_path, straight_path
from .simulate import PlantState, Ship, rollout
from .traffic import Targets, cpa, poa_polygons, propagate
from .vpm import Circles, VPMParams

__all__ = ["encounter", "traffic_vpm", "head_on", "crossing", "ENCOUNTER_CASES", "POA_HORIZON_S", "POA_MARGIN_M"]

POA_HORIZON_S = 600.0  # the POA sweeps the target forward to the CPA, at most 10 minutes
POA_MARGIN_M = 100.0  # and widens its hull rectangle by this on every side


def traffic_vpm() -> VPMParams:
    """The VPM for traffic: Table 8.2 with the course test (50 m), a 3 km local space (closing
    speeds of 8 m/s leave a 1.5 km one only ~3 minutes, less than this ship needs to turn away),
    a stronger rotor and a weaker waypoint pull (A_r 4000 m, A_w0 0.1 m/s²) — picked by hand on the
    built-in encounters (head-on, crossings at ±45° and ±90°, overtaking: all pass, none of
    Table 8.2's values does)."""
    f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return VPMParams.thesis(pass_margin=50.0).replace(sensor_range=f(3000.0), A_r=f(4000.0), A_w0=f(0.1))


@partial(jax.jit, static_argnames=("n_steps", "ideal"))
def _rollout(ship: Ship, path, los, ll, vpm, cp, targets: Targets, x0: PlantState, u_d, n_steps: int, dt, ideal: bool,
             poa_horizon, poa_margin):
    none = Circles(jnp.zeros((1, 2)), jnp.ones(1), jnp.zeros(1, bool))
    L, B = ship.vessel.L, ship.vessel.B

    def controller(t, x, c, rep):
        av, tg = c[0], c[1]
        psi = x.eta[2]
        v_own = jnp.stack([jnp.cos(psi) * x.nu[0] - jnp.sin(psi) * x.nu[1], jnp.sin(psi) * x.nu[0] + jnp.cos(psi) * x.nu[1]])
        chi = jnp.arctan2(v_own[1], v_own[0] + 1e-9)
        t_cpa, d_cpa, _ = cpa(tg, x.eta[:2], v_own)
        code = classify(cp, x.eta[:2], chi, jnp.sqrt(jnp.sum(v_own**2) + 1e-12), tg.position, tg.course, tg.speed, t_cpa, d_cpa)
        act = give_way(cp, code, t_cpa, d_cpa) & tg.mask
        poa = poa_polygons(tg, t_cpa, poa_horizon, poa_margin)
        poa = poa.replace(mask=poa.mask & act)
        prefer = rotor_preference(cp, code, t_cpa, d_cpa)
        tau, av1, e, active, s_arc = avoidance_control(path, los, ll, vpm, none, poa, x, av, rep, u_d, dt, 0.5 * B, prefer)
        hulls = poa_polygons(tg, jnp.zeros_like(t_cpa), 0.0, 0.0)
        clear = jnp.where(tg.mask, hull_polygon_clearance(x.eta, L, B, hulls), jnp.inf)
        return tau, (av1, propagate(tg, dt), tg.position, clear, code, act, e, active)

    z = jnp.zeros(targets.mask.shape)
    c0 = (avoidance_init(ship, ll, u_d), targets, targets.position, z, jnp.zeros(targets.mask.shape, jnp.int32),
          jnp.zeros(targets.mask.shape, bool), jnp.float32(0.0), jnp.asarray(False))
    _, _, (t, xs, reps, (_, _, pos, clears, codes, acts, es, actives)) = rollout(ship, x0, controller, c0, n_steps, Environment.calm(), dt,
                                                                       ideal, record=True, record_controller=True)
    return t, xs, pos, clears, codes, acts, es, actives


def _compliance(code: int, psi_dev_deg: np.ndarray, acting: np.ndarray, before_cpa: np.ndarray) -> tuple[str, bool]:
    """The own ship's action and whether it complied, from its heading deviation from the path's
    course (deg, + = starboard) up to the CPA."""
    dev = psi_dev_deg[before_cpa]
    stbd = float(dev.max(initial=0.0))
    port = float(-dev.min(initial=0.0))
    if code in (OVERTAKING, HEAD_ON, CROSSING_GIVE_WAY):  # give way: a clear alteration to starboard (Rule 16, 8), none to port (14, 15)
        action = f"altered {stbd:.0f} deg to starboard" if stbd >= 5.0 else "no clear alteration"
        return action, stbd >= 5.0 and port < 5.0
    if code in (OVERTAKEN, CROSSING_STAND_ON):  # stand on (17): keep course until acting is required, then not to port
        act = acting[before_cpa]
        pre = dev[: int(np.argmax(act))] if np.any(act) else dev
        kept = float(np.abs(pre).max(initial=0.0)) < 5.0
        return ("kept course" if kept else f"deviated {np.abs(pre).max():.0f} deg before Rule 17"), kept and port < 5.0
    return "none required", True


def encounter(targets: list[dict], duration: float = 2400.0, ideal: bool = False, ship: Ship | None = None, speed: float = 4.0,
              dt: float = 0.1, vpm: VPMParams | None = None, colregs: ColregsParams | None = None, length: float = 16000.0,
              poa_horizon: float = POA_HORIZON_S, poa_margin: float = POA_MARGIN_M) -> dict:
    """The own ship from the origin due north along a straight path at ``speed`` m/s, meeting
    ``targets`` (dicts: north, east (m), course_deg, speed (m/s), length, beam (m)).  Returns the
    result metrics (``min_cpa_m`` hull to hull, ``encounters`` with rule, action and ``compliant``,
    ``collided``, ``cross_track_max_m``) and a ``trajectory`` for plotting."""
    ship = Ship.default() if ship is None else ship
    vpm = traffic_vpm() if vpm is None else vpm
    cp = ColregsParams.default(float(ship.vessel.L)) if colregs is None else colregs
    tg = Targets.from_lists(targets)
    path = make_path(straight_path((0.0, 0.0), 0.0, length))
    n = int(round(duration / dt))
    x0 = PlantState.initial(0.0, 0.0, 0.0, speed)
    out = jax.device_get(_rollout(ship, path, LOSParams.thesis(ship), LowLevelGains.thesis(ship), vpm, cp, tg, x0,
                                  jnp.float32(speed), n, jnp.float32(dt), ideal, jnp.float32(poa_horizon), jnp.float32(poa_margin)))
    t, xs, pos, clears, codes, acts, es, actives = out
    eta = np.asarray(xs.eta, float)
    clears = np.asarray(clears, float)[:, : len(targets)]
    codes = np.asarray(codes)[:, : len(targets)]
    acts = np.asarray(acts)[:, : len(targets)]
    finite = bool(np.all(np.isfinite(eta)))
    psi_dev = np.degrees(np.arctan2(np.sin(eta[:, 2]), np.cos(eta[:, 2])))
    encs = []
    for j, spec in enumerate(targets):
        k_cpa = int(np.argmin(clears[:, j]))
        seen = codes[: k_cpa + 1, j] != SAFE
        code = int(codes[: k_cpa + 1, j][seen][0]) if np.any(seen) else SAFE
        before = np.arange(len(t)) <= k_cpa
        action, ok = _compliance(code, psi_dev, acts[:, j], before)
        encs.append({"target": j, "rule": ENCOUNTERS[code], "cpa_m": float(clears[k_cpa, j]), "t_cpa_s": float(t[k_cpa]),
                     "own_action": action, "compliant": bool(ok)})
    min_cpa = float(clears.min()) if finite else None
    return {
        "status": "diverged" if not finite else ("collided" if min_cpa <= 0.0 else "passed"),
        "collided": (min_cpa <= 0.0) if finite else None,
        "min_cpa_m": min_cpa,
        "encounters": encs,
        "compliant": all(e["compliant"] for e in encs),
        "cross_track_max_m": float(np.max(np.abs(es))) if finite else None,
        "vpm_active_s": float(np.sum(np.asarray(actives)) * dt),
        "duration_s": float(duration),
        "thrust_allocation": not ideal,
        "trajectory": {"t": np.asarray(t), "eta": eta, "targets": np.asarray(pos)[:, : len(targets)],
                       "target_course": np.radians([s["course_deg"] for s in targets]),
                       "target_size": np.array([[s["length"], s["beam"]] for s in targets]), "clearance": clears,
                       "codes": codes, "acting": acts, "vpm_active": np.asarray(actives)},
    }


def head_on(distance: float = 6000.0, offset: float = 0.0, speed: float = 4.0, length: float = 200.0, beam: float = 30.0) -> list[dict]:
    """A target on the reciprocal course ``distance`` m ahead, ``offset`` m to starboard."""
    return [dict(north=distance, east=offset, course_deg=180.0, speed=speed, length=length, beam=beam)]


def crossing(from_deg: float, t_meet: float = 900.0, own_speed: float = 4.0, speed: float = 4.0, length: float = 200.0,
             beam: float = 30.0) -> list[dict]:
    """A target that would meet the own ship's track point at t_meet s, arriving from the
    bearing ``from_deg`` (deg, + = starboard) relative to the own course (north)."""
    meet = np.array([own_speed * t_meet, 0.0])
    b = math.radians(from_deg)
    start = meet + speed * t_meet * np.array([math.cos(b), math.sin(b)])
    course = (math.degrees(b) + 180.0) % 360.0
    return [dict(north=float(start[0]), east=float(start[1]), course_deg=course, speed=speed, length=length, beam=beam)]


ENCOUNTER_CASES = {
    "head-on": head_on(6000.0, 50.0),
    "crossing-starboard": crossing(90.0),
    "crossing-starboard-45": crossing(45.0),
    "crossing-port": crossing(-90.0),
    "crossing-port-45": crossing(-45.0),
    "overtaking": [dict(north=1500.0, east=30.0, course_deg=0.0, speed=2.0, length=200.0, beam=30.0)],
}
