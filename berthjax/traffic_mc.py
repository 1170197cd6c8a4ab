"""Monte-Carlo over random single-ship encounters: how often does the own ship pass a target
safely and by the rules?

Each sample is one target ship, drawn from its own PRNG stream (``numpy.random.default_rng((seed,
i))``, so a sample does not depend on the chunk size or the device count) to meet the own
ship's track point after t_meet s on a random course, at a random speed, with its track shifted
sideways by a random CPA jitter, so every kind of encounter (head-on, crossings from every
bearing, overtaking, being overtaken) and every miss distance from a collision course to a wide
pass occurs.  The own ship starts at the origin heading north at 4 m/s on a straight path, as in
:func:`berthjax.encounter.encounter`; the batch runs through
:func:`berthjax.encounter.encounter_batch` (one compiled function, chunks sharded over the
devices).

A sample succeeds when the own ship does not collide, the hull-to-hull CPA is at least one ship
length, and its manoeuvre is COLREGS-compliant (the ``compliant`` flag of ``result.json``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from .encounter import encounter_batch

__all__ = ["EncounterMCSpec", "sample_encounter", "run_encounter_mc"]


@dataclass(frozen=True)
class EncounterMCSpec:
    """Distributions (uniform on the ranges; degrees, m, s, m/s): the target's course relative to
    the own ship's, its speed, the meeting time, the sideways shift of its track (CPA jitter) and
    its length (beam = length / 7); the own ship's speed, the simulated duration, and the least
    centre distance at the start (closer draws are redrawn from the same stream)."""

    course_deg: tuple[float, float] = (0.0, 360.0)
    speed: tuple[float, float] = (1.0, 6.0)
    t_meet: tuple[float, float] = (600.0, 1200.0)
    cpa_jitter: tuple[float, float] = (-400.0, 400.0)
    length: tuple[float, float] = (100.0, 300.0)
    own_speed: float = 4.0
    duration: float = 2100.0
    min_start_distance: float = 1500.0


def sample_encounter(spec: EncounterMCSpec, seed: int, i: int) -> dict:
    """Sample ``i`` of the study with ``seed``: one target dict (north, east, course_deg, speed,
    length, beam) plus the drawn t_meet_s and cpa_jitter_m."""
    rng = np.random.default_rng((int(seed), int(i)))
    for _ in range(100):
        course = rng.uniform(*spec.course_deg)
        u = rng.uniform(*spec.speed)
        tm = rng.uniform(*spec.t_meet)
        jit = rng.uniform(*spec.cpa_jitter)
        length = rng.uniform(*spec.length)
        c = math.radians(course)
        meet = np.array([spec.own_speed * tm, 0.0])
        start = meet - u * tm * np.array([math.cos(c), math.sin(c)]) + jit * np.array([-math.sin(c), math.cos(c)])
        if math.hypot(*start) >= spec.min_start_distance:
            break
    return dict(north=float(start[0]), east=float(start[1]), course_deg=float(course % 360.0), speed=float(u),
                length=float(length), beam=float(length / 7.0), t_meet_s=float(tm), cpa_jitter_m=float(jit))


def _worst_case(spec: EncounterMCSpec, seed: int, i: int, status, cpa, compliant, rules, actions) -> dict:
    """Sample ``i``'s entry of ``worst_cases`` (its target drawn again: the draws are per sample)."""
    d = sample_encounter(spec, seed, i)
    return {"sample": i, "status": str(status[i]), "min_cpa_m": float(cpa[i]), "compliant": bool(compliant[i]), "rule": str(rules[i]),
            "own_action": actions[i], "target": {k: d[k] for k in ("north", "east", "course_deg", "speed", "length", "beam")},
            "t_meet_s": d["t_meet_s"], "cpa_jitter_m": d["cpa_jitter_m"]}


def _pct(a: np.ndarray) -> dict:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {k: None for k in ("p1", "p5", "p50", "p95", "min", "max")}
    q = np.percentile(a, [1, 5, 50, 95])
    return {"p1": float(q[0]), "p5": float(q[1]), "p50": float(q[2]), "p95": float(q[3]), "min": float(a.min()), "max": float(a.max())}


def run_encounter_mc(samples: int, seed: int = 0, chunk: int = 512, spec: EncounterMCSpec | None = None, mesh=None,
                     ship_length: float = 294.0, worst: int = 5, progress=None, method: str = "sbmpc") -> dict:
    """Run the study; returns the summary dict (``mc.json``) with the per-sample table under
    ``"per_sample"`` (lists) and the ``worst`` samples (lowest CPA first, failures first)."""
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    spec = EncounterMCSpec() if spec is None else spec
    keys = ("north", "east", "course_deg", "speed", "length", "beam")
    C = min(chunk, samples)
    status = np.empty(samples, object)
    cpa = np.full(samples, np.nan)
    compliant = np.zeros(samples, bool)
    dev = np.full(samples, np.nan)
    rules = np.empty(samples, object)
    actions = np.empty(samples, object)
    drawn = {k: np.zeros(samples) for k in ("course_deg", "speed", "t_meet_s", "cpa_jitter_m", "bearing_deg")}
    t0 = time.perf_counter()
    for c0 in range(0, samples, C):  # drawn per chunk: memory follows the chunk, not the study
        ids = range(c0, min(samples, c0 + C))
        draws = [sample_encounter(spec, seed, i) for i in ids]
        res = encounter_batch([[{k: d[k] for k in keys}] for d in draws], duration=spec.duration, speed=spec.own_speed, chunk=C,
                              method=method, mesh=mesh, pad_to=C)
        for i, d, r in zip(ids, draws, res):
            status[i], compliant[i], rules[i] = r["status"], r["compliant"], r["encounters"][0]["rule"]
            actions[i] = r["encounters"][0]["own_action"]
            cpa[i] = r["min_cpa_m"] if r["min_cpa_m"] is not None else np.nan
            dev[i] = r["cross_track_max_m"] if r["cross_track_max_m"] is not None else np.nan
            for k in ("course_deg", "speed", "t_meet_s", "cpa_jitter_m"):
                drawn[k][i] = d[k]
            drawn["bearing_deg"][i] = math.degrees(math.atan2(d["east"], d["north"]))
        if progress is not None:
            progress(min(samples, c0 + C), samples)
    runtime = time.perf_counter() - t0
    status, rules = status.astype(str), rules.astype(str)
    no_coll = status == "passed"
    wide = cpa >= ship_length
    ok = no_coll & wide & compliant
    by_rule = {}
    for rule in sorted(set(rules)):
        sel = rules == rule
        by_rule[rule] = {"samples": int(sel.sum()), "success_rate": float(ok[sel].mean()), "collisions": int((~no_coll[sel]).sum()),
                         "cpa_below_L": int((no_coll & ~wide)[sel].sum()), "not_compliant": int((~compliant[sel]).sum()),
                         "min_cpa_m": float(np.nanmin(cpa[sel]))}
    order = np.lexsort((np.nan_to_num(cpa, nan=-1e9), ok))  # failures first, then by CPA
    n_dev = 1 if mesh is None else int(mesh.devices.size)
    steps = samples * int(round(spec.duration / 0.1))
    return {
        "study": "random single-ship encounters",
        "method": method,
        "samples": samples,
        "seed": seed,
        "chunk": min(chunk, samples),
        "spec": asdict(spec),
        "success_rate": float(ok.mean()),
        "success": "no collision, hull-to-hull CPA >= one ship length, COLREGS-compliant",
        "collision_free_rate": float(no_coll.mean()),
        "cpa_at_least_L_rate": float(wide.mean()),
        "compliant_rate": float(compliant.mean()),
        "status_counts": {s: int((status == s).sum()) for s in sorted(set(status))},
        "collisions": int((status == "collided").sum()),
        "by_rule": by_rule,
        "min_cpa_m": _pct(cpa),
        "cross_track_max_m": _pct(dev),
        "runtime_s": runtime,
        "vessel_steps_per_s": steps / runtime,
        "devices": n_dev,
        "worst_cases": [_worst_case(spec, seed, int(i), status, cpa, compliant, rules, actions) for i in order[:worst]],
        "per_sample": {"status": status.tolist(), "min_cpa_m": cpa.tolist(), "compliant": compliant.tolist(), "rule": rules.tolist(),
                       **{k: v.tolist() for k, v in drawn.items()}},
    }
