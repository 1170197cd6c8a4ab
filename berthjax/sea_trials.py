"""Sea trials that record a manoeuvring log: the data a user should record to identify the ship.

Each trial is a closed loop run by the ship's control system at the log rate (1 Hz by default):
at every sample the controller sees the ship's state, commands τ, and the ship's *nominal*
thrust allocation (:func:`berthjax.allocation.allocate` on the thrusters the operator believes
in) turns it into set-points, held until the next sample (what the console logs).  The plant is
a hidden "true" ship (:func:`berthjax.ship_parameters.apply` of a θ, or any
:class:`~berthjax.simulate.Ship`), stepped at dt = 0.1 s by
:func:`berthjax.simulate.step_setpoints` in the true current and wind.  The log holds the true
state with sensor noise (:class:`SensorNoise`), the exact set-points, and the actuators'
feedback with noise.

Trials (durations are defaults):

* ``turning-circle`` — 4 m/s, the surge PI of Table 8.1 holding speed, the largest yaw moment the
  allocation delivers (the seed's §8.2.2 calibration turn), 1800 s;
* ``zig-zag`` — 4 m/s, the same yaw moment reversed whenever the heading passes ±20° of the
  initial heading (a 20°/20° zig-zag with the azimuths), 1800 s;
* ``crash-stop`` — 4 m/s for 60 s, then full astern (tanh of the speed, so the ship stops and
  stays), heading held by a PD, 1800 s;
* ``dp-box`` — from rest, DP (reference model 7.1 and the PID 7.5 with the tuned gains) around a
  100 m box with a 30° heading change on the second and third legs, 1800 s;
* ``sway-step`` — from rest, DP 100 m to starboard and back (the thesis's berthing sway), 1800 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ._xp import wrap_angle
from .allocation import allocate, max_yaw_moment, pseudo_inverse
from .dp import DPGains, dp_control
from .environment import Environment
from .reference_model import RefModelParams, ref_model_init, ref_model_matrices, ref_model_step
from .ship_parameters import TRIALS
from .shiplog import ManoeuvreLog
from .simulate import PlantState, Ship, step_setpoints
from .thrusters import ThrusterState
from .vessel import damping_force

__all__ = ["TRIALS", "SensorNoise", "record", "TrialTruth"]

KP_SURGE, KI_SURGE = 2.0e6, 0.01  # thesis Table 8.1 (surge PI)
SPEED = 4.0  # m/s, the seed's cruise speed
ZIGZAG_DEG = 20.0
BOX_SIDE, SWAY_STEP = 100.0, 100.0  # m


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the logged channels' white noise: position (m, each of N and E),
    heading (deg), speed log (m/s, u and v), gyro (deg/s), azimuth angle feedback (deg) and thrust
    feedback (fraction of the value).  Set-points are logged exactly (the console knows them)."""

    position: float = 0.5
    heading_deg: float = 0.2
    speed: float = 0.05
    yaw_rate_deg_s: float = 0.02
    alpha_deg: float = 0.5
    thrust_frac: float = 0.02

    @classmethod
    def none(cls) -> "SensorNoise":
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TrialTruth:
    """The hidden ship: its plant, the thrust efficiencies (3,) that scale the set-points it is
    sent, and the current [V_N, V_E] (m/s) it sails in."""

    ship: Ship
    cmd_scale: tuple = (1.0, 1.0, 1.0)
    current: tuple = (0.0, 0.0)


def _surge_pi(u, integ, dt):
    e = SPEED - u
    return KP_SURGE * (e + KI_SURGE * integ), integ + e * dt


def _law(trial: str, nominal: Ship, x0: PlantState, dt_c: float, duration: float):
    """(init_state, law(k, x, c) -> (tau, c)) of one trial on the nominal ship's model."""
    P = pseudo_inverse(nominal.thrusters)
    thr = nominal.thrusters
    psi0 = x0.eta[2]
    if trial in ("turning-circle", "zig-zag", "crash-stop"):
        integ0 = damping_force(nominal.vessel, x0.nu)[0] / (KP_SURGE * KI_SURGE)
    if trial == "turning-circle":
        def law(k, x, c):
            X, integ = _surge_pi(x.nu[0], c, dt_c)
            return jnp.stack([X, jnp.zeros_like(X), max_yaw_moment(thr, X, x.nu[0], P)]), integ
        return integ0, law
    if trial == "zig-zag":
        lim = math.radians(ZIGZAG_DEG)

        def law(k, x, c):
            integ, sign = c
            X, integ = _surge_pi(x.nu[0], integ, dt_c)
            dev = wrap_angle(x.eta[2] - psi0)
            sign = jnp.where((sign > 0) & (dev > lim), -1.0, jnp.where((sign < 0) & (dev < -lim), 1.0, sign))
            return jnp.stack([X, jnp.zeros_like(X), sign * max_yaw_moment(thr, X, x.nu[0], P)]), (integ, sign)
        return (integ0, jnp.ones(())), law
    if trial == "crash-stop":
        M = nominal.vessel
        kp_psi = (M.Iz + M.A66) * 0.05**2
        kd_psi = 2.0 * (M.Iz + M.A66) * 0.05
        kv = 0.1 * (M.m + M.A22)
        full_astern = thr.az_rev[0] + thr.az_rev[1]

        def law(k, x, c):
            X_pi, integ = _surge_pi(x.nu[0], c, dt_c)
            X = jnp.where(k * dt_c < 60.0, X_pi, -full_astern * jnp.tanh(x.nu[0] / 0.3))
            N = -kp_psi * wrap_angle(x.eta[2] - psi0) - kd_psi * x.nu[2]
            return jnp.stack([X, -kv * x.nu[1], N]), integ
        return integ0, law
    # DP trials: a schedule of set-points relative to the start pose, held for equal legs
    c0, s0 = jnp.cos(psi0), jnp.sin(psi0)

    def pose(fwd, stbd, dpsi):
        return jnp.stack([x0.eta[0] + c0 * fwd - s0 * stbd, x0.eta[1] + s0 * fwd + c0 * stbd, psi0 + math.radians(dpsi)])

    if trial == "dp-box":
        targets = jnp.stack([pose(BOX_SIDE, 0, 0), pose(BOX_SIDE, BOX_SIDE, 30), pose(0, BOX_SIDE, 30), pose(0, 0, 0)])
    elif trial == "sway-step":
        targets = jnp.stack([pose(0, SWAY_STEP, 0), pose(0, 0, 0)])
    else:
        raise ValueError(f"unknown sea trial {trial!r} (known: {', '.join(TRIALS)})")
    gains, refp = DPGains.tuned_with_ta(), RefModelParams.tuned()
    mats = ref_model_matrices(refp, dt_c)
    leg = duration / targets.shape[0]

    def law(k, x, c):
        ref, z, saturated = c
        target = targets[jnp.minimum((k * dt_c / leg).astype(jnp.int32), targets.shape[0] - 1)]
        ref = ref_model_step(refp, ref, target, dt_c, mats)
        tau, z = dp_control(gains, x.eta, x.nu, ref, z, saturated, dt_c)
        return tau, (ref, z, saturated)
    return (ref_model_init(x0.eta), jnp.zeros(3), jnp.zeros((), bool)), law


@partial(jax.jit, static_argnames=("trial", "n_samples", "n_sub", "dt_c", "duration"))
def _run(trial, nominal: Ship, truth_ship: Ship, cmd_scale, env: Environment, x0: PlantState, n_samples: int, n_sub: int,
         dt_c: float, duration: float):
    c0, law = _law(trial, nominal, x0, dt_c, duration)
    P = pseudo_inverse(nominal.thrusters)
    # the actuators start where the first set-points put them (a steady start)
    tau0, _ = law(jnp.zeros((), jnp.int32), x0, c0)
    al0 = allocate(nominal.thrusters, tau0, x0.nu[0], x0.thr, P, nominal.allocation)
    t = truth_ship.thrusters
    lo = jnp.concatenate([-t.az_rev, -t.tun_max[None]])
    hi = jnp.concatenate([t.az_max, t.tun_max[None]])
    x0 = x0.replace(thr=ThrusterState(al0.alpha_c, jnp.clip(al0.thrust_c * cmd_scale, lo, hi)))
    dt = dt_c / n_sub

    def sample(carry, k):
        x, c = carry
        tau, c_new = law(k, x, c)
        al = allocate(nominal.thrusters, tau, x.nu[0], x.thr, P, nominal.allocation)
        if trial in ("dp-box", "sway-step"):  # the DP integrator freezes while the allocation saturates
            c_new = (c_new[0], c_new[1], al.scale < 1.0)

        def sub(xs, _):
            return step_setpoints(truth_ship, xs, al.alpha_c, al.thrust_c * cmd_scale, env, dt)[0], None

        x_next, _ = jax.lax.scan(sub, x, None, length=n_sub)
        return (x_next, c_new), (x.eta, x.nu, x.thr.alpha, x.thr.thrust, al.alpha_c, al.thrust_c)

    _, rec = jax.lax.scan(sample, (x0, c0), jnp.arange(n_samples))
    return rec


def record(trial: str, truth: TrialTruth | None = None, nominal: Ship | None = None, *, duration: float = 1800.0,
           log_dt: float = 1.0, dt: float = 0.1, heading_deg: float = 0.0, wind_speed: float = 0.0,
           wind_from_deg: float = 0.0, noise: SensorNoise = SensorNoise(), seed: int = 0) -> ManoeuvreLog:
    """Run one sea trial on the hidden ``truth`` (default: the nominal ship, calm water) under the
    ``nominal`` ship's control system (default :meth:`Ship.default`) and return its log.

    ``duration`` (s) and ``log_dt`` (s, the control and log period; a multiple of ``dt``) set the
    samples; ``noise`` and ``seed`` the sensor noise.  Pure numpy out (write it with
    :func:`berthjax.shiplog.write_log`)."""
    if trial not in TRIALS:
        raise ValueError(f"unknown sea trial {trial!r} (known: {', '.join(TRIALS)})")
    nominal = Ship.default() if nominal is None else nominal
    truth = TrialTruth(nominal) if truth is None else truth
    n_sub = int(round(log_dt / dt))
    if n_sub < 1 or abs(n_sub * dt - log_dt) > 1e-9 * log_dt:
        raise ValueError(f"sea trial: log_dt = {log_dt} s must be a whole multiple of dt = {dt} s")
    if not (math.isfinite(duration) and 10 * log_dt <= duration <= 86400.0):
        raise ValueError(f"sea trial: duration = {duration} s must lie in [{10 * log_dt:g}, 86400] s")
    n = int(round(duration / log_dt))
    cn, ce = (float(v) for v in truth.current)
    env = Environment(jnp.asarray(math.hypot(cn, ce), jnp.float32), jnp.asarray(math.atan2(ce, cn), jnp.float32),
                      jnp.asarray(float(wind_speed), jnp.float32), jnp.asarray(math.radians(wind_from_deg) + math.pi, jnp.float32))
    speed = 0.0 if trial in ("dp-box", "sway-step") else SPEED
    x0 = PlantState.initial(heading=math.radians(heading_deg), speed=speed)
    eta, nu, alpha, thrust, alpha_c, thrust_c = (np.asarray(a, dtype=np.float64) for a in jax.device_get(
        _run(trial, nominal, truth.ship, jnp.asarray(truth.cmd_scale, jnp.float32), env, x0, n, n_sub, float(log_dt),
             float(duration))))
    if not (np.isfinite(eta).all() and np.isfinite(nu).all()):
        raise ValueError(f"sea trial {trial}: the simulated ship diverged (check the true ship's parameters)")
    rng = np.random.default_rng([seed, TRIALS.index(trial)])  # one seed, independent noise per trial
    g = lambda shape, s: rng.normal(0.0, s, shape) if s > 0 else np.zeros(shape)  # noqa: E731
    eta_m = eta + np.column_stack([g(n, noise.position), g(n, noise.position), g(n, math.radians(noise.heading_deg))])
    nu_m = nu + np.column_stack([g(n, noise.speed), g(n, noise.speed), g(n, math.radians(noise.yaw_rate_deg_s))])
    # feedback reads the delivered thrust back in set-point units (÷ efficiency), with noise
    fb_thrust = thrust / np.asarray(truth.cmd_scale, dtype=float) * (1.0 + g((n, 3), noise.thrust_frac))
    fb_alpha = alpha + g((n, 2), math.radians(noise.alpha_deg))
    t = np.arange(n) * log_dt
    ws = np.full(n, float(wind_speed)) if wind_speed > 0 else None
    wt = np.full(n, math.radians(wind_from_deg) + math.pi) if wind_speed > 0 else None
    return ManoeuvreLog(t=t, eta=eta_m, nu=nu_m, cmd_alpha=alpha_c, cmd_thrust=thrust_c, fb_alpha=fb_alpha,
                        fb_thrust=fb_thrust, wind_speed=ws, wind_towards=wt, name=trial,
                        meta={"manoeuvre": trial, "generator": "berthjax.sea_trials", "seed": seed})
