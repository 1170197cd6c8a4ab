"""Standard manoeuvres of the plant: the seed's turning circle.

The seed's calibration fact (thesis §8.2.2): at 4 m/s, asking the thrust
allocation for an unbounded yaw moment while a speed controller holds 4 m/s,
the ship turns on a circle of radius ≈ 1500 m.  Here the "unbounded" demand is
made explicit: each step commands τ = [X_PI, 0, N_max(X_PI, u)], where N_max is
the largest yaw moment the allocation delivers together with X_PI and Y = 0
(:func:`berthjax.allocation.max_yaw_moment`).  With ideal actuators the same
τ is produced instantly; with thrust allocation it goes through slew limits
and lags, so both reach the same steady turn.

A ship whose allocation redistributes (``Ship.allocation = "redistribute"``) is asked for more
yaw moment than its thrusters have (twice the sum of each thruster's capacity times its lever
arm); its allocation keeps X and gives the largest N the others can add once the tunnel
saturates — the azimuths' side force — so its circle is its own (276 m at 4 m/s for the seed's
ship against 1515 m with the scaling allocation: ``experiments/turning_capability.py``).

The surge controller is the thesis's PI (eq. 3.9) acting on force,
X = K_p^s((u_d − u) + K_i^s ∫(u_d − u) dt), with Table 8.1's gains
K_p^s = 2·10⁶, K_i^s = 0.01.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .allocation import max_yaw_moment, pseudo_inverse
from .environment import Environment
from .simulate import PlantState, Ship, rollout

__all__ = ["turning_circle", "fit_circle", "TurningCircleResult"]

KP_SURGE = 2.0e6  # thesis Table 8.1, K_p^s
KI_SURGE = 0.01  # thesis Table 8.1, K_i^s


def fit_circle(north: np.ndarray, east: np.ndarray) -> tuple[float, float, float]:
    """Least-squares (Kåsa) circle through points; returns (centre_n, centre_e, radius) in m."""
    A = np.column_stack([2 * north, 2 * east, np.ones_like(north)])
    b = north**2 + east**2
    (cn, ce, c), *_ = np.linalg.lstsq(A, b, rcond=None)
    return float(cn), float(ce), float(math.sqrt(c + cn**2 + ce**2))


@partial(jax.jit, static_argnames=("n_steps", "ideal", "turn_starboard"))
def _turn(ship: Ship, env: Environment, speed, n_steps: int, dt, ideal: bool, turn_starboard: bool):
    sign = 1.0 if turn_starboard else -1.0
    P = pseudo_inverse(ship.thrusters)  # once, outside the scan
    thr = ship.thrusters
    N_ASK = 2.0 * (jnp.sum(thr.az_max * jnp.abs(thr.az_x)) + thr.tun_max * jnp.abs(thr.tun_x))  # beyond any layout's reach

    def controller(t, x, integ, rep):
        e = speed - x.nu[0]
        X = KP_SURGE * (e + KI_SURGE * integ)
        if ship.allocation == "scale":  # the largest N the scaling allocation gives unscaled (X held)
            N = sign * max_yaw_moment(ship.thrusters, X, x.nu[0], P)
        else:  # a redistributing allocation gives what the thrusters can: ask for more than they have
            N = sign * N_ASK * jnp.ones_like(X)
        return jnp.stack([X, jnp.zeros_like(X), N]), integ + e * dt

    x0 = PlantState.initial(speed=speed)
    # Start the integrator at the steady-state resistance so the speed holds from t = 0.
    from .vessel import damping_force

    X0 = damping_force(ship.vessel, x0.nu)[0]
    integ0 = X0 / (KP_SURGE * KI_SURGE)
    _, _, (t, xs, reps) = rollout(ship, x0, controller, integ0, n_steps, env, dt, ideal, record=True)
    return t, xs.eta, xs.nu, reps.tau


class TurningCircleResult(dict):
    """A dict of the turning-circle metrics plus the trajectory arrays (key ``trajectory``)."""


def turning_circle(
    ship: Ship | None = None,
    ideal: bool = False,
    speed: float = 4.0,
    duration: float = 4000.0,
    dt: float = 0.1,
    env: Environment | None = None,
    turn_starboard: bool = True,
) -> TurningCircleResult:
    """Run the seed's turning circle and measure it.

    The radius is a least-squares circle fit to the last half of the run (the
    steady turn; one revolution takes ~40 min at R = 1500 m); also returned:
    the steady yaw rate and U/|r|, drift angle, speed and yaw moment.
    """
    ship = Ship.default() if ship is None else ship
    env = Environment.calm() if env is None else env
    n_steps = int(round(duration / dt))
    t, eta, nu, tau = jax.device_get(_turn(ship, env, jnp.float32(speed), n_steps, jnp.float32(dt), ideal, turn_starboard))
    tail = slice(n_steps // 2, None)
    finite = bool(np.all(np.isfinite(eta)) and np.all(np.isfinite(nu)))
    if finite:
        cn, ce, R = fit_circle(eta[tail, 0].astype(np.float64), eta[tail, 1].astype(np.float64))
    else:
        cn = ce = R = float("nan")
    u_ss, v_ss, r_ss = (float(np.mean(nu[tail, i])) for i in range(3))
    U_ss = math.hypot(u_ss, v_ss)
    res = TurningCircleResult(
        turning_radius_m=R if finite else None,
        radius_from_yaw_rate_m=(U_ss / abs(r_ss)) if finite and r_ss != 0 else None,
        steady_yaw_rate_deg_s=math.degrees(r_ss) if finite else None,
        steady_speed_m_s=U_ss if finite else None,
        drift_angle_deg=math.degrees(math.atan2(v_ss, u_ss)) if finite else None,
        steady_yaw_moment_Nm=float(np.mean(tau[tail, 2])) if finite else None,
        centre_north_m=cn if finite else None,
        centre_east_m=ce if finite else None,
        duration_s=duration,
        dt=dt,
        thrust_allocation=not ideal,
        status="diverged" if not finite else "completed",
    )
    res["trajectory"] = {"t": t, "eta": eta, "nu": nu, "tau": tau}
    return res
