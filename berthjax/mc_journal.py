"""The chunk journal of a Monte-Carlo study: what lets a killed study resume where it stopped.

:func:`berthjax.montecarlo.run_montecarlo` with ``journal=PATH`` appends one JSON line per finished
chunk — its samples' statuses, step counts, metrics, sampled parameters, obstacle-field verdicts,
stop reasons and kept tracks — flushed and fsynced, after a header line naming the study.  With
``resume=True`` the chunks already in the journal are read back instead of run again; since every
sample depends only on the seed and its index (:func:`berthjax.montecarlo.sample_spec`) and the
chunks always have the same shape, the resumed study's results equal those of one uninterrupted
run, bit for bit (its ``runtime_s`` counts the resumed run only).

The header holds the study's identity: a SHA-256 of the scenario (as :func:`~berthjax.scenario_file.spec_to_toml`
writes it), the distributions, the sample count, seed, chunk, block, actuators, tracks kept,
segment length, the gains, the mission parameters and the berthjax version.  A journal of another
study, or one that is not a journal, is a one-line :class:`JournalError` naming the file.  A last
line cut short by the kill is dropped (that chunk runs again); every other line carries its own
checksum.
"""

from __future__ import annotations

import hashlib
import json
import math
import os

import jax
import numpy as np

__all__ = ["JournalError", "study_identity", "Journal", "FORMAT"]

FORMAT = "berthjax-montecarlo-journal/1"


class JournalError(ValueError):
    """A journal that does not belong to this study or is damaged (one line, naming the file)."""


def study_identity(prep, mc, samples: int, seed: int, chunk: int, block: int, ideal: bool, keep_tracks: int, segment_s: float) -> str:
    """SHA-256 (hex) of everything that decides a study's per-sample results."""
    from . import __version__
    from .scenario_file import spec_to_toml

    h = hashlib.sha256()
    h.update(json.dumps({"version": __version__, "scenario": spec_to_toml(prep.spec), "distributions": mc.as_dict(),
                         "samples": samples, "seed": seed, "chunk": chunk, "block": block, "ideal": bool(ideal),
                         "keep_tracks": keep_tracks, "segment_s": segment_s}, sort_keys=True).encode())
    for leaf in jax.tree_util.tree_leaves((prep.gains, prep.params, prep.world)):
        a = np.asarray(leaf)
        h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return h.hexdigest()


def _clean(x):
    """JSON-safe: NaN → None, numpy scalars and arrays → Python numbers and lists."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_clean(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _line(record: dict) -> str:
    body = json.dumps(_clean(record), sort_keys=True, separators=(",", ":"))
    return json.dumps({"sha256": hashlib.sha256(body.encode()).hexdigest(), "chunk": json.loads(body)}, separators=(",", ":"))


class Journal:
    """An open journal: :attr:`chunks` (the records read back on resume, in order), :meth:`append`."""

    def __init__(self, path: str, identity: str, resume: bool):
        self.path = path
        self.chunks: list[dict] = []
        if resume:
            self.chunks = self._read(identity)
            with open(path, "r+") as f:  # drop a cut-short last line, keep the good ones
                good = f.readlines()[: 1 + len(self.chunks)]
                f.seek(0)
                f.writelines(good)
                f.truncate()
                f.flush()
                os.fsync(f.fileno())
        else:
            with open(path, "w") as f:
                f.write(json.dumps({"format": FORMAT, "identity": identity}) + "\n")
                f.flush()
                os.fsync(f.fileno())

    def _read(self, identity: str) -> list[dict]:
        try:
            with open(self.path) as f:
                lines = f.read().split("\n")
        except FileNotFoundError:
            raise JournalError(f"journal {self.path}: not found (nothing to resume)") from None
        except (OSError, UnicodeDecodeError) as e:
            raise JournalError(f"journal {self.path}: cannot be read ({e})") from None
        try:
            head = json.loads(lines[0])
        except json.JSONDecodeError:
            head = None
        if not isinstance(head, dict) or head.get("format") != FORMAT:
            raise JournalError(f"journal {self.path}: not a berthjax Monte-Carlo journal")
        if head.get("identity") != identity:
            raise JournalError(f"journal {self.path}: written by another study (scenario, distributions, samples, seed, "
                               "chunk, block, gains or version differ); remove it to start afresh")
        body = [ln for ln in lines[1:] if ln.strip()]
        out = []
        for n, ln in enumerate(body):
            try:
                rec = json.loads(ln)
                chunk = rec["chunk"]
                ok = hashlib.sha256(json.dumps(chunk, sort_keys=True, separators=(",", ":")).encode()).hexdigest() == rec["sha256"]
            except (json.JSONDecodeError, KeyError, TypeError):
                ok = False
            if not ok:
                if n == len(body) - 1:  # the line the kill cut short: run that chunk again
                    break
                raise JournalError(f"journal {self.path}: line {n + 2} is damaged")
            out.append(chunk)
        return out

    def append(self, record: dict) -> None:
        with open(self.path, "a") as f:
            f.write(_line(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
