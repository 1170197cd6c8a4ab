"""Plain-JSON checkpoints of a tuner's state (parameter pytree + optax state + history).

Never pickle.  A checkpoint is ``{"format": 2, "identity": {...}, "step": k, "leaves": [...],
"history": [...], "sha256": "..."}``: the pytree leaves as nested lists, the run's identity (which
tuner, its configuration — seed, batch, steps, … — and the berthjax version), and a SHA-256 over
the rest.  It is written to a temporary file in the same directory, flushed and fsynced, then
renamed into place (and the directory fsynced), so a kill leaves the old checkpoint or the new one,
never half of one.  Loading trusts nothing: a file that is not such an object, fails its checksum,
belongs to another run (another tuner, seed, batch, step count, …), does not match the tuner's
pytree, holds non-finite numbers, or whose history does not match its step, is a
:class:`CheckpointError` — one line naming the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["CheckpointError", "save_checkpoint", "load_checkpoint", "run_identity"]

FORMAT = 2


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from (one-line message naming the file)."""


def run_identity(tuner: str, cfg) -> dict:
    """What makes two runs the same run: the tuner's name, every field of its config but where and
    how often it checkpoints, and the berthjax version."""
    from dataclasses import fields

    from berthjax import __version__

    ident = {"tuner": tuner, "version": __version__}
    for f in fields(cfg):
        if f.name not in ("checkpoint_path", "checkpoint_every"):
            v = getattr(cfg, f.name)
            ident[f.name] = v if isinstance(v, (bool, int, float, str)) or v is None else repr(v)
    return ident


def _digest(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, allow_nan=True).encode()).hexdigest()


def save_checkpoint(path: str, k: int, theta, opt_state, history: list, identity: dict | None = None) -> None:
    """Write step ``k``'s (theta, opt_state), the history and the run's identity to ``path``
    atomically and durably (temporary file, fsync, rename, fsync of the directory)."""
    leaves = [np.asarray(x).tolist() for x in jax.tree_util.tree_leaves((theta, opt_state))]
    payload = {"format": FORMAT, "identity": identity or {}, "step": int(k), "leaves": leaves, "history": history}
    payload["sha256"] = _digest(payload)
    directory = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(directory, f".{os.path.basename(path)}.tmp")
    with open(tmp, "w") as f:
        json.dump(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:  # a file system without directory fsync
        pass


def _finite(v) -> bool:
    if isinstance(v, list):
        return all(_finite(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def load_checkpoint(path: str, theta, opt_state, identity: dict | None = None):
    """(step, theta, opt_state, history) from ``path``; ``theta``/``opt_state`` give the structure,
    ``identity`` (see :func:`run_identity`) the run it must belong to."""
    where = f"checkpoint {path}"
    try:
        with open(path) as f:
            raw = json.load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{where}: cannot be read ({e.__class__.__name__})") from None
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{where}: not valid JSON (line {e.lineno})") from None
    if not isinstance(raw, dict):
        raise CheckpointError(f"{where}: not a checkpoint (a JSON {type(raw).__name__}, not an object)")
    missing = [k for k in ("format", "identity", "step", "leaves", "history", "sha256") if k not in raw]
    if missing:
        raise CheckpointError(f"{where}: not a checkpoint of this berthjax (no '{missing[0]}')")
    if raw["format"] != FORMAT:
        raise CheckpointError(f"{where}: format {raw['format']!r}, this berthjax reads format {FORMAT}")
    body = {k: v for k, v in raw.items() if k != "sha256"}
    if _digest(body) != raw["sha256"]:
        raise CheckpointError(f"{where}: checksum mismatch (the file was changed or is damaged)")
    if identity is not None:
        have = raw["identity"] if isinstance(raw["identity"], dict) else {}
        for key in sorted(set(identity) | set(have)):
            if have.get(key) != identity.get(key):
                raise CheckpointError(f"{where}: written by another run ({key} = {have.get(key)!r}, this run has "
                                      f"{identity.get(key)!r}); resume with the same settings or start afresh")
    ref_leaves, treedef = jax.tree_util.tree_flatten((theta, opt_state))
    leaves_raw, step, history = raw["leaves"], raw["step"], raw["history"]
    if not isinstance(leaves_raw, list) or len(leaves_raw) != len(ref_leaves):
        raise CheckpointError(f"{where}: does not match this tuner (leaf count)")
    if isinstance(step, bool) or not isinstance(step, int) or step < 0:
        raise CheckpointError(f"{where}: step must be a whole number >= 0, got {step!r}")
    if not isinstance(history, list) or len(history) != step:
        raise CheckpointError(f"{where}: its history holds {len(history) if isinstance(history, list) else '?'} steps, "
                              f"its step says {step}")
    leaves = []
    for i, (v, r) in enumerate(zip(leaves_raw, ref_leaves)):
        if not _finite(v) and not (isinstance(v, list) and not v):
            raise CheckpointError(f"{where}: leaf {i} holds a non-finite or non-numeric value")
        a = np.asarray(v, dtype=np.asarray(r).dtype)
        if a.size != np.size(r):
            raise CheckpointError(f"{where}: leaf {i} has {a.size} numbers, this tuner's has {np.size(r)}")
        leaves.append(jnp.asarray(a.reshape(np.shape(r))))
    theta, opt_state = jax.tree_util.tree_unflatten(treedef, leaves)
    return step, theta, opt_state, history
