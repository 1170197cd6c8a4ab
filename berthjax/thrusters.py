"""Thrusters: two stern azimuths and a bow tunnel thruster, with actuator lag.

Layout (body frame, x forward from midships, y to starboard):

* azimuth 0 (port) at (x, y) = (−135, −9.5) m and azimuth 1 (starboard) at
  (−135, +9.5) m: thrust F_i along the angle α_i (rad, 0 = pushing ahead,
  π/2 = pushing to starboard);
* bow tunnel at x = +125 m: side force η_t(u)·F_t, where F_t is the
  propeller's (bollard) thrust and η_t(u) its effectiveness, which falls with
  forward speed, η_t(u) = 1 / (1 + (u / u_half)⁴).  Tunnel thrusters lose most
  of their side force above ~2 m/s (the jet is swept aft along the hull).

Generalised force (MSS ``thrConfig`` columns): an azimuth at (l_x, l_y)
contributes [cos α, sin α, l_x sin α − l_y cos α]·F, the tunnel
[0, 1, l_x]·η_t F_t.

Actuator dynamics, discretised exactly over one step dt (zero-order hold on
the set-points):

* azimuth angle: slew-rate limit, α⁺ = α + clip(wrap(α_c − α), ±ω_max dt);
* propeller thrust: first-order lag, F⁺ = F_c + (F − F_c)·exp(−dt / T_F),
  a convex combination, so a thrust within its limits stays within them.

Defaults (realistic for a 294 m ship, consistent with the seed's 1500 m
turning circle, see ``experiments/turning_circle.py``): azimuths 2.0 MN ahead,
1.2 MN astern (60 %), lag 8 s, slew 5 °/s; tunnel 1.0 MN, lag 3 s,
u_half = 2.0 m/s, so the tunnel keeps 50 % of its side force at 2 m/s and
5.9 % (59 kN) at 4 m/s.  That residual is what caps the yaw moment at cruise
speed and gives the seed's 1500 m turning circle.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ._xp import wrap_angle, xp_of
from .pytree import pytree_dataclass

__all__ = [
    "ThrusterParams",
    "ThrusterState",
    "tunnel_effectiveness",
    "configuration_matrix",
    "thrust_force",
    "actuate",
]


REFERENCE_LENGTH = 294.0  # m, the seed's ship that the default thrusters are sized for
REFERENCE_MASS = 44.0e6   # kg


@pytree_dataclass
class ThrusterParams:
    """Thruster layout, limits and dynamics (a pytree; SI units).

    Attributes:
        az_x, az_y: (2,) azimuth positions in {b}, m (port first).
        az_max: (2,) maximum ahead thrust, N.
        az_rev: (2,) maximum astern thrust (magnitude), N.
        az_lag: (2,) propeller thrust time constant, s.
        az_slew: (2,) maximum azimuth turning rate, rad/s.
        tun_x: tunnel position in {b}, m.
        tun_max: tunnel maximum (bollard) thrust either way, N.
        tun_lag: tunnel thrust time constant, s.
        tun_u_half: forward speed at which the tunnel keeps half its side force, m/s.
        weights: (5,) allocation weights for [f_x0, f_y0, f_x1, f_y1, f_t].
    """

    az_x: jnp.ndarray
    az_y: jnp.ndarray
    az_max: jnp.ndarray
    az_rev: jnp.ndarray
    az_lag: jnp.ndarray
    az_slew: jnp.ndarray
    tun_x: jnp.ndarray
    tun_max: jnp.ndarray
    tun_lag: jnp.ndarray
    tun_u_half: jnp.ndarray
    weights: jnp.ndarray

    @classmethod
    def default(cls, L: float = 294.0, B: float = 37.9) -> "ThrusterParams":
        """The seed's layout scaled to a ship of length L and beam B (m)."""
        return cls.create(
            az_x=(-0.459 * L, -0.459 * L),
            az_y=(-B / 4.0, B / 4.0),
            az_max=(2.0e6, 2.0e6),
            az_rev=(1.2e6, 1.2e6),
            az_lag=(8.0, 8.0),
            az_slew_deg=(5.0, 5.0),
            tun_x=0.425 * L,
            tun_max=1.0e6,
            tun_lag=3.0,
            tun_u_half=2.0,
        )

    @classmethod
    def scaled(cls, L: float, B: float, m: float, *, azimuth_x=None, azimuth_y=None, azimuth_ahead_thrust=None,
               azimuth_astern_thrust=None, azimuth_lag=None, azimuth_slew_deg_s=None, tunnel_x=None, tunnel_thrust=None,
               tunnel_lag=None, tunnel_half_speed=None) -> "ThrusterParams":
        """The seed's layout (:meth:`default`) for a ship of length L (m), beam B (m) and mass m (kg),
        with every figure not given scaled from the seed's 294 m, 44,000 t ship: thrusts with the
        displacement, k_F = m / 44·10⁶ kg (the same accelerations, so the same manoeuvres per
        ship length); time constants with √(L / 294 m) and speeds likewise, the azimuths' turning
        rate with √(294 m / L) (Froude scaling of a geometrically similar ship).  The seed's ship
        comes out exactly as :meth:`default`."""
        k_f = m / REFERENCE_MASS
        k_t = math.sqrt(L / REFERENCE_LENGTH)
        pick = lambda v, d: d if v is None else v  # noqa: E731
        ax, ay = pick(azimuth_x, -0.459 * L), pick(azimuth_y, B / 4.0)
        f_ahead, f_astern = pick(azimuth_ahead_thrust, 2.0e6 * k_f), pick(azimuth_astern_thrust, 1.2e6 * k_f)
        lag, slew = pick(azimuth_lag, 8.0 * k_t), pick(azimuth_slew_deg_s, 5.0 / k_t)
        return cls.create(
            az_x=(ax, ax), az_y=(-ay, ay), az_max=(f_ahead, f_ahead), az_rev=(f_astern, f_astern), az_lag=(lag, lag),
            az_slew_deg=(slew, slew), tun_x=pick(tunnel_x, 0.425 * L), tun_max=pick(tunnel_thrust, 1.0e6 * k_f),
            tun_lag=pick(tunnel_lag, 3.0 * k_t), tun_u_half=pick(tunnel_half_speed, 2.0 * k_t),
        )

    @classmethod
    def create(
        cls,
        az_x, az_y, az_max, az_rev, az_lag, az_slew_deg,
        tun_x, tun_max, tun_lag, tun_u_half, weights=None,
    ) -> "ThrusterParams":
        """Build and validate; ``weights`` default to 1/capacity² (normalised use)."""
        f = lambda v: jnp.asarray(v, dtype=jnp.float32)  # noqa: E731
        az_max_a = np.asarray(az_max, dtype=float)
        if weights is None:
            with np.errstate(divide="ignore"):
                weights = 1.0 / np.array([az_max_a[0], az_max_a[0], az_max_a[1], az_max_a[1], float(tun_max)]) ** 2
            weights = weights / weights.min() if np.all(np.isfinite(weights)) and weights.min() > 0 else weights
        p = cls(
            az_x=f(az_x), az_y=f(az_y), az_max=f(az_max), az_rev=f(az_rev), az_lag=f(az_lag),
            az_slew=f(np.radians(np.asarray(az_slew_deg, dtype=float))),
            tun_x=f(tun_x), tun_max=f(tun_max), tun_lag=f(tun_lag), tun_u_half=f(tun_u_half),
            weights=f(weights),
        )
        p.validate()
        return p

    def validate(self) -> "ThrusterParams":
        """Raise ``ValueError`` naming the first invalid field; return self."""
        shapes = {"az_x": (2,), "az_y": (2,), "az_max": (2,), "az_rev": (2,), "az_lag": (2,), "az_slew": (2,), "weights": (5,)}
        for name in self.__dataclass_fields__:
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != shapes.get(name, ()):
                raise ValueError(f"ThrusterParams.{name} must have shape {shapes.get(name, ())}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"ThrusterParams.{name} must be finite, got {arr}")
        for name in ("az_max", "az_lag", "az_slew", "tun_max", "tun_lag", "tun_u_half", "weights"):
            if not np.all(np.asarray(getattr(self, name)) > 0):
                raise ValueError(f"ThrusterParams.{name} must be > 0, got {np.asarray(getattr(self, name))}")
        if not np.all(np.asarray(self.az_rev) >= 0):
            raise ValueError(f"ThrusterParams.az_rev must be >= 0, got {np.asarray(self.az_rev)}")
        if float(self.tun_x) <= float(np.max(self.az_x)):
            raise ValueError("ThrusterParams.tun_x must lie forward of the azimuths (the configuration would be singular in yaw)")
        return self


@pytree_dataclass
class ThrusterState:
    """Actuator state: azimuth angles α (2,) in rad and thrusts (3,) in N
    ([port azimuth, starboard azimuth, tunnel propeller thrust])."""

    alpha: jnp.ndarray
    thrust: jnp.ndarray

    @classmethod
    def zero(cls, dtype=jnp.float32) -> "ThrusterState":
        """Azimuths pointing ahead, no thrust."""
        return cls(jnp.zeros(2, dtype), jnp.zeros(3, dtype))


def tunnel_effectiveness(thr: ThrusterParams, u):
    """η_t(u) = 1 / (1 + (u/u_half)⁴) ∈ (0, 1]: fraction of the tunnel's bollard
    thrust delivered as side force at surge speed u (m/s)."""
    q = (u / thr.tun_u_half) ** 2
    return 1.0 / (1.0 + q * q)


def configuration_matrix(thr: ThrusterParams):
    """Extended thrust configuration matrix B (3×5) with f = [f_x0, f_y0, f_x1, f_y1, f_t]:
    τ = B f for azimuth force components and the tunnel's side force (Fossen 2011, §12.3)."""
    xp = xp_of(thr.az_x)
    one = xp.ones_like(thr.tun_x)
    zero = xp.zeros_like(thr.tun_x)
    return xp.stack([
        xp.stack([one, zero, one, zero, zero]),
        xp.stack([zero, one, zero, one, one]),
        xp.stack([-thr.az_y[0], thr.az_x[0], -thr.az_y[1], thr.az_x[1], thr.tun_x]),
    ])


def thrust_force(thr: ThrusterParams, state: ThrusterState, u):
    """Generalised force τ = [X, Y, N] (N, N, N·m) produced by the actuators' current state."""
    xp = xp_of(state.alpha, state.thrust, thr.az_x)
    F = state.thrust
    fx = F[:2] * xp.cos(state.alpha)
    fy = F[:2] * xp.sin(state.alpha)
    ft = tunnel_effectiveness(thr, u) * F[2]
    X = fx[0] + fx[1]
    Y = fy[0] + fy[1] + ft
    N = (thr.az_x[0] * fy[0] - thr.az_y[0] * fx[0]) + (thr.az_x[1] * fy[1] - thr.az_y[1] * fx[1]) + thr.tun_x * ft
    return xp.stack([X, Y, N])


def actuate(thr: ThrusterParams, state: ThrusterState, alpha_c, thrust_c, dt) -> ThrusterState:
    """Advance the actuators one step dt (s) towards the set-points.

    ``thrust_c`` is clipped to [−az_rev, az_max] / [−tun_max, tun_max] first;
    the azimuths turn the short way round at no more than ``az_slew``.
    """
    xp = xp_of(state.alpha, state.thrust, alpha_c, thrust_c, thr.az_x)
    lo = xp.concatenate([-thr.az_rev, -thr.tun_max[None]])
    hi = xp.concatenate([thr.az_max, thr.tun_max[None]])
    lag = xp.concatenate([thr.az_lag, thr.tun_lag[None]])
    Fc = xp.clip(thrust_c, lo, hi)
    a = xp.exp(-dt / lag)
    thrust = Fc + (state.thrust - Fc) * a
    step = xp.clip(wrap_angle(alpha_c - state.alpha), -thr.az_slew * dt, thr.az_slew * dt)
    alpha = wrap_angle(state.alpha + step)
    return ThrusterState(alpha=alpha, thrust=thrust)


