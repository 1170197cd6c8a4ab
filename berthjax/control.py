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
over, §6), :func:`berthjax.dp.dp_tracking` (reference model 7.1 and the nonlinear PID 7.5).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax.numpy as jnp

from .environment import Environment
from .pytree import pytree_dataclass
from .simulate import PlantState, Ship, StepReport, closed_loop

__all__ = ["Observation", "Controller", "RunResult", "run", "with_info"]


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
    """``init(params, x0) -> state`` and ``step(params, state, obs) -> (tau_cmd, state, info)``."""

    init: Callable[[Any, PlantState], Any]
    step: Callable[[Any, Any, Observation], tuple[jnp.ndarray, Any, Any]]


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
    steps from ``acc0`` (``obs`` before the step's plant update).  Jittable and differentiable in
    ``params``, ``x0`` and ``env`` (``n_steps``, ``ideal``, ``record``, ``checkpoint`` static).
    """
    state0 = controller.init(params, x0) if state0 is None else state0

    def law(t, x, c, rep):
        return controller.step(params, c, Observation(t, x, rep))

    f = None if fold is None else (lambda acc, k, t, x, rep, info: fold(acc, k, Observation(t, x, rep), info))
    return RunResult(*closed_loop(ship, x0, law, state0, n_steps, env, dt, ideal, record, checkpoint, f, acc0)[:4])


def with_info(controller: Controller, extra: Callable[[Observation], dict]) -> Controller:
    """The same controller with ``extra(obs)`` merged into its (dict) info at every step: a monitor
    that records something the controller does not compute — the hull's clearance to obstacles, a
    true state the controller cannot see — without touching its law."""

    def step(params, state, obs):
        tau, state, info = controller.step(params, state, obs)
        return tau, state, {**info, **extra(obs)}

    return Controller(controller.init, step)
