"""The plant — hull, actuators and allocation — and its fixed-step rollout.

One step of length dt (s), from commanded τ_cmd to the next state:

1. thrust allocation (:func:`berthjax.allocation.allocate`) → set-points;
2. the generalised force the actuators produce *now*, τ = τ(α, F, u), held
   over the step (zero-order hold, as a digital controller would);
3. actuators advance exactly over dt (slew limit, first-order lag);
4. the hull (η, ν) advances by classical RK4 under τ, wind and current.

RK4 at dt = 0.1 s: the fastest hull mode (yaw, ~20 s at zero speed) is two
orders of magnitude slower than dt, so RK4's error is far below the model's
own uncertainty while costing only four evaluations of the component-wise
dynamics; the stiff-looking actuator lags are integrated exactly, not by RK4.

With ``ideal=True`` (the thesis's "without TA") the produced force equals the
commanded one and the actuator state is left unchanged.

Everything is pure: ``jax.jit``, ``jax.vmap`` and ``jax.grad`` apply to
:func:`step` and :func:`rollout` (``ideal``, ``n_steps`` and ``record`` are
static).
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from ._xp import xp_of
from .allocation import Allocation, allocate
from .environment import Environment
from .pytree import pytree_dataclass
from .thrusters import ThrusterParams, ThrusterState, actuate, thrust_force
from .vessel import VesselParams, vessel_derivative

__all__ = ["Ship", "PlantState", "StepReport", "step", "rollout", "rollout_open_loop", "astype"]


@pytree_dataclass
class Ship:
    """All plant parameters: hull and thrusters (one pytree)."""

    vessel: VesselParams
    thrusters: ThrusterParams

    @classmethod
    def default(cls) -> "Ship":
        """The seed's 294 m × 37.9 m, 44,000 t ship with its default thrusters."""
        return cls(VesselParams.default(), ThrusterParams.default())

    @classmethod
    def from_particulars(cls, L: float, B: float, T: float, Cb: float | None = None, m: float | None = None, **hull_kwargs) -> "Ship":
        """Another ship: hull from its particulars (see :meth:`VesselParams.from_particulars`),
        thrusters from the default layout scaled to L and B."""
        return cls(VesselParams.from_particulars(L, B, T, Cb=Cb, m=m, **hull_kwargs), ThrusterParams.default(L, B))

    def validate(self) -> "Ship":
        self.vessel.validate()
        self.thrusters.validate()
        return self


@pytree_dataclass
class PlantState:
    """η = [N, E, ψ] (m, m, rad), ν = [u, v, r] (m/s, m/s, rad/s), actuators."""

    eta: jnp.ndarray
    nu: jnp.ndarray
    thr: ThrusterState

    @classmethod
    def initial(cls, north=0.0, east=0.0, heading=0.0, speed=0.0, dtype=jnp.float32) -> "PlantState":
        """At (north, east) m with heading ψ (rad) and surge speed u (m/s), actuators idle."""
        eta = jnp.stack([jnp.asarray(north, dtype), jnp.asarray(east, dtype), jnp.asarray(heading, dtype)])
        nu = jnp.stack([jnp.asarray(speed, dtype), jnp.zeros((), dtype), jnp.zeros((), dtype)])
        return cls(eta, nu, ThrusterState.zero(dtype))


@pytree_dataclass
class StepReport:
    """What happened in one step: commanded, allocated (s·τ_cmd) and produced
    τ (N, N, N·m), and the allocation's saturation factor s ∈ (0, 1]."""

    tau_cmd: jnp.ndarray
    tau_alloc: jnp.ndarray
    tau: jnp.ndarray
    scale: jnp.ndarray

    @classmethod
    def idle(cls, dtype=jnp.float32) -> "StepReport":
        z = jnp.zeros(3, dtype)
        return cls(z, z, z, jnp.ones((), dtype))


def _rk4(vp: VesselParams, eta, nu, tau, env, dt):
    f = lambda e, n: vessel_derivative(vp, e, n, tau, env)  # noqa: E731
    k1e, k1n = f(eta, nu)
    k2e, k2n = f(eta + 0.5 * dt * k1e, nu + 0.5 * dt * k1n)
    k3e, k3n = f(eta + 0.5 * dt * k2e, nu + 0.5 * dt * k2n)
    k4e, k4n = f(eta + dt * k3e, nu + dt * k3n)
    eta = eta + (dt / 6.0) * (k1e + 2 * k2e + 2 * k3e + k4e)
    nu = nu + (dt / 6.0) * (k1n + 2 * k2n + 2 * k3n + k4n)
    return eta, nu


def step(ship: Ship, state: PlantState, tau_cmd, env: Environment, dt=0.1, ideal: bool = False):
    """Advance the plant one step under commanded τ_cmd; returns (state, StepReport)."""
    xp = xp_of(state.eta, tau_cmd)
    u = state.nu[0]
    if ideal:
        tau = tau_cmd
        report = StepReport(tau_cmd, tau_cmd, tau_cmd, xp.ones_like(u))
        thr = state.thr
    else:
        al: Allocation = allocate(ship.thrusters, tau_cmd, u, state.thr)
        tau = thrust_force(ship.thrusters, state.thr, u)
        thr = actuate(ship.thrusters, state.thr, al.alpha_c, al.thrust_c, dt)
        report = StepReport(tau_cmd, al.tau_alloc, tau, al.scale)
    eta, nu = _rk4(ship.vessel, state.eta, state.nu, tau, env, dt)
    return PlantState(eta, nu, thr), report


Controller = Callable[[Any, PlantState, Any, StepReport], tuple[Any, Any]]


def rollout(
    ship: Ship,
    state0: PlantState,
    controller: Controller,
    ctrl_state0: Any,
    n_steps: int,
    env: Environment | None = None,
    dt: float = 0.1,
    ideal: bool = False,
    record: bool = True,
):
    """Closed-loop rollout over ``jax.lax.scan``.

    ``controller(t, plant_state, ctrl_state, last_report) -> (tau_cmd, ctrl_state)``
    is any pure function (t in s; ``last_report`` is the previous step's
    :class:`StepReport`, for anti-windup).  Returns
    ``(final_plant_state, final_ctrl_state, trajectory)`` where ``trajectory``
    is ``(t, PlantState, StepReport)`` stacked over the steps (state *after*
    each step) if ``record`` else ``None``.
    """
    env = Environment.calm() if env is None else env
    dtype = state0.eta.dtype

    def body(carry, k):
        x, c, rep = carry
        t = k.astype(dtype) * dt
        tau_cmd, c = controller(t, x, c, rep)
        x, rep = step(ship, x, tau_cmd, env, dt, ideal)
        out = (t + dt, x, rep) if record else None
        return (x, c, rep), out

    (x, c, _), traj = jax.lax.scan(body, (state0, ctrl_state0, StepReport.idle(dtype)), jnp.arange(n_steps))
    return x, c, traj


def rollout_open_loop(ship: Ship, state0: PlantState, taus, env: Environment | None = None, dt: float = 0.1, ideal: bool = False, record: bool = True):
    """Roll out a commanded-force sequence ``taus`` (n_steps × 3).  Returns
    ``(final_state, trajectory)``, trajectory = (t, PlantState, StepReport) or None."""
    env = Environment.calm() if env is None else env
    dtype = state0.eta.dtype

    def body(carry, xs):
        x, t = carry
        x, rep = step(ship, x, xs, env, dt, ideal)
        t = t + dt
        return (x, t), ((t, x, rep) if record else None)

    (x, _), traj = jax.lax.scan(body, (state0, jnp.zeros((), dtype)), jnp.asarray(taus, dtype))
    return x, traj


def astype(tree, dtype):
    """Cast every floating-point leaf of a pytree (params, states, env) to ``dtype``.

    For float64, enable it first: ``jax.config.update("jax_enable_x64", True)``.
    """

    def cast(x):
        x = jnp.asarray(x)
        return x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.tree_util.tree_map(cast, tree)
