"""The controller protocol: every controller of berthjax — and any a user writes — is a pair of
pure functions over explicit pytrees, in the spirit of optax's ``(init, update)``:

    state = controller.init(params, x0)
    tau_cmd, state, info = controller.step(params, state, obs)

* ``params``: the controller's tunable parameters (a pytree: gains, limits; what ``jax.grad``
  differentiates and the tuners optimise);
* ``state``: what it carries from step to step (integrators, path index, reference model);
* ``obs``: an :class:`Observation` — time, the plant state (full-state feedback: η, ν and the
  actuators, as the thesis assumes) and the previous step's :class:`~berthjax.simulate.StepReport`
  (the allocation's saturation, for anti-windup);
* ``tau_cmd``: the commanded generalised force τ = [X, Y, N] (N, N, N·m) for the thrust allocation;
* ``info``: a pytree of what the controller wants logged or scored (cross-track error, …).

What a controller is *for* — the path, the obstacles it avoids, the berth it holds — is given when
it is made (``path_following(path, u_d, …)``); its gains are ``params``, so one compiled loop tunes
them by gradient, and a ``vmap`` over ``params`` runs a gain study.  :func:`run` closes the loop
through the plant (:func:`berthjax.simulate.closed_loop`, the one scan every built-in scenario,
the mission, the encounter simulator and every tuner use).

Implementations: :func:`berthjax.path_following.path_following` (LOS 5.1–5.3 over the yaw-rate
and surge loops 3.7/3.9), :func:`berthjax.avoidance.vpm_avoidance` (the same, with the VPM taking
over, §6), :func:`berthjax.dp.dp_tracking` (reference model 7.1 and the nonlinear PID 7.5), and the
layers one at a time: :func:`berthjax.path_following.los_guidance` (LOS alone, commanding
:class:`SetPoints`) and :func:`berthjax.low_level.low_level_loops` (3.7 and 3.9 tracking them); the
mission's guidance layer :func:`berthjax.mission.transit_guidance` (LOS with integral action, the
speed profile, the harbour VPM or the thesis's, the SB-MPC against traffic) and its loops
:func:`berthjax.mission.path_following_loops`.

Combinators make one controller of several: :func:`cascade` (a guidance layer over the loops that
track its command), :func:`hold` (a slow layer at its own rate, its command held in between) and
:func:`switch` (phase switching, each controller started afresh when its phase is entered).  The
whole mission is a law and a supervisor of the same closed loop
(:func:`berthjax.mission.mission_law`, :func:`berthjax.mission.mission_supervisor`).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax.numpy as jnp

from .environment import Environment
from .pytree import pytree_dataclass
from .simulate import PlantState, Ship, StepReport, closed_loop

__all__ = ["Observation", "Controller", "SetPoints", "RunResult", "run", "with_info", "cascade", "hold", "switch"]


@pytree_dataclass
class Observation:
    """What a controller sees at one step: time t (s), the plant state x (η, ν, actuators) and the
    allocation's report of the previous step (``report.scale < 1``: it saturated).  A DP law inside
    the mission (``MissionGains.dp_law``) also gets the mission's ``reference`` — the reference
    model's :class:`~berthjax.reference_model.RefModelState` (η_d, η̇_d, η̈_d in NED) — and the
    measured wind load ``tau_wind`` (3,) [N, N, N·m]; elsewhere both are None."""

    t: jnp.ndarray
    x: PlantState
    report: StepReport
    reference: Any = None
    tau_wind: Any = None


class Controller(NamedTuple):
    """``init(params, x0) -> state`` and ``step(params, state, obs) -> (tau_cmd, state, info)``.

    A multi-rate controller also has ``tick(params, state, obs) -> state``, run once every
    ``every`` steps before that step's ``step`` (a decision layer — the SB-MPC choosing its
    behaviour — whose choice ``step`` applies in between).  :func:`run` hands both to the closed
    loop's ``every``/``tick``, so under ``vmap`` the tick costs once per period, not once per step
    (what a ``lax.cond`` inside ``step`` would cost)."""

    init: Callable[[Any, PlantState], Any]
    step: Callable[[Any, Any, Observation], tuple[jnp.ndarray, Any, Any]]
    tick: Callable[[Any, Any, Observation], Any] | None = None
    every: int = 1


class SetPoints(NamedTuple):
    """What a guidance layer commands the low-level loops (the ``command`` of a guidance controller
    in a :func:`cascade`): surge speed ``u_d`` (m/s) and yaw rate ``r_d`` (rad/s)."""

    u_d: jnp.ndarray
    r_d: jnp.ndarray


class RunResult(NamedTuple):
    """``x``: final plant state; ``state``: final controller state; ``acc``: the fold's result (None
    without one); ``trajectory``: ``(t, PlantState, StepReport, info)`` stacked over the steps (state
    after each step) or None."""

    x: PlantState
    state: Any
    acc: Any
    trajectory: Any


def run(ship: Ship, controller: Controller, params, x0: PlantState, n_steps: int, env: Environment | None = None,
        dt: float = 0.1, ideal: bool = False, *, state0=None, record: bool = True, checkpoint: bool = False,
        fold: Callable | None = None, acc0=None) -> RunResult:
    """Close the loop: ``n_steps`` steps of ``controller`` over the plant ``ship`` from ``x0``.

    ``state0`` defaults to ``controller.init(params, x0)``.  ``ideal``: ideal actuators instead of
    the thrust allocation (static); ``record``, ``checkpoint``: see
    :func:`berthjax.simulate.closed_loop`; ``fold(acc, k, obs, info) -> acc`` reduces over the
    steps from ``acc0`` (``obs`` before the step's plant update).  A multi-rate controller
    (``controller.tick``) ticks at steps 0, ``every``, 2·``every``, … (``n_steps`` a multiple of
    ``every``).  Jittable and differentiable in ``params``, ``x0`` and ``env`` (``n_steps``,
    ``ideal``, ``record``, ``checkpoint`` static).
    """
    state0 = controller.init(params, x0) if state0 is None else state0

    def law(t, x, c, rep):
        return controller.step(params, c, Observation(t, x, rep))

    tick = None if controller.tick is None else (lambda t, x, c, rep: controller.tick(params, c, Observation(t, x, rep)))
    f = None if fold is None else (lambda acc, k, t, x, rep, info: fold(acc, k, Observation(t, x, rep), info))
    return RunResult(*closed_loop(ship, x0, law, state0, n_steps, env, dt, ideal, record, checkpoint, f, acc0,
                                  every=controller.every, tick=tick)[:4])


def with_info(controller: Controller, extra: Callable[[Observation], dict]) -> Controller:
    """The same controller with ``extra(obs)`` merged into its (dict) info at every step: a monitor
    that records something the controller does not compute — the hull's clearance to obstacles, a
    true state the controller cannot see — without touching its law."""

    def step(params, state, obs):
        tau, state, info = controller.step(params, state, obs)
        return tau, state, {**info, **extra(obs)}

    return controller._replace(step=step)


# ---------------------------------------------------------------------------------------- combinators
def cascade(outer: Controller, inner: Controller) -> Controller:
    """Two layers as one controller: ``outer`` (a guidance law) commands what ``inner`` tracks.

    ``outer.step`` returns its command — :class:`SetPoints` for the low-level loops, or the
    reference a DP law follows — which ``inner`` sees as ``obs.reference``; the cascade's command is
    ``inner``'s (τ).  Params and state are pairs ``(outer, inner)``; info is
    ``{"outer": …, "inner": …}``.  ``cascade(los_guidance(path, u), low_level_loops(dt))`` is the
    thesis's path following (§5 over §3.2).  A multi-rate layer keeps its tick (one of the two
    may have one)."""
    if outer.tick is not None and inner.tick is not None:
        raise ValueError("cascade: only one of the two layers may be multi-rate (have a tick)")

    def init(params, x0):
        return outer.init(params[0], x0), inner.init(params[1], x0)

    def step(params, state, obs):
        cmd, s_o, info_o = outer.step(params[0], state[0], obs)
        tau, s_i, info_i = inner.step(params[1], state[1], obs.replace(reference=cmd))
        return tau, (s_o, s_i), {"outer": info_o, "inner": info_i}

    if outer.tick is not None:
        return Controller(init, step, lambda params, state, obs: (outer.tick(params[0], state[0], obs), state[1]), outer.every)
    if inner.tick is not None:
        return Controller(init, step, lambda params, state, obs: (state[0], inner.tick(params[1], state[1], obs)), inner.every)
    return Controller(init, step)


def hold(controller: Controller, every: int) -> Controller:
    """``controller`` run at a slower rate: it steps once every ``every`` steps (at steps 0,
    ``every``, 2·``every``, … of the run) and its command and info are held in between (zero-order
    hold, as a slow guidance computer's set-points are).  A multi-rate controller: the held
    controller's step is the tick, so under ``vmap`` it costs once per period.  State: ``(its
    state, held command, held info)``."""
    import jax

    if not (isinstance(every, int) and every >= 1):
        raise ValueError(f"every must be a whole number of steps >= 1, got {every!r}")
    if controller.tick is not None:
        raise ValueError("hold: the controller is multi-rate already (it has a tick)")

    def init(params, x0):
        s0 = controller.init(params, x0)
        obs0 = Observation(jnp.zeros((), x0.eta.dtype), x0, StepReport.idle(x0.eta.dtype))
        cmd, _, info = jax.eval_shape(controller.step, params, s0, obs0)
        zeros = lambda tree: jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), tree)  # noqa: E731
        return s0, zeros(cmd), zeros(info)  # overwritten by the first tick

    def tick(params, state, obs):
        cmd, s, info = controller.step(params, state[0], obs)
        return s, cmd, info

    def step(params, state, obs):
        return state[1], state, state[2]

    return Controller(init, step, tick, every)


def switch(controllers, phase0: int, transition: Callable) -> Controller:
    """Phase switching over ``controllers`` (a sequence; phase i flies ``controllers[i]``):
    ``transition(phase, obs) -> phase`` (int32) decides at each step, before the command, which
    phase is in command — the mission's TRANSIT → APPROACH → BERTH → DONE is of this shape.  A
    controller starts from its ``init`` at the step its phase is entered.  Params: a tuple, one per
    controller; state: ``(phase, their states)``; info: ``{"phase": …, "info": the active one's}``
    (every controller's info must have the same structure).  Under ``vmap`` every branch is computed
    (``lax.switch`` becomes a select)."""
    import jax

    controllers = tuple(controllers)
    if not controllers or not all(isinstance(c, Controller) for c in controllers):
        raise ValueError("switch needs one or more Controller(init, step), one per phase")
    if any(c.tick is not None for c in controllers):
        raise ValueError("switch: a multi-rate controller (with a tick) cannot be switched per step")

    def init(params, x0):
        return jnp.asarray(phase0, jnp.int32), tuple(c.init(p, x0) for c, p in zip(controllers, params))

    def step(params, state, obs):
        phase, states = state
        new = jnp.asarray(transition(phase, obs), jnp.int32)
        states = tuple(jax.tree_util.tree_map(lambda a, b: jnp.where((new != phase) & (new == i), a, b), c.init(p, obs.x), s)
                       for i, (c, p, s) in enumerate(zip(controllers, params, states)))

        def branch(i):
            def f(sts):
                tau, s_i, info = controllers[i].step(params[i], sts[i], obs)
                return tau, sts[:i] + (s_i,) + sts[i + 1:], info
            return f

        tau, states, info = jax.lax.switch(new, [branch(i) for i in range(len(controllers))], states)
        return tau, (new, states), {"phase": new, "info": info}

    return Controller(init, step)
