"""The plant — hull, actuators and allocation — and its fixed-step rollout.

One step of length dt (s), from commanded τ_cmd to the next state:

1. thrust allocation (:func:`berthjax.allocation.allocate`) → set-points;
2. the generalised force the actuators produce *now*, τ = τ(α, F, u), held
   over the step (zero-order hold, as a digital controller would);
3. actuators advance exactly over dt (slew limit, first-order lag);
4. the hull (η, ν) advances by classical RK4 under τ, wind and current.
   The wind load is evaluated once per step at the step's initial state and
   held, like the thrust (the relative wind changes on the hull's time scales,
   ≥ 20 s, not within 0.1 s); the current enters every RK4 stage exactly.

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

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from ._xp import xp_of
from .allocation import MODES as ALLOCATION_MODES, Allocation, allocate, pseudo_inverse
from .environment import Environment
from .pytree import pytree_dataclass, static_field
from .thrusters import ThrusterParams, ThrusterState, actuate, thrust_force
from .vessel import VesselParams, current_ned, hull_derivative, wind_force

__all__ = ["Ship", "PlantState", "StepReport", "step", "step_setpoints", "hull_rk4", "closed_loop", "LoopResult", "loop_step", "rollout", "rollout_open_loop", "astype", "to_numpy"]


@pytree_dataclass
class Ship:
    """All plant parameters: hull and thrusters (one pytree).

    ``allocation`` (static, :data:`berthjax.allocation.MODES`): how a τ_cmd beyond the thrusters'
    capacity is met — ``"scale"`` (the default: the whole vector scaled into capacity, the
    direction-preserving saturation the seed's 1500 m turning circle is calibrated with) or
    ``"redistribute"`` (what the saturated thrusters cannot give goes to the others, surge and yaw
    first: :func:`berthjax.allocation.redistribute`)."""

    vessel: VesselParams
    thrusters: ThrusterParams
    allocation: str = static_field("scale")

    @classmethod
    def default(cls) -> "Ship":
        """The seed's 294 m × 37.9 m, 44,000 t ship with its default thrusters."""
        return cls(VesselParams.default(), ThrusterParams.default())

    @classmethod
    def from_particulars(cls, L: float, B: float, T: float, Cb: float | None = None, m: float | None = None, **hull_kwargs) -> "Ship":
        """Another ship: hull from its particulars (see :meth:`VesselParams.from_particulars`),
        thrusters from the seed's layout scaled to its length, beam and displacement
        (:meth:`ThrusterParams.scaled`: thrust ∝ mass, times ∝ √L).  A scenario file's ``[ship]``
        table builds one the same way (:mod:`berthjax.ship_spec`)."""
        hull = VesselParams.from_particulars(L, B, T, Cb=Cb, m=m, **hull_kwargs)
        return cls(hull, ThrusterParams.scaled(L, B, float(hull.m)))

    def validate(self) -> "Ship":
        if self.allocation not in ALLOCATION_MODES:
            raise ValueError(f"Ship.allocation must be one of {ALLOCATION_MODES}, got {self.allocation!r}")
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


def hull_rk4(vp: VesselParams, eta, nu, tau_ext, c_n, c_e, dt):
    """One classical RK4 step of the hull (η, ν) over dt (s) under an external force τ_ext (N, N, N·m)
    held over the step and a current (c_n, c_e) in NED (m/s); returns (η, ν)."""
    f = lambda e, n: hull_derivative(vp, e, n, tau_ext, c_n, c_e)  # noqa: E731
    k1e, k1n = f(eta, nu)
    k2e, k2n = f(eta + 0.5 * dt * k1e, nu + 0.5 * dt * k1n)
    k3e, k3n = f(eta + 0.5 * dt * k2e, nu + 0.5 * dt * k2n)
    k4e, k4n = f(eta + dt * k3e, nu + dt * k3n)
    eta = eta + (dt / 6.0) * (k1e + 2 * k2e + 2 * k3e + k4e)
    nu = nu + (dt / 6.0) * (k1n + 2 * k2n + 2 * k3n + k4n)
    return eta, nu


def step(ship: Ship, state: PlantState, tau_cmd, env: Environment, dt=0.1, ideal: bool = False, P=None, thrust_scale=None):
    """Advance the plant one step under commanded τ_cmd; returns (state, StepReport).

    ``P``: the allocation's pseudo-inverse, precomputed by rollouts (else computed here).
    ``thrust_scale``: fraction of the allocated thrust the thrusters really deliver (model error,
    :class:`berthjax.uncertainty.ModelError`; None = 1).  The report's ``tau`` is what acted.
    """
    xp = xp_of(state.eta, tau_cmd)
    u = state.nu[0]
    if ideal:
        tau = tau_cmd if thrust_scale is None else tau_cmd * thrust_scale
        report = StepReport(tau_cmd, tau_cmd, tau, xp.ones_like(u))
        return PlantState(*_hull_step(ship.vessel, state.eta, state.nu, tau, env, dt), state.thr), report
    al: Allocation = allocate(ship.thrusters, tau_cmd, u, state.thr, P, ship.allocation)
    x, tau = step_setpoints(ship, state, al.alpha_c, al.thrust_c, env, dt, thrust_scale)
    return x, StepReport(tau_cmd, al.tau_alloc, tau, al.scale)


def _hull_step(vessel: VesselParams, eta, nu, tau, env: Environment, dt):
    """The hull over one step under the held force τ, the wind load at the step's start, the current."""
    tau_wind = wind_force(vessel, env, eta[2], nu)
    c_n, c_e = current_ned(env)
    return hull_rk4(vessel, eta, nu, tau + tau_wind, c_n, c_e, dt)


def step_setpoints(ship: Ship, state: PlantState, alpha_c, thrust_c, env: Environment, dt=0.1, thrust_scale=None):
    """Advance the plant one step under thruster *set-points* instead of a commanded τ: azimuth
    angles ``alpha_c`` (2,) in rad and thrusts ``thrust_c`` (3,) in N ([port, starboard, tunnel]),
    as a ship's log records them — :func:`step` after its allocation: the force the actuators
    produce now, held over dt (times ``thrust_scale`` when given); the actuators advance exactly;
    RK4 for the hull.  Returns ``(state, tau)`` with τ (N, N, N·m) the force that acted."""
    tau = thrust_force(ship.thrusters, state.thr, state.nu[0])
    thr = actuate(ship.thrusters, state.thr, alpha_c, thrust_c, dt)
    if thrust_scale is not None:
        tau = tau * thrust_scale
    return PlantState(*_hull_step(ship.vessel, state.eta, state.nu, tau, env, dt), thr), tau


def _split(tree):
    """Split each small 1-D leaf of a pytree into its scalar components.

    The scan carry is kept as scalars so that, once vmapped, every state
    component is its own contiguous (batch,) array: XLA:CPU then fuses the step
    into element-wise loops instead of re-assembling (batch, 3) blocks each
    step (measured 1.2–1.4× faster in ``experiments/bench_plant.py``).
    """
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    parts = tuple(tuple(x[i] for i in range(x.shape[0])) if (x.ndim == 1 and 0 < x.shape[0] <= 8) else x for x in leaves)
    return parts, treedef


def _join(parts, treedef):
    leaves = [jnp.stack(p) if isinstance(p, tuple) else p for p in parts]
    return jax.tree_util.tree_unflatten(treedef, leaves)


Controller = Callable[[Any, PlantState, Any, StepReport], tuple[Any, Any]]


class LoopResult(NamedTuple):
    """What :func:`closed_loop` returns: the final plant state ``x``, controller ``state``, fold
    result ``acc`` (None without a fold), the recorded ``trajectory`` (None without ``record``) and
    the last step's :class:`StepReport` ``report`` — with ``x`` and ``state``, what a next segment
    starts from (``closed_loop(..., report0=res.report, k0=k0 + n_steps)`` continues the run exactly)."""

    x: PlantState
    state: Any
    acc: Any
    trajectory: Any
    report: StepReport


def loop_step(ship: Ship, law: Callable, x: PlantState, c, rep: StepReport, t, env, dt=0.1, ideal: bool = False, P=None,
              thrust_scale=None, supervisor: Callable | None = None):
    """One step of the closed loop: ``law`` → allocation → actuators → hull (:func:`step`, inside
    ``jax.named_scope("part:step")``) → ``supervisor``; what :func:`closed_loop` scans.

    ``env``: an :class:`Environment` or a function ``t -> Environment`` (a gusting wind), evaluated
    at the step's start t (s).  Returns ``(x⁺, c⁺, report⁺, info)``."""
    tau_cmd, c, info = law(t, x, c, rep)
    env_t = env(t) if callable(env) else env
    with jax.named_scope("part:step"):
        x1, rep1 = step(ship, x, tau_cmd, env_t, dt, ideal, P, thrust_scale=thrust_scale)
    if supervisor is not None:
        x1, c, rep1, info = supervisor(t + dt, x, c, rep, x1, rep1, info)
    return x1, c, rep1, info


def closed_loop(
    ship: Ship,
    state0: PlantState,
    law: Callable,
    ctrl_state0: Any,
    n_steps: int,
    env: Environment | Callable | None = None,
    dt: float = 0.1,
    ideal: bool = False,
    record: bool | str = True,
    checkpoint: bool = False,
    fold: Callable | None = None,
    acc0: Any = None,
    *,
    report0: StepReport | None = None,
    k0=0,
    thrust_scale=None,
    supervisor: Callable | None = None,
    every: int = 1,
    tick: Callable | None = None,
) -> LoopResult:
    """The one closed-loop scan of berthjax: controller → allocation → actuators → hull, ``n_steps``
    times, as one ``jax.lax.scan`` (:func:`loop_step` each step).  The chapter-8 scenarios, the
    whole mission (:func:`berthjax.mission.simulate_mission`), the encounter simulator and every
    tuner run through it.

    ``law(t, plant_state, ctrl_state, last_report) -> (tau_cmd, ctrl_state, info)`` (t in s;
    ``last_report`` is the previous step's :class:`StepReport`, for anti-windup); ``info`` is any
    pytree the law reports about this step.  Options:

    * ``env``: the weather, an :class:`Environment` (default calm) or ``t -> Environment``;
    * ``record``: True stacks ``(t, PlantState, StepReport, info)`` over the steps (state *after*
      each step, t at its end); ``"info"`` stacks only ``info``; False records nothing (None);
    * ``checkpoint``: ``jax.checkpoint`` the scanned step (and, multi-rate, the tick), so
      ``jax.grad`` recomputes each step's internals instead of storing them (memory per step: the
      carry, not the step's residuals);
    * ``fold(acc, k, t, plant_state, report, info) -> acc``: a running reduction over the steps
      (the metrics and losses of tuners), evaluated at step k with the plant state and report
      *before* the step's plant update and the step's ``info`` (after the supervisor), from ``acc0``;
    * ``report0``, ``k0``: the report the first step's law sees (default idle) and the index of the
      first step (t = (k0 + k)·dt) — segments: a run continued from a :class:`LoopResult` is the
      same run;
    * ``thrust_scale``: (3,) fraction of the allocated thrust delivered (model error; None = 1);
    * ``supervisor``: phase logic and termination after each plant update — see below;
    * ``every``, ``tick``: multi-rate.  ``tick(t, plant_state, ctrl_state, last_report) -> ctrl_state``
      runs once every ``every`` steps, before that step's law (a slow guidance layer whose set-points the law
      holds in between; an SB-MPC choosing its behaviour); ``n_steps`` must be a multiple of ``every``.

    The ``supervisor(t⁺, x, ctrl_state, report, x⁺, report⁺, info) -> (x⁺, ctrl_state, report⁺,
    info)`` runs after the plant update, seeing the state before (``x``, ``report``) and after
    (``x⁺``, ``report⁺``) the step: phase logic, termination and what a terminated run keeps
    (the mission freezes its plant state).  Its ``info`` is what is recorded and folded.

    Returns a :class:`LoopResult` ``(x, state, acc, trajectory, report)``.
    """
    env = Environment.calm() if env is None else env
    dtype = state0.eta.dtype
    folding = fold is not None
    if folding:  # Python numbers become arrays of the state's float type (a scan carry has fixed types)
        acc0 = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype) if isinstance(a, float) else jnp.asarray(a), acc0)
    rep0 = StepReport.idle(dtype) if report0 is None else report0
    P = None if ideal else pseudo_inverse(ship.thrusters)  # once, outside the scanned step
    if not (isinstance(every, int) and every >= 1):
        raise ValueError(f"every must be a whole number of steps >= 1, got {every!r}")
    if record not in (True, False, "info"):
        raise ValueError(f"record must be True, False or 'info', got {record!r}")
    multi = tick is not None
    if every != 1 and not multi:
        raise ValueError(f"every = {every} needs a tick: the function run once every {every} steps")
    if multi and n_steps % every:
        raise ValueError(f"n_steps = {n_steps} is not a whole number of periods of every = {every} steps")

    def one(carry, k):
        x, c, rep = carry[:3]
        t = (k0 + k).astype(dtype) * dt
        x1, c, rep1, info = loop_step(ship, law, x, c, rep, t, env, dt, ideal, P, thrust_scale, supervisor)
        acc = (fold(carry[3], k, t, x, rep, info),) if folding else ()
        y = None if not record else (info if record == "info" else (t + dt, x1, rep1, info))
        return (x1, c, rep1) + acc, y

    def scan(f, carry, ks):
        """``lax.scan`` of ``f`` with the carry's small vectors (η, ν, τ, …) split into scalar
        components (:func:`_split`): vmapped, each is its own contiguous (batch,) array and XLA:CPU
        fuses the step into element-wise loops."""
        parts0, treedef = _split(carry)

        def g(parts, k):
            c, y = f(_join(parts, treedef), k)
            return _split(c)[0], y

        parts, ys = jax.lax.scan(g, parts0, ks)
        return _join(parts, treedef), ys

    body = jax.checkpoint(one) if checkpoint else one
    carry0 = (state0, ctrl_state0, rep0) + ((acc0,) if folding else ())
    if not multi:
        carry, traj = scan(body, carry0, jnp.arange(n_steps))
    else:
        def period(carry, ks):  # the tick once, then `every` steps under what it decided
            x, c = carry[0], carry[1]
            c = tick((k0 + ks[0]).astype(dtype) * dt, x, c, carry[2])
            return scan(body, (x, c) + carry[2:], ks)

        period = jax.checkpoint(period) if checkpoint else period
        carry, traj = scan(period, carry0, jnp.arange(n_steps).reshape(n_steps // every, every))
        if record:
            traj = jax.tree_util.tree_map(lambda a: a.reshape((n_steps,) + a.shape[2:]), traj)
    return LoopResult(carry[0], carry[1], carry[3] if folding else None, traj, carry[2])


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
    record_controller: bool = False,
):
    """Closed-loop rollout of a plain control function (:func:`closed_loop`).

    ``controller(t, plant_state, ctrl_state, last_report) -> (tau_cmd, ctrl_state)``
    is any pure function (t in s; ``last_report`` is the previous step's
    :class:`StepReport`, for anti-windup).  Returns
    ``(final_plant_state, final_ctrl_state, trajectory)`` where ``trajectory``
    is ``(t, PlantState, StepReport)`` stacked over the steps (state *after*
    each step) if ``record`` else ``None``; with ``record_controller`` the
    controller state after each step is appended: ``(t, PlantState, StepReport, ctrl)``.
    Controllers written to the :mod:`berthjax.control` protocol run through :func:`berthjax.control.run`.
    """

    def law(t, x, c, rep):
        tau, c = controller(t, x, c, rep)
        return tau, c, (c if record_controller else ())

    x, c, _, traj, _ = closed_loop(ship, state0, law, ctrl_state0, n_steps, env, dt, ideal, record)
    if record and not record_controller:
        traj = traj[:3]
    return x, c, traj


def rollout_open_loop(ship: Ship, state0: PlantState, taus, env: Environment | None = None, dt: float = 0.1, ideal: bool = False, record: bool = True):
    """Roll out a commanded-force sequence ``taus`` (n_steps × 3).  Returns
    ``(final_state, trajectory)``, trajectory = (t, PlantState, StepReport) or None."""
    env = Environment.calm() if env is None else env
    dtype = state0.eta.dtype

    carry0, treedef = _split((state0, jnp.zeros((), dtype)))
    P = None if ideal else pseudo_inverse(ship.thrusters)  # once, outside the scanned step

    def body(parts, tau_cmd):
        x, t = _join(parts, treedef)
        x, rep = step(ship, x, tau_cmd, env, dt, ideal, P)
        t = t + dt
        return _split((x, t))[0], ((t, x, rep) if record else None)

    parts, traj = jax.lax.scan(body, carry0, jnp.asarray(taus, dtype))
    return _join(parts, treedef)[0], traj


def astype(tree, dtype):
    """Cast every floating-point leaf of a pytree (params, states, env) to ``dtype``.

    For float64, enable it first: ``jax.config.update("jax_enable_x64", True)``.
    """

    def cast(x):
        x = jnp.asarray(x)
        return x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.tree_util.tree_map(cast, tree)


def to_numpy(tree):
    """The same pytree with numpy float64 leaves: the model functions then run as
    plain numpy (same code, no JAX) — the numpy baseline of the benchmarks."""
    import numpy as np

    return jax.tree_util.tree_map(lambda x: np.asarray(x, dtype=np.float64), tree)
