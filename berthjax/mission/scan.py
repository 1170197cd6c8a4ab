"""The mission through the one closed loop of berthjax (:func:`berthjax.simulate.closed_loop`): its law,
supervisor and weather from :mod:`~berthjax.mission.step`, single- or multi-rate, checkpointed per step,
with an optional running fold."""

from __future__ import annotations

from functools import partial

import jax

import jax.numpy as jnp

from ..reference_model import ref_model_matrices
from ..simulate import PlantState, Ship, StepReport, closed_loop
from .types import MissionGains, MissionParams, MissionState, MissionWorld
from .guidance import _guidance
from .step import mission_law, mission_supervisor, mission_weather, true_plant


@partial(jax.jit, static_argnames=("n_steps", "ideal", "record", "window", "guidance", "fold"))
def simulate_mission(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x0: PlantState, m0: MissionState,
                     rep0: StepReport | None = None, n_steps: int = 1000, dt=0.1, ideal: bool = False, record: bool = True,
                     window: int = 32, guidance: bool = True, fold=None, acc0=None):
    """Run the mission ``n_steps`` steps from (x0, m0, rep0) through the one closed loop,
    :func:`berthjax.simulate.closed_loop`: the law :func:`mission_law` (multi-rate: its guidance a
    ``tick`` every ``params.guidance_every`` steps), the true plant in the gusting weather, the
    supervisor :func:`mission_supervisor`, every step checkpointed.  ``guidance=False`` for a
    mission in DP from the start (see :func:`mission_step`, :func:`needs_guidance`).

    ``fold(acc, rec) -> acc`` (with ``acc0``): a running reduction over the steps' records
    (:class:`MissionRecord`) carried by the scan — how the tuners score whole missions without
    storing them (with ``record=False`` only the fold's result is kept).  ``fold`` is static (a
    module-level function compiles once; a new lambda per call recompiles).

    Returns ((x, m, rep) final, MissionRecord stacked over the steps or None), and with a fold
    ((x, m, rep, acc) final, …).  Calling it again with the returned final carry continues the
    same mission exactly (segments)."""
    rep0 = StepReport.idle(x0.eta.dtype) if rep0 is None else rep0
    mats = ref_model_matrices(gains.ref, dt)
    G = params.guidance_every
    if not (isinstance(G, int) and G >= 1):
        raise ValueError(f"guidance_every must be a whole number of steps >= 1, got {G!r}")
    if guidance and G > 1 and n_steps % G:
        raise ValueError(f"n_steps = {n_steps} is not a whole number of guidance periods (guidance_every = {G})")
    multi = guidance and G > 1
    law = mission_law(ship, world, gains, params, dt, mats, window, guidance, multi)
    supervise = mission_supervisor(ship, world, params, dt, multi)
    tick, c0 = None, m0
    if multi:  # the guidance once a tick, its set-points held over the next G steps (ILOS integrated over G·dt)
        def guide(t, x, m):
            return _guidance(ship, world, gains, params, x, m, t, G * dt, window)

        def hold_guidance(t, x, c, _report):
            return (c[0], guide(t, x, c[0]))

        tick = hold_guidance
        shape = jax.eval_shape(guide, jnp.zeros((), x0.eta.dtype), x0, m0)
        c0 = (m0, jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shape))  # overwritten by the first tick
    f = None if fold is None else (lambda acc, k, t, x, rep, rec: fold(acc, rec))
    # reverse mode: each step is recomputed in the backward pass from its carry (jax.checkpoint)
    # instead of storing its ~1,000 intermediates — a per-step residual store each, which on XLA:CPU
    # cost more than the recomputation (`berthjax bench`), and memory stays at the carry per step
    res = closed_loop(true_plant(ship, world), x0, law, c0, n_steps, mission_weather(world), dt, ideal,
                      "info" if record else False, True, f, acc0, report0=rep0, k0=m0.k, thrust_scale=world.model.thrust,
                      supervisor=supervise, every=G if multi else 1, tick=tick)
    m = res.state[0] if multi else res.state
    return (res.x, m, res.report) + ((res.acc,) if fold is not None else ()), res.trajectory
