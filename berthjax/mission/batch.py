"""Batches of missions: blocks of :data:`BLOCK` side by side (``vmap``), blocks one after another,
sharded over devices (``shard_map``) — the same compiled block whether a mission runs alone or among
ten thousand."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from ..batching import in_blocks
from ..simulate import PlantState, Ship, StepReport
from .types import MissionGains, MissionParams, MissionState, MissionWorld, TRANSIT
from .step import mission_init
from .scan import simulate_mission


# ---------------------------------------------------------------------------------------------- batches
BLOCK = 8
"""Missions are always computed in blocks of this many, side by side (``vmap``), blocks one after
another (``lax.map``).  XLA:CPU may order floating-point operations differently for different batch
shapes, so the *same* compiled block shape is what makes a mission's trajectory bit-identical
whether it runs alone (padded to one block), inside a batch of ten thousand, or with any chunk size."""


WORLD_AXES = MissionWorld(path=None, circles=0, polygons=0, land=None, berth_initial=0, berth_final=0, env=0, perimeter=None,
                          model=0, gusts=0)
"""Default batch axes of a world: obstacles, berth poses, weather and model error per mission; the
path, the land field and the hull samples shared (one plan, one harbour)."""


def simulate_batch(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x0: PlantState, m0: MissionState,
                   rep0: StepReport | None = None, n_steps: int = 1000, dt=0.1, ideal: bool = False, record: bool = False,
                   window: int = 32, axes=(None, WORLD_AXES, None, None), block: int = BLOCK, mesh=None, guidance: bool = True):
    """:func:`simulate_mission` for a batch of N missions (leading axis on x0, m0, rep0 and on the
    ship / world / gains / params leaves marked 0 in ``axes``), in blocks of ``block``; with a
    ``mesh`` (a 1-D :class:`jax.sharding.Mesh`) the blocks are spread over its devices.

    Returns ((x, m, rep) final, records or None), each with the leading axis N.  Mission i's
    result does not depend on N, on its position in the batch, on its companions, nor on the
    number of devices.

    ``rep0`` None (a mission's first segment) is the idle report (:meth:`StepReport.idle`), made
    here, outside the compiled program: the first segment and every later one then run the *same*
    program (one compilation per batch shape, not two).  Across several processes it is made
    inside, where each process holds only its shards."""
    if rep0 is None and jax.process_count() == 1:
        n = jax.tree_util.tree_leaves(x0)[0].shape[0]
        rep0 = idle_reports(n, jnp.dtype(x0.eta.dtype))
    return _simulate_batch(ship, world, gains, params, x0, m0, rep0, n_steps=n_steps, dt=dt, ideal=ideal, record=record, window=window,
                           axes=axes, block=block, mesh=mesh, guidance=guidance)


def after_segment(done: int, x: PlantState, m: MissionState, rec, *, recs, on_segment, progress, n_total: int, dt: float) -> None:
    """What a driver that scans a batch in segments (:mod:`berthjax.replan`, :mod:`berthjax.mission.mpc`)
    does after each one: ``on_segment(done, x, m)`` if given, the segment's record copied to the host into
    ``recs`` (None: not recording), and ``progress(simulated s, total s)`` if given."""
    if on_segment is not None:
        on_segment(done, x, m)
    if recs is not None:
        recs.append(jax.device_get(rec))
    if progress is not None:
        progress(min(done, n_total) * dt, n_total * dt)


def idle_reports(n: int, dtype) -> StepReport:
    """N idle step reports (:meth:`StepReport.idle`, leading axis N): a batch's report before its first step."""
    one = StepReport.idle(dtype)
    return jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + jnp.shape(a)), one)


@partial(jax.jit, static_argnames=("n_steps", "ideal", "record", "window", "axes", "block", "mesh", "guidance"))
def _simulate_batch(ship, world, gains, params, x0, m0, rep0, n_steps, dt, ideal, record, window, axes, block, mesh, guidance):
    n = jax.tree_util.tree_leaves(x0)[0].shape[0]
    rep0 = jax.vmap(lambda _: StepReport.idle(x0.eta.dtype))(jnp.arange(n)) if rep0 is None else rep0

    def one(s_, w, g, p, x, m, r):
        return simulate_mission(s_, w, g, p, x, m, r, n_steps=n_steps, dt=dt, ideal=ideal, record=record, window=window,
                                guidance=guidance)

    return in_blocks(one, (ship, world, gains, params, x0, m0, rep0), tuple(axes) + (0, 0, 0), block, mesh)


def needs_guidance(m0: MissionState) -> bool:
    """Whether missions starting from ``m0`` (one, or a batch; concrete values) can ever need path
    following: False when every one is in DP already (DP never hands back), so that
    :func:`simulate_mission` / :func:`simulate_batch` can run with ``guidance=False``."""
    import numpy as np

    return not bool(np.all(np.asarray(m0.dp_on)))


@partial(jax.jit, static_argnames=("start_phase", "axes", "block", "mesh"))
def init_batch(ship: Ship, world: MissionWorld, gains: MissionGains, x0: PlantState, k_stop, start_phase: int = TRANSIT,
               axes=(None, WORLD_AXES, None), block: int = BLOCK, mesh=None):
    """:func:`mission_init` for a batch (leading axis on x0), computed in the same blocks as
    :func:`simulate_batch` so that a mission's initial state, too, is bit-identical alone or in a batch."""
    n = jax.tree_util.tree_leaves(x0)[0].shape[0]
    ks = jnp.broadcast_to(jnp.asarray(k_stop, jnp.int32), (n,))

    def one(s_, w, g, x, k):
        return mission_init(s_, w, g, x, start_phase, 0).replace(k_stop=k)

    return in_blocks(one, (ship, world, gains, x0, ks), tuple(axes) + (0, 0), block, mesh)
