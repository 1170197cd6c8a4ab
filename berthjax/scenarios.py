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

from .dp import DPGains, dp_control
from .environment import Environment
from .reference_model import RefModelParams, ref_model_init, ref_model_matrices, ref_model_step
from .simulate import PlantState, Ship, rollout

__all__ = ["SCENARIOS", "run_scenario", "dp_step", "BERTH_TOLERANCE"]

# "berthed": within 0.5 m and 0.5° of the final pose and slower than 0.05 m/s (and 0.05°/s), and staying so.
BERTH_TOLERANCE = {"position_m": 0.5, "heading_deg": 0.5, "speed_m_s": 0.05, "yaw_rate_deg_s": 0.05}


@partial(jax.jit, static_argnames=("n_steps", "ideal"))
def _dp_rollout(ship: Ship, gains: DPGains, refp: RefModelParams, target, env: Environment, n_steps: int, dt, ideal: bool):
    mats = ref_model_matrices(refp, dt)
    x0 = PlantState.initial()

    def controller(t, x, c, rep):
        ref, z = c
        ref = ref_model_step(refp, ref, target, dt, mats)
        tau, z = dp_control(gains, x.eta, x.nu, ref, z, rep.scale < 1.0, dt)
        return tau, (ref, z)

    c0 = (ref_model_init(x0.eta), jnp.zeros(3))
    _, _, (t, xs, reps, (refs, _)) = rollout(ship, x0, controller, c0, n_steps, env, dt, ideal, record=True, record_controller=True)
    return t, xs, reps, refs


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


def _turning_circle(ideal: bool) -> dict:
    from .manoeuvres import turning_circle

    return dict(turning_circle(ideal=ideal))


SCENARIOS: dict[str, tuple[str, Callable[[bool], dict]]] = {
    "turning-circle": ("seed §8.2.2: maximum yaw moment at 4 m/s, speed held; reports turning_radius_m (seed: ~1500 m)",
                       _turning_circle),
    "dp-step-100m-10deg": ("thesis §8.4: DP from rest, 100 m sway step and 10° heading step (reference model, PID)",
                           lambda ideal: dp_step(ideal=ideal, heading_step_deg=10.0)),
    "dp-step-100m-0deg": ("thesis §8.4 (Fig. 8.19): DP, 100 m sway step at constant heading",
                          lambda ideal: dp_step(ideal=ideal, heading_step_deg=0.0)),
}


def run_scenario(name: str, ideal: bool = False) -> dict:
    if name not in SCENARIOS:
        raise KeyError(name)
    res = SCENARIOS[name][1](ideal)
    res["scenario"] = name
    return res
