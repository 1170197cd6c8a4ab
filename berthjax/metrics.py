"""A mission's metrics from its final state: the one place where berthjax turns a
:class:`~berthjax.mission.MissionState` (and the final plant state) into the numbers it reports.

``berthjax run`` / ``berthjax demo`` (one mission, :func:`result_metrics` → result.json) and
``berthjax montecarlo`` (a batch, :func:`final_metrics` → mc.json's percentiles and worst cases)
compute the same quantities with the same expressions, so a mission scores the same alone and in
a study.

The scan carries the running reductions (``min_clearance``, ``sum_e2``, ``max_abs_e``,
``max_heading_dev``, ``max_v_near_berth``, ``t_enter``, …; :mod:`berthjax.mission.step`); this
module only finishes them on the host (numpy, float64).  A number a mission cannot produce is NaN
here and null in result.json — never a fake 0:

* ``min_clearance_m`` — smallest hull-outline clearance (m) to land, obstacles and traffic; NaN in
  open water with nothing to clear (the world's 10⁶ m padding is not a clearance);
* ``cross_track_rms_m`` / ``cross_track_max_m`` — over the path-following steps (NaN without any);
* ``max_heading_deviation_deg`` — max |ψ − ψ_d| under DP (NaN if DP never took over), and
  ``max_bow_stern_offset_m`` = (L/2)·sin of it;
* ``berth_position_error_m`` / ``berth_heading_error_deg`` — final pose against P_b^f (NaN if the
  state diverged);
* ``time_to_berth_s`` — when the berth tolerances were first met for the dwell (NaN unless berthed);
* ``max_lateral_speed_near_berth_m_s`` — max |v| within 5 m of the berth (NaN: never that close).
"""

from __future__ import annotations

import math

import numpy as np

from . import mission as M
from .replan import stop_reason_text

__all__ = ["final_metrics", "phase_times", "result_metrics", "BATCH_METRICS"]

# the per-sample metrics a Monte-Carlo study keeps (mc.json's percentiles, the worst-case order)
BATCH_METRICS = ("berth_position_error_m", "berth_heading_error_deg", "max_heading_deviation_deg", "min_clearance_m", "time_to_berth_s")

_FAR = 1e5  # clearances and CPAs at or beyond this are the padding of a world with nothing to clear (m)


def _f(a) -> np.ndarray:
    return np.asarray(a, float)


def final_metrics(m, x, berth_final, length: float, duration: float) -> dict[str, np.ndarray]:
    """The metrics of missions from their final mission state ``m`` and plant state ``x`` (numpy or
    JAX arrays, any leading batch shape, e.g. () for one mission or (n,) for a study).

    ``berth_final``: P_b^f = [N, E, ψ] (m, m, rad); ``length``: the own ship's L (m); ``duration``:
    the simulated horizon (s), the end time of a mission still running.  Returns float64 arrays of
    the batch shape (NaN where a mission cannot produce the number; ``status`` int, ``collided`` and
    ``dp_on`` bool)."""
    status = np.asarray(m.status).astype(np.int64)
    eta = _f(x.eta)
    finite = np.all(np.isfinite(eta), axis=-1)
    b = [float(v) for v in np.asarray(berth_final, float)[:3]]
    n_f = np.asarray(m.n_follow).astype(np.int64)
    dp_on = np.asarray(m.dp_on).astype(bool)
    dev = _f(m.max_heading_dev)
    t_end = _f(m.t_end)
    min_c = _f(m.min_clearance)
    v_near = _f(m.max_v_near_berth)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {
            "status": status,
            "collided": status == M.COLLIDED,
            "dp_on": dp_on,
            "min_clearance_m": np.where(min_c < _FAR, min_c, np.nan),
            "duration_s": np.where(t_end >= 0, t_end, float(duration)),
            "cross_track_rms_m": np.where(n_f > 0, np.sqrt(_f(m.sum_e2) / np.maximum(n_f, 1)), np.nan),
            "cross_track_max_m": np.where(n_f > 0, _f(m.max_abs_e), np.nan),
            "max_heading_deviation_deg": np.where(dp_on, np.degrees(dev), np.nan),
            "max_bow_stern_offset_m": np.where(dp_on, 0.5 * float(length) * np.sin(dev), np.nan),
            "berth_position_error_m": np.where(finite, np.hypot(eta[..., 0] - b[0], eta[..., 1] - b[1]), np.nan),
            "berth_heading_error_deg": np.where(finite, np.degrees(np.abs((eta[..., 2] - b[2] + math.pi) % (2 * math.pi) - math.pi)), np.nan),
            "time_to_berth_s": np.where(status == M.BERTHED, _f(m.t_berth), np.nan),
            "max_lateral_speed_near_berth_m_s": np.where(v_near >= 0, v_near, np.nan),
            "sailed_m": _f(m.sailed),
        }
    if m.traffic is not None:
        cpa = _f(m.traffic.min_cpa)
        out["min_cpa_m"] = np.where(cpa < _FAR, cpa, np.nan)
    return out


def phase_times(m, duration: float) -> dict[str, float | None]:
    """Seconds one mission spent in transit, approach and berth (None: never entered), from the
    phase entry times ``m.t_enter`` (4,) and the end time."""
    t_end = float(m.t_end) if float(m.t_end) >= 0 else float(duration)
    te = np.asarray(m.t_enter, float)
    out = {}
    for i, ph in enumerate(M.PHASES[:3]):
        if te[i] < 0:
            out[ph] = None
            continue
        later = [te[j] for j in range(i + 1, 4) if te[j] >= 0]
        out[ph] = float((min(later) if later else t_end) - te[i])
    return out


def _value(a):
    """A 0-d metric as result.json holds it: a Python float, or None for NaN."""
    v = float(a)
    return None if math.isnan(v) else v


def result_metrics(prep, m, x, duration: float) -> dict:
    """result.json's metrics of one mission (a :class:`berthjax.runner.Prepared`, its final mission
    and plant states unbatched, the simulated horizon in s): :func:`final_metrics`, the phase times,
    what "berthed" meant in this run, and what the scenario held."""
    f = final_metrics(m, x, prep.berth_final, float(prep.ship.vessel.L), duration)
    status = int(f["status"])
    p = prep.params
    return {
        "scenario": prep.spec.name,
        "status": M.outcome(status),
        "collided": bool(f["collided"]),
        **{k: _value(f[k]) for k in ("min_clearance_m", "duration_s", "cross_track_rms_m", "cross_track_max_m", "max_heading_deviation_deg",
                                     "max_bow_stern_offset_m", "berth_position_error_m", "berth_heading_error_deg", "time_to_berth_s",
                                     "max_lateral_speed_near_berth_m_s")},
        # what "berthed" meant in this run (MissionParams; a scenario's [mission] table can tighten it)
        "berth_tolerance": {k: float(f"{v:.6g}") for k, v in (
            ("position_m", float(p.berth_position)), ("heading_deg", math.degrees(float(p.berth_heading))),
            ("speed_m_s", float(p.berth_speed)), ("yaw_rate_deg_s", math.degrees(float(p.berth_yaw_rate))),
            ("dwell_s", float(p.berth_dwell)))},
        "turning_radius_m": None,
        "phase_times_s": phase_times(m, duration),
        "path_length_m": float(np.sum(np.hypot(*np.diff(prep.plan_points, axis=0).T))),
        "sailed_m": float(f["sailed_m"]),
        "vpm_active_s": float(int(m.vpm_steps) * prep.spec.dt),
        "berth_gap_m": prep.berth_gap if math.isfinite(prep.berth_gap) and prep.berth_gap < _FAR else None,
        "plan_s": prep.plan_seconds,
        "environment": dict(prep.spec.environment),
        "obstacles": len(prep.spec.circles) + len(prep.spec.polygons),
        "traffic": len(prep.spec.traffic),
        "stop_reason": _stop_reason(m, prep) if status == M.STOPPED else None,
        "min_cpa_m": _value(f["min_cpa_m"]) if "min_cpa_m" in f else None,
    }


def _stop_reason(m, prep) -> str:
    return stop_reason_text(int(m.stop_reason), int(m.stop_obstacle), int(np.asarray(prep.world.circles.mask).shape[-1]))
