"""The mission as one ``lax.scan`` of :func:`~berthjax.mission.step.mission_step` (single- or multi-rate,
checkpointed per step, with an optional running fold)."""

from __future__ import annotations

from functools import partial

import jax

from ..allocation import pseudo_inverse
from ..reference_model import ref_model_matrices
from ..simulate import PlantState, Ship, StepReport, _join, _split
from .types import MissionGains, MissionParams, MissionState, MissionWorld
from .guidance import _guidance
from .step import mission_step, true_plant


def _scan(f, carry, length: int):
    """``lax.scan(f, carry, None, length)`` with the carry's small vectors (η, ν, τ, …) split into
    scalar components (:func:`berthjax.simulate._split`): vmapped, each component is then its own
    contiguous (batch,) array and XLA:CPU fuses the step into element-wise loops."""
    parts0, treedef = _split(carry)

    def g(parts, _):
        c, y = f(_join(parts, treedef), None)
        return _split(c)[0], y

    parts, ys = jax.lax.scan(g, parts0, None, length=length)
    return _join(parts, treedef), ys


@partial(jax.jit, static_argnames=("n_steps", "ideal", "record", "window", "guidance", "fold"))
def simulate_mission(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x0: PlantState, m0: MissionState,
                     rep0: StepReport | None = None, n_steps: int = 1000, dt=0.1, ideal: bool = False, record: bool = True,
                     window: int = 32, guidance: bool = True, fold=None, acc0=None):
    """Scan :func:`mission_step` ``n_steps`` times from (x0, m0, rep0); ``guidance=False`` for a
    mission in DP from the start (see :func:`mission_step`, :func:`needs_guidance`).

    ``fold(acc, rec) -> acc`` (with ``acc0``): a running reduction over the steps' records
    (:class:`MissionRecord`) carried by the scan — how the tuners score whole missions without
    storing them (with ``record=False`` only the fold's result is kept).  ``fold`` is static (a
    module-level function compiles once; a new lambda per call recompiles).

    Returns ((x, m, rep) final, MissionRecord stacked over the steps or None), and with a fold
    ((x, m, rep, acc) final, …).  Calling it again with the returned final carry continues the
    same mission exactly (segments)."""
    rep0 = StepReport.idle(x0.eta.dtype) if rep0 is None else rep0
    P = None if ideal else pseudo_inverse(ship.thrusters)
    mats = ref_model_matrices(gains.ref, dt)
    plant = true_plant(ship, world)  # once per scan, not once per step

    G = params.guidance_every
    if not (isinstance(G, int) and G >= 1):
        raise ValueError(f"guidance_every must be a whole number of steps >= 1, got {G!r}")
    if guidance and G > 1 and n_steps % G:
        raise ValueError(f"n_steps = {n_steps} is not a whole number of guidance periods (guidance_every = {G})")
    folding = fold is not None

    def body(carry, held):
        x, m, rep = carry[:3]
        x, m, rep, rec = mission_step(ship, world, gains, params, x, m, rep, dt, ideal, P, mats, window, plant, guidance, held)
        acc = (fold(carry[3], rec),) if folding else ()
        return (x, m, rep) + acc, (rec if record else None)

    carry0 = (x0, m0, rep0) + ((acc0,) if folding else ())
    # reverse mode: each step is recomputed in the backward pass from its carry (jax.checkpoint)
    # instead of storing its ~1,000 intermediates — a per-step residual store each, which on XLA:CPU
    # cost more than the recomputation (`berthjax bench`), and memory stays at the carry per step
    if G == 1 or not guidance:
        return _scan(jax.checkpoint(lambda c, _: body(c, None)), carry0, n_steps)

    def tick_body(carry, _):  # multi-rate: the guidance once, then G steps under its held set-points
        x, m = carry[0], carry[1]
        held = _guidance(ship, world, gains, params, x, m, m.k.astype(x.eta.dtype) * dt, G * dt, window)
        return _scan(jax.checkpoint(lambda c, _: body(c, held)), carry, G)

    carry, recs = _scan(jax.checkpoint(tick_body), carry0, n_steps // G)
    if record:
        recs = jax.tree_util.tree_map(lambda a: a.reshape((n_steps,) + a.shape[2:]), recs)
    return carry, recs
