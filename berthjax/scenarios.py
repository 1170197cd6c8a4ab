"""Built-in scenarios: a registry of name → (one-line description, runner).

Each runner takes ``ideal`` (True = the thesis's "without TA") and returns a
dict of result metrics (missing numbers are None, never a fake 0) plus a
``trajectory`` entry for plotting.

* ``turning-circle`` — seed §8.2.2, see :mod:`berthjax.manoeuvres`.
* ``dp-step-100m-10deg`` / ``dp-step-100m-0deg`` — thesis §8.4: from rest,
  a 100 m step in positive sway (east, the ship heading north) and a 10° / 0°
  clockwise heading step, through the third-order reference model (Table 8.5)
  and the nonlinear PID (Table 8.4 gains with TA, Table 8.3 without).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .control import run
from .dp import DPGains, DPTrackingParams, dp_tracking
from .environment import Environment
from .reference_model import RefModelParams
from .simulate import PlantState, Ship

__all__ = ["SCENARIOS", "run_scenario", "dp_step", "BERTH_TOLERANCE"]

# "berthed": within 0.5 m and 0.5° of the final pose and slower than 0.05 m/s (and 0.05°/s), and staying so.
BERTH_TOLERANCE = {"position_m": 0.5, "heading_deg": 0.5, "speed_m_s": 0.05, "yaw_rate_deg_s": 0.05}


@partial(jax.jit, static_argnames=("n_steps", "ideal"))
def _dp_rollout(ship: Ship, gains: DPGains, refp: RefModelParams, target, env: Environment, n_steps: int, dt, ideal: bool):
    res = run(ship, dp_tracking(target, dt), DPTrackingParams(gains, refp), PlantState.initial(), n_steps, env, dt, ideal)
    t, xs, reps, info = res.trajectory
    return t, xs, reps, info["ref"]


def dp_step(ship: Ship | None = None, ideal: bool = False, sway: float = 100.0, heading_step_deg: float = 10.0,
            duration: float = 1200.0, dt: float = 0.1, gains: DPGains | None = None, ref_params: RefModelParams | None = None,
            env: Environment | None = None) -> dict:
    """The thesis's DP berthing test (§8.4) and its metrics."""
    ship = Ship.default() if ship is None else ship
    gains = (DPGains.thesis_without_ta() if ideal else DPGains.thesis_with_ta()) if gains is None else gains
    refp = RefModelParams.thesis() if ref_params is None else ref_params
    env = Environment.calm() if env is None else env
    target = jnp.array([0.0, sway, math.radians(heading_step_deg)], jnp.float32)
    n = int(round(duration / dt))
    t, xs, reps, refs = jax.device_get(_dp_rollout(ship, gains, refp, target, env, n, jnp.float32(dt), ideal))
    eta, nu = np.asarray(xs.eta, float), np.asarray(xs.nu, float)
    finite = bool(np.all(np.isfinite(eta)) and np.all(np.isfinite(nu)))
    tgt = np.asarray(target, float)
    pos_err = np.hypot(eta[:, 0] - tgt[0], eta[:, 1] - tgt[1])
    head_err = np.degrees(np.abs((eta[:, 2] - tgt[2] + np.pi) % (2 * np.pi) - np.pi))
    speed = np.hypot(nu[:, 0], nu[:, 1])
    dev = np.degrees(np.abs((eta[:, 2] - np.asarray(refs.eta_d)[:, 2] + np.pi) % (2 * np.pi) - np.pi))
    ok = ((pos_err <= BERTH_TOLERANCE["position_m"]) & (head_err <= BERTH_TOLERANCE["heading_deg"])
          & (speed <= BERTH_TOLERANCE["speed_m_s"]) & (np.degrees(np.abs(nu[:, 2])) <= BERTH_TOLERANCE["yaw_rate_deg_s"]))
    # berthed at the first time after which the tolerances hold to the end
    bad = np.where(~ok)[0]
    k_berth = 0 if len(bad) == 0 else int(bad[-1]) + 1
    berthed = finite and k_berth < len(ok)
    near = pos_err <= 5.0
    # bow/stern distance to the final quay line (parallel to the final heading, through the target)
    L = float(ship.vessel.L)
    res = {
        "status": "diverged" if not finite else ("berthed" if berthed else "timeout"),
        "collided": None,
        "duration_s": float(duration),
        "max_heading_deviation_deg": float(dev.max()) if finite else None,
        "berth_position_error_m": float(pos_err[-1]) if finite else None,
        "berth_heading_error_deg": float(head_err[-1]) if finite else None,
        "time_to_berth_s": float(t[k_berth]) if berthed else None,
        "max_lateral_speed_near_berth_m_s": float(np.abs(nu[near, 1]).max()) if finite and near.any() else None,
        "max_bow_stern_offset_m": float(0.5 * L * np.sin(np.radians(dev.max()))) if finite else None,
        "thrust_allocation": not ideal,
        "max_saturation": float(1.0 - np.asarray(reps.scale).min()),
    }
    res["trajectory"] = {"t": t, "eta": eta, "nu": nu, "eta_d": np.asarray(refs.eta_d), "tau_cmd": np.asarray(reps.tau_cmd),
                         "tau": np.asarray(reps.tau), "alpha": np.asarray(xs.thr.alpha), "thrust": np.asarray(xs.thr.thrust),
                         "target": tgt}
    return res


@partial(jax.jit, static_argnames=("n_steps", "ideal", "window", "law"))
def _pf_rollout(ship: Ship, path, los, ll, x0: PlantState, u_d, env: Environment, n_steps: int, dt, ideal: bool, window: int = 32,
                law: str = "thesis"):
    from .path_following import PathFollowingParams, path_following

    res = run(ship, path_following(path, u_d, ship.vessel, dt, window, law), PathFollowingParams(los, ll), x0, n_steps, env, dt,
              ideal)
    t, xs, reps, info = res.trajectory
    return t, xs, reps, info["e"], info["s"]


def path_following(points_ne, start: tuple[float, float, float], duration: float, ideal: bool = False, ship: Ship | None = None,
                   speed: float = 4.0, dt: float = 0.1, los=None, gains=None, env: Environment | None = None,
                   steady_from: float | None = None, sigma_m: float = 50.0, law: str = "thesis") -> dict:
    """Follow a path with the LOS kinematic controller + yaw-rate and surge controllers (thesis §8.2).

    ``law``: "thesis" (eq. 5.2 with its linear sideslip model) or "model" (the sideslip
    dynamics from the hull model, :func:`berthjax.guidance.los_yaw_rate_model`).
    """
    if law not in ("thesis", "model"):
        raise ValueError(f"unknown path-following law '{law}' (thesis, model)")
    from .guidance import LOSParams
    from .low_level import LowLevelGains
    from .path import make_path

    ship = Ship.default() if ship is None else ship
    path = make_path(points_ne, sigma_m=sigma_m)
    los = LOSParams.thesis(ship) if los is None else los
    ll = LowLevelGains.thesis(ship) if gains is None else gains
    env = Environment.calm() if env is None else env
    x0 = PlantState.initial(north=start[0], east=start[1], heading=start[2], speed=speed)
    n = int(round(duration / dt))
    t, xs, reps, es, ss = jax.device_get(_pf_rollout(ship, path, los, ll, x0, jnp.float32(speed), env, n, jnp.float32(dt), ideal,
                                                     law=law))
    eta = np.asarray(xs.eta, float)
    finite = bool(np.all(np.isfinite(eta)))
    s_end = float(np.asarray(path.s)[int(path.n_valid) - 1])
    arrived_idx = np.where(np.asarray(ss) >= s_end - 1.0)[0]
    k_end = int(arrived_idx[0]) if len(arrived_idx) else len(t)
    e = np.asarray(es, float)[:k_end]
    res = {
        "status": "diverged" if not finite else ("arrived" if len(arrived_idx) else "timeout"),
        "collided": None,
        "duration_s": float(t[k_end - 1]) if k_end > 0 else 0.0,
        "cross_track_rms_m": float(np.sqrt(np.mean(e**2))) if finite and len(e) else None,
        "cross_track_max_m": float(np.abs(e).max()) if finite and len(e) else None,
        "sum_e2": float(np.sum(e**2)) if finite else None,
        "thrust_allocation": not ideal,
    }
    if steady_from is not None and finite:
        sel = (np.asarray(t)[:k_end] >= steady_from)
        res["cross_track_steady_m"] = float(np.mean(np.abs(e[sel]))) if sel.any() else None
    res["trajectory"] = {"t": t[:k_end], "eta": eta[:k_end], "nu": np.asarray(xs.nu)[:k_end], "e": e,
                         "tau_cmd": np.asarray(reps.tau_cmd)[:k_end], "tau": np.asarray(reps.tau)[:k_end],
                         "alpha": np.asarray(xs.thr.alpha)[:k_end], "thrust": np.asarray(xs.thr.thrust)[:k_end],
                         "path": np.asarray(path.points)[: int(path.n_valid)]}
    return res


def _pf_straight(ideal: bool, los=None) -> dict:
    from .path import straight_path

    return path_following(straight_path((0.0, 0.0), 0.0, 12000.0), (0.0, 500.0, 0.0), 3300.0, ideal, los=los)


def _pf_circle(ideal: bool, los=None) -> dict:
    from .path import circle_path

    # start on the circle's west point heading north, turning to starboard (clockwise on the chart)
    pts = circle_path((0.0, 1500.0), 1500.0, start_angle_deg=270.0, turns=1.25, clockwise=True)
    return path_following(pts, (0.0, 0.0, 0.0), 3000.0, ideal, steady_from=1500.0, los=los)


def rijeka_x10_path() -> tuple[np.ndarray, float, float]:
    """The thesis's §8.2.3 path: the planner's path on the ``rijeka`` map scaled ×10 — (points (n, 2) in
    m, initial heading along it (rad), length (m))."""
    from .maps import load_map
    from .planner import plan

    res = plan(load_map("rijeka"))
    pts = res.path[: int(res.mask.sum())] * 10.0
    heading = math.atan2(pts[5, 1] - pts[0, 1], pts[5, 0] - pts[0, 0])
    return pts, heading, float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


def _pf_planned(ideal: bool, los=None) -> dict:
    pts, heading, length = rijeka_x10_path()
    return path_following(pts, (pts[0, 0], pts[0, 1], heading), length / 4.0 * 1.3, ideal, sigma_m=100.0, los=los)


@partial(jax.jit, static_argnames=("n_steps", "ideal", "clustering"))
def _vpm_rollout(ship: Ship, path, los, ll, vpm, obs, polys, x0: PlantState, u_d, env: Environment, n_steps: int, dt, ideal: bool,
                 clustering: bool):
    from .avoidance import AvoidanceParams, hull_clearance, vpm_avoidance
    from .control import with_info

    ctrl = with_info(vpm_avoidance(path, u_d, ship.vessel, dt, obs, polys, clustering),
                     lambda o: {"clearance": hull_clearance(ship, o.x.eta, obs, polys)})  # against the unmerged obstacles
    params = AvoidanceParams(los, ll, vpm)
    res = run(ship, ctrl, params, x0, n_steps, env, dt, ideal)
    t, xs, reps, info = res.trajectory
    return t, xs, reps, info["e"], info["clearance"], info["active"], info["s"], res.state.circles


def collision_avoidance(points_ne, obstacles, start, duration, ideal=False, clustering=True, ship: Ship | None = None,
                        speed: float = 4.0, dt: float = 0.1, vpm=None, env: Environment | None = None,
                        polygons=None, los=None) -> dict:
    """Path following with the VPM taking over while obstacles are in the local space (thesis §8.3).

    ``obstacles``: list of (north, east, radius) circles and ``polygons``: list of vertex lists
    [[north, east], ...], all unknown to the planner; ``vpm`` / ``los`` default to Tables 8.2 / 8.1.
    """
    from .geometry import Polygons

    polys = Polygons.from_lists(list(polygons or []))
    from .guidance import LOSParams
    from .low_level import LowLevelGains
    from .geometry import Circles
    from .path import make_path
    from .vpm import VPMParams

    ship = Ship.default() if ship is None else ship
    path = make_path(points_ne)
    vpm = VPMParams.thesis() if vpm is None else vpm
    obs = Circles(jnp.asarray([[o[0], o[1]] for o in obstacles], jnp.float32), jnp.asarray([o[2] for o in obstacles], jnp.float32),
                  jnp.ones(len(obstacles), bool))
    env = Environment.calm() if env is None else env
    x0 = PlantState.initial(north=start[0], east=start[1], heading=start[2], speed=speed)
    n = int(round(duration / dt))
    los = LOSParams.thesis(ship) if los is None else los
    out = jax.device_get(_vpm_rollout(ship, path, los, LowLevelGains.thesis(ship), vpm, obs, polys, x0,
                                      jnp.float32(speed), env, n, jnp.float32(dt), ideal, clustering))
    t, xs, reps, es, clears, actives, ss, obs_used = out
    s_end = float(np.asarray(path.s)[int(path.n_valid) - 1])
    arrived = bool(np.any(np.asarray(ss) >= s_end - 1.0))
    eta = np.asarray(xs.eta, float)
    finite = bool(np.all(np.isfinite(eta)))
    clears = np.asarray(clears, float)
    collided = bool(finite and np.any(clears <= 0.0))
    res = {
        "status": "diverged" if not finite else ("collided" if collided else ("arrived" if arrived else "timeout")),
        "collided": collided if finite else None,
        "min_clearance_m": float(np.min(clears)) if finite else None,
        "duration_s": float(duration),
        "cross_track_rms_m": float(np.sqrt(np.mean(np.asarray(es) ** 2))) if finite else None,
        "cross_track_max_m": float(np.max(np.abs(es))) if finite else None,
        "vpm_active_s": float(np.sum(np.asarray(actives)) * dt),
        "thrust_allocation": not ideal,
        "clustering": clustering,
    }
    res["trajectory"] = {"t": t, "eta": eta, "nu": np.asarray(xs.nu), "e": np.asarray(es), "tau_cmd": np.asarray(reps.tau_cmd),
                         "tau": np.asarray(reps.tau), "alpha": np.asarray(xs.thr.alpha), "thrust": np.asarray(xs.thr.thrust),
                         "path": np.asarray(path.points)[: int(path.n_valid)], "obstacles": np.asarray(obstacles, float),
                         "merged": np.column_stack([np.asarray(obs_used.centres), np.asarray(obs_used.radii)])[np.asarray(obs_used.mask)],
                         "polygons": [np.asarray(p, float) for p in (polygons or [])]}
    return res


def _vpm_single(ideal: bool, **kw) -> dict:
    from .path import straight_path

    return collision_avoidance(straight_path((0.0, 0.0), 0.0, 12000.0), [(5000.0, 0.0, 150.0)], (0.0, 0.0, 0.0), 3600.0, ideal, **kw)


def _vpm_cluster(ideal: bool, clustering: bool = True, **kw) -> dict:
    from .path import straight_path

    obstacles = [(5000.0, -140.0, 90.0), (5000.0, 90.0, 90.0), (5180.0, -20.0, 90.0)]  # gaps ~50 m < beam + margins
    return collision_avoidance(straight_path((0.0, 0.0), 0.0, 12000.0), obstacles, (0.0, 0.0, 0.0), 3600.0, ideal, clustering, **kw)


def _vpm_narrow(ideal: bool, **kw) -> dict:
    from .path import straight_path

    obstacles = [(n, side * 320.0, 100.0) for n in np.arange(4000.0, 7001.0, 500.0) for side in (-1.0, 1.0)]
    return collision_avoidance(straight_path((0.0, 0.0), 0.0, 12000.0), obstacles, (0.0, 0.0, 0.0), 3600.0, ideal, **kw)


def _vpm_planned(ideal: bool, **kw) -> dict:
    pts, heading, _ = rijeka_x10_path()
    n = len(pts)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    obstacles = []
    for frac, rad in ((0.3, 120.0), (0.62, 100.0)):
        k = int(np.searchsorted(s, frac * s[-1]))
        obstacles.append((float(pts[k, 0]), float(pts[k, 1]), rad))
    # and a rectangle (the thesis's "big rectangle") across the path further on
    k = int(np.searchsorted(s, 0.45 * s[-1]))
    d = pts[min(k + 5, n - 1)] - pts[k]
    t = d / np.hypot(*d)
    nrm = np.array([-t[1], t[0]])
    c0 = pts[k]
    rect = [list(c0 + 120 * t + 150 * nrm), list(c0 + 120 * t - 150 * nrm), list(c0 - 120 * t - 150 * nrm), list(c0 - 120 * t + 150 * nrm)]
    return collision_avoidance(pts, obstacles, (pts[0, 0], pts[0, 1], heading), s[-1] / 4.0 * 1.6, ideal, polygons=[rect], **kw)


def _encounter(kind: str):
    def run(ideal: bool, **kw) -> dict:
        from .encounter import ENCOUNTER_CASES, encounter

        return encounter(ENCOUNTER_CASES[kind], duration=2400.0, ideal=ideal, **kw)

    return run


def _imazu(case: int):
    def run(ideal: bool, **kw) -> dict:
        from .encounter import encounter
        from .imazu import imazu_case

        return encounter(imazu_case(case), duration=IMAZU_DURATION_S, ideal=ideal, **kw)

    return run


IMAZU_DURATION_S = 2700.0  # the ships meet at 1200 s; the rest lets the own ship pass and return to its path


def _imazu_description(case: int) -> str:
    from .imazu import IMAZU

    ts = ", ".join(f"{c:03.0f}°" + (" slow" if slow else "") for c, slow in IMAZU[case])
    n = len(IMAZU[case])
    return f"traffic: Imazu case {case} ({n} target ship{'s' if n > 1 else ''} on courses {ts}, all converging at 1200 s)"


def _turning_circle(ideal: bool) -> dict:
    from .manoeuvres import turning_circle

    return dict(turning_circle(ideal=ideal))


SCENARIOS: dict[str, tuple[str, Callable[[bool], dict]]] = {
    "turning-circle": ("seed §8.2.2: maximum yaw moment at 4 m/s, speed held; reports turning_radius_m (seed: ~1500 m)",
                       _turning_circle),
    "pf-straight": ("thesis §8.2.1: path following from 500 m off a straight path at 4 m/s", _pf_straight),
    "pf-circle": ("thesis §8.2.2: path following on a R = 1500 m circle at 4 m/s", _pf_circle),
    "pf-planned": ("thesis §8.2.3: path following on the planner's rijeka path scaled x10", _pf_planned),
    "vpm-single": ("thesis §8.3.1: VPM avoiding a head-on circular obstacle (R = 150 m) on a straight path", _vpm_single),
    "vpm-cluster": ("thesis §8.3.2: VPM and a cluster of three obstacles too close to pass between (merged by clustering)",
                    _vpm_cluster),
    "vpm-narrow": ("thesis §8.3.3: VPM through a 440 m passage between two rows of obstacles", _vpm_narrow),
    "vpm-planned": ("thesis §8.3.4: VPM and unforeseen obstacles on the planner's rijeka path scaled x10", _vpm_planned),
    "encounter-head-on": ("traffic: a 200 m ship on the reciprocal course 6 km ahead, 50 m to starboard (Rule 14)",
                          _encounter("head-on")),
    "encounter-crossing-starboard": ("traffic: a ship crossing from 90° to starboard, meeting at the track in 15 min (Rule 15, give way)",
                                     _encounter("crossing-starboard")),
    "encounter-crossing-starboard-45": ("traffic: a ship crossing from 45° to starboard (Rule 15, give way)",
                                        _encounter("crossing-starboard-45")),
    "encounter-crossing-port": ("traffic: a ship crossing from 90° to port (Rules 15/17, stand on)", _encounter("crossing-port")),
    "encounter-crossing-port-45": ("traffic: a ship crossing from 45° to port (Rules 15/17, stand on)", _encounter("crossing-port-45")),
    "encounter-overtaking": ("traffic: overtaking a 2 m/s ship 1.5 km ahead on the same course (Rule 13)", _encounter("overtaking")),
    "dp-step-100m-10deg": ("thesis §8.4: DP from rest, 100 m sway step and 10° heading step (reference model, PID)",
                           lambda ideal, **kw: dp_step(ideal=ideal, heading_step_deg=10.0, **kw)),
    "dp-step-100m-0deg": ("thesis §8.4 (Fig. 8.19): DP, 100 m sway step at constant heading",
                          lambda ideal, **kw: dp_step(ideal=ideal, heading_step_deg=0.0, **kw)),
}
SCENARIOS.update({f"imazu-{k:02d}": (_imazu_description(k), _imazu(k)) for k in range(1, 23)})

TRAFFIC_PREFIXES = ("encounter-", "imazu-")


GAINS_PREFIXES = ("dp-step", "pf-", "vpm-")
"""The built-ins a gains file (:class:`berthjax.mission.MissionGains`) applies to."""


def accepts_gains(name: str) -> bool:
    """Whether a gains file applies to the built-in ``name`` (the dp-step, pf-* and vpm-* ones)."""
    return name.startswith(GAINS_PREFIXES)


def _gains_kwargs(name: str, gains) -> dict:
    """The parts of a MissionGains a built-in flies: the DP and reference model for dp-step, the LOS
    for pf-*, the LOS and the VPM for vpm-*."""
    if name.startswith("pf-"):
        return {"los": gains.los}
    if name.startswith("vpm-"):
        return {"los": gains.los, "vpm": gains.vpm}
    return {"gains": gains.dp, "ref_params": gains.ref}


def run_scenario(name: str, ideal: bool = False, gains=None, **kwargs) -> dict:
    """Run a built-in scenario; ``gains`` (a :class:`berthjax.mission.MissionGains`, e.g. from a
    gains file) sets what it flies (:func:`accepts_gains`); ``kwargs`` go to its builder (``los=``
    for the pf-* and vpm-* scenarios, ``vpm=`` for the vpm-* ones, ``gains=``/``ref_params=`` for
    dp-step) and win over ``gains``."""
    if name not in SCENARIOS:
        raise KeyError(name)
    if gains is not None:
        if not accepts_gains(name):
            raise ValueError(f"gains apply to mission scenarios and the dp-step, pf-* and vpm-* built-ins, not to '{name}'")
        kwargs = {**_gains_kwargs(name, gains), **kwargs}
    res = SCENARIOS[name][1](ideal, **kwargs)
    res["scenario"] = name
    return res
