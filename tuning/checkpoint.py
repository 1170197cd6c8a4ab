"""Plain-JSON checkpoints of a tuner's state (parameter pytree + optax state + history).

Never pickle: a checkpoint is ``{"step": k, "leaves": [...], "history": [...]}`` with the pytree
leaves as nested lists, written atomically (temporary file + rename); loading checks it against
the tuner's own pytree structure, so a checkpoint of another tuner is a clear error.
"""

from __future__ import annotations

import json
import os

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["save_checkpoint", "load_checkpoint"]


def save_checkpoint(path: str, k: int, theta, opt_state, history: list) -> None:
    """Write step ``k``'s (theta, opt_state) and the history to ``path`` atomically."""
    leaves = [np.asarray(x).tolist() for x in jax.tree_util.tree_leaves((theta, opt_state))]
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump({"step": k, "leaves": leaves, "history": history}, f)
    os.replace(tmp, path)


def load_checkpoint(path: str, theta, opt_state):
    """(step, theta, opt_state, history) from ``path``; ``theta``/``opt_state`` give the structure."""
    with open(path) as f:
        raw = json.load(f)
    ref_leaves, treedef = jax.tree_util.tree_flatten((theta, opt_state))
    if len(raw.get("leaves", [])) != len(ref_leaves):
        raise ValueError(f"checkpoint {path} does not match this tuner (leaf count)")
    leaves = [jnp.asarray(np.asarray(v, dtype=np.asarray(r).dtype).reshape(np.shape(r))) for v, r in zip(raw["leaves"], ref_leaves)]
    theta, opt_state = jax.tree_util.tree_unflatten(treedef, leaves)
    return int(raw["step"]), theta, opt_state, raw["history"]
