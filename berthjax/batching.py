"""Batching: many rollouts side by side on one device and over several — the one place where
berthjax decides how a batch is laid out, used by the mission (:mod:`berthjax.mission.batch`), the
Monte-Carlo study and the encounter simulator (:func:`berthjax.encounter.encounter_batch`).

A batch is padded to whole *blocks*; each block is ``vmap``-ed, blocks run one after another
(``lax.map``) and, with a 1-D device mesh (:func:`device_mesh`), the blocks are split over its
devices (``jax.shard_map`` on the mesh's axis).  XLA:CPU may order floating-point operations
differently for different batch shapes, so keeping the *block* shape fixed is what makes a
rollout's result bit-identical alone, among ten thousand, with any chunk size or device count.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["device_mesh", "leaf_flags", "in_blocks"]


def device_mesh(devices=None):
    """A 1-D mesh over ``devices`` (default all of ``jax.devices()``), or None for one device."""
    devices = jax.devices() if devices is None else devices
    if len(devices) <= 1:
        return None
    return jax.sharding.Mesh(np.array(devices), ("mc",))


def leaf_flags(tree, axes):
    """A pytree like ``tree`` with True at the leaves that carry a batch axis (``axes`` is a prefix:
    None = shared, 0 = batched, or a dataclass of those)."""
    if axes is None or axes == 0:
        return jax.tree_util.tree_map(lambda _: axes == 0, tree)
    return jax.tree_util.tree_map(lambda ax, sub: leaf_flags(sub, ax), axes, tree, is_leaf=lambda x: x is None or x == 0)


def in_blocks(fn, args, axes, block: int, mesh):
    """Apply ``fn(*args)`` to a batch: leaves flagged by ``axes`` carry the batch on axis 0, the
    rest are shared.  The batch is padded to whole blocks of ``block`` (copies of item 0), each
    block is ``vmap``-ed, blocks run one after another (``lax.map``) — and, with a ``mesh``, the
    blocks are split over its devices (``jax.shard_map`` on the mesh's first axis)."""
    leaves, treedef = jax.tree_util.tree_flatten(args)
    flags = jax.tree_util.tree_leaves(tuple(leaf_flags(a, ax) for a, ax in zip(args, axes)))
    assert len(flags) == len(leaves)
    n = next(a.shape[0] for a, f in zip(leaves, flags) if f)
    B = block
    nd = 1 if mesh is None else mesh.devices.size
    nb = -(-n // (B * nd)) * nd
    n_pad = nb * B

    def pad_block(a):
        k = n_pad - a.shape[0]
        a = a if k == 0 else jnp.concatenate([a, jnp.repeat(a[:1], k, axis=0)], axis=0)
        return a.reshape((nb, B) + a.shape[1:])

    mapped = [pad_block(a) for a, f in zip(leaves, flags) if f]
    shared = [a for a, f in zip(leaves, flags) if not f]
    in_axes = jax.tree_util.tree_unflatten(treedef, [0 if f else None for f in flags])
    vm = jax.vmap(fn, in_axes=in_axes)

    def blocks(mapped_, shared_):
        def block_fn(items):
            it, sh = iter(items), iter(shared_)
            full = [next(it) if f else next(sh) for f in flags]
            return vm(*jax.tree_util.tree_unflatten(treedef, full))

        return jax.lax.map(block_fn, mapped_)

    if mesh is None:
        out = blocks(mapped, shared)
    else:
        from jax.sharding import PartitionSpec as P
        spec = P(mesh.axis_names[0])
        out = jax.shard_map(blocks, mesh=mesh, in_specs=(spec, P()), out_specs=spec, check_vma=False)(mapped, shared)
    return jax.tree_util.tree_map(lambda a: a.reshape((n_pad,) + a.shape[2:])[:n], out)
