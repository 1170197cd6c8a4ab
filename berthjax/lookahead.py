"""The predictive check of the re-planner (:mod:`berthjax.replan`): candidate decisions flown ahead in
the mission's own closed loop — the same compiled step, on the controllers' nominal model (no model
error, no gusts), in a world that holds only the obstacles sensed so far and the targets' tracks —
scored by the safety margin they keep."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import mission as M
from .batching import leaf_flags
from .reroute import stack_paths

__all__ = ["rollout", "check_rows", "host"]


def rollout(ship, world, gains, params, x, m, rep, ids, decided, mode, known_c, known_p, has_p, options, seg, dt, ideal, axes, block,
            mesh, new_path: bool = True, hold_at: dict | None = None) -> dict:
    """Predicted safety margin (m) over ``options.horizon_s`` — the smallest hull clearance less
    ``safe_clearance``, and with traffic the smallest hull-to-hull CPA less one ship length
    (``traffic_cpa``), whichever is less; ≥ 0 is safe — for missions ``ids`` flying
    their new route (``mode`` "route"), the new route slowed to ``options.slow_speed`` ("slow"), or a
    stop ("stop"); a paused ship resuming its new route from the DP hold slowed ("resume") or at
    speed ("resume-speed"); with ``new_path=False`` the present route as it is ("keep") or with its speed cap
    lifted ("lift"); or a ship held by DP whose set-point moves ("turn": to ``hold_at[i]``, a pose
    (north m, east m, ψ rad) — a turn on the spot where only ψ moves, a step off where the position does): the missions run the mission's own step (the same compiled program) on the
    controllers' nominal model (no model error, no gusts) in a world that holds only the obstacles
    sensed so far.  Only the missions ``ids`` are flown (:func:`check_rows`): a mission's rollout
    is bit-identical alone or in any batch (:mod:`berthjax.batching`), so the margins are those the
    whole batch would give, at the cost of the missions checked."""
    n = len(known_c)
    n_seg = max(1, int(round(options.horizon_s / (seg * dt))))
    sel = np.zeros(n, bool)
    sel[ids] = True
    w = world
    if new_path and mode not in ("stop", "turn"):  # the missions checked fly their new routes, the others their own
        base = jax.tree_util.tree_map(np.asarray, world.path)
        paths = [decided[i][0] if sel[i] else jax.tree_util.tree_map(lambda a, i=i: a[i], base) for i in range(n)]
        w = w.replace(path=stack_paths(paths))
    w = w.replace(model=jax.tree_util.tree_map(jnp.ones_like, world.model),
                  gusts=world.gusts.replace(std=jnp.zeros_like(world.gusts.std)),
                  circles=world.circles.replace(mask=jnp.asarray(known_c) & world.circles.mask))
    if has_p:
        w = w.replace(polygons=world.polygons.replace(mask=jnp.asarray(known_p) & world.polygons.mask))
    mh = jax.tree_util.tree_map(np.asarray, m)
    sl = jnp.asarray(sel)
    if mode == "turn":  # held by DP; its set-point moves (the heading: it turns about the hold point)
        hold = np.array(mh.hold)
        for i, pose in (hold_at or {}).items():
            hold[i] = pose
        m = m.replace(hold=jnp.asarray(hold, m.hold.dtype))
        new_path = False
    new_route = sl & (mode != "stop") & new_path
    if mode in ("resume", "resume-speed"):  # from the DP hold back to path following, slowed (or not)
        resume = sl
        m = m.replace(dp_on=jnp.where(resume, False, m.dp_on), integ=jnp.where(resume, 0.0, m.integ),
                      dwell=jnp.where(resume, 0.0, m.dwell), stop_reason=jnp.where(resume, M.STOP_NONE, m.stop_reason))
        mode = "slow" if mode == "resume" else "lift"
    if m.traffic is not None:
        m = m.replace(traffic=m.traffic.replace(min_cpa=jnp.full_like(m.traffic.min_cpa, jnp.inf)))
    mr = m.replace(min_clearance=jnp.full_like(m.min_clearance, jnp.inf),
                   idx=jnp.where(new_route, 0, m.idx), e_int=jnp.where(new_route, 0.0, m.e_int),
                   planned_c=jnp.where(new_route[:, None], jnp.asarray(known_c), m.planned_c),
                   planned_p=jnp.where(new_route[:, None], jnp.asarray(known_p), m.planned_p) if has_p else m.planned_p,
                   stop=jnp.where(sl, mode in ("stop", "turn"), m.stop),
                   u_cap=jnp.where(sl & (mode == "slow"), options.slow_speed,
                                   jnp.where(sl & (mode == "lift"), jnp.inf, m.u_cap)).astype(m.u_cap.dtype),
                   k_stop=jnp.asarray(mh.k + n_seg * seg, jnp.int32))
    xr, repr_ = x, rep
    rows = check_rows(ids, n, block, mesh)
    pos = {i: j for j, i in enumerate(ids)} if rows is not None else {i: i for i in ids}
    if rows is not None:  # the missions checked, alone (padded to whole blocks)
        take = lambda tree, ax: jax.tree_util.tree_map(lambda a, f: a[rows] if f else a, tree, leaf_flags(tree, ax))  # noqa: E731
        ship, w, gains, params = (take(t, ax) for t, ax in zip((ship, w, gains, params), axes))
        xr, mr = take(xr, 0), take(mr, 0)
        repr_ = None if repr_ is None else take(repr_, 0)
    for _ in range(n_seg):
        (xr, mr, repr_), _ = M.simulate_batch(ship, w, gains, params, xr, mr, repr_, n_steps=seg, dt=jnp.float32(dt), ideal=ideal,
                                              axes=axes, block=block, mesh=mesh)
    score = host(mr.min_clearance) - options.safe_clearance
    if mr.traffic is not None:  # and one ship length (options.traffic_cpa) hull to hull from every other ship
        L = float(ship.vessel.L) if options.traffic_cpa is None else options.traffic_cpa
        score = np.minimum(score, host(mr.traffic.min_cpa) - L)
    return {i: float(score[pos[i]]) for i in ids}


def check_rows(ids, n: int, block: int, mesh) -> np.ndarray | None:
    """The rows of a batch of ``n`` that a check of missions ``ids`` flies: ``ids`` padded with
    copies of the first to a whole number of blocks per device, that number rounded up to a power
    of two (so that a study compiles the check's program for a few batch shapes only); None — the
    whole batch, as it is — where that is no smaller, or across several processes (each holds only
    its own shards)."""
    if jax.process_count() > 1 or not len(ids):
        return None
    unit = block * (1 if mesh is None else int(mesh.devices.size))
    k = -(-len(ids) // unit)
    size = (1 << (k - 1).bit_length()) * unit
    if size >= -(-n // unit) * unit:
        return None
    ids = [int(i) for i in ids]
    return np.asarray(ids + [ids[0]] * (size - len(ids)))


def host(a) -> np.ndarray:
    """A (possibly sharded over processes) batch array as a numpy array; across several processes
    (``jax.distributed``) the shards are gathered from every host first.  The re-planner and the
    Monte-Carlo studies both read their batches through here."""
    if jax.process_count() > 1 and isinstance(a, jax.Array) and not a.is_fully_addressable:
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(a, tiled=True))
    return np.asarray(a)
