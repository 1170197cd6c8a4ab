"""Tuning the harbour avoidance through whole missions: the gradient MPC's cost on random
unforeseen-obstacle fields of a shipped port (issue 21, item 2).

**What is tuned.**  The margins and weights of the gradient MPC's cost (:mod:`berthjax.gradient_mpc`,
:data:`~berthjax.gradient_mpc.TUNABLE`): the obstacle and land clearances of its barrier d_safe,
d_land (m) and the barrier's softness s (m), and the weights of the detour, the speed deficit and
the schedule's smoothness w_path, w_speed, w_smooth — each bounded by a logistic transform in log
space within :data:`BOUNDS`.  The result is a gains file's ``[gmpc]`` table (``MissionGains.gmpc``),
so ``berthjax run FILE --gains tuned.toml`` for a scenario with ``avoidance = "gmpc"`` flies exactly
the loop that was scored.

**Through which loop.**  Every candidate is flown as whole harbour missions —
:func:`berthjax.field_missions.fly_gmpc`, i.e. :func:`berthjax.mission.mpc.run_batch`, the loop of
``berthjax run`` for such a scenario: the plan, path following, the MPC's decision every 30 s, its
pauses and stops, berthing by DP, thrust allocation, for the scenario's whole duration — on the
training fields of :func:`berthjax.field_missions.field_set` (the robustness study's draw).  The loop
is a host loop between segments with an inner optimisation (the MPC's own Adam steps) and discrete
decisions (engage, pause, resume, stop), so it has no useful derivative with respect to these
parameters: the gradient tuner here uses the **zeroth-order randomised-smoothing estimate**
(:mod:`berthjax.tuning.estimators`, after Suh, Simchowitz, Zhang & Tedrake, ICML 2022) — the
gradient of E_w[L(θ + σw)], estimated from antithetic pairs per field,

    ĝ = (1 / F·P) Σ_f Σ_j [L_f(θ + σ w_fj) − L_f(θ − σ w_fj)] / (2σ) · w_fj,   w_fj ~ N(0, I),

with σ annealed by a cosine — which on the VPM's switched loss was the estimator that followed the
loss (README, "Gradients that see the switches").  Every mission of a step is flown side by side in
one batch (each with its own parameters), so a step costs one batch of F·(1 + 2P) missions: the F
at θ (the hard loss recorded) and the 2·F·P perturbed ones.  Random search and CMA-ES get the same
batches: 1 + 2P candidates on the same F fields per batch.

**Loss per mission** (dimensionless, the hard loop's): soft collision penalty
10·softplus((20 m − c)/5 m) on the hull's smallest clearance c to the unforeseen obstacles (20 m:
the harbour-avoidance issue's target) and the same, weighted ``land_weight`` (default 10; 0 gives
the loss of the first comparison, ``docs/tune_harbour/report.json``), on the hull's smallest
clearance to land in transit (:func:`berthjax.field_missions.land_clearance`; the issue's "land
clearance ≥ 20 m while avoiding"); a stop penalty of 5 for a passable field not berthed
(stopped, collided or timed out: a missed passage); the detour d/1000 m from the original plan
(:func:`berthjax.field_missions.detours`); the time T/3000 s to berth (the duration if it did
not).  The loss of a candidate is its mean over the fields — of one port, or of several
(:func:`tune_harbour` takes a list of field sets: the same field indices on each).

**Resume.**  The checkpoint (:mod:`berthjax.tuning.checkpoint`, plain JSON) holds every batch's
per-mission losses; a resumed run replays them through the method (Adam's steps, the random
draws, CMA-ES's ask/tell) without flying them again, so it ends identical to an uninterrupted run.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import jax.numpy as jnp
import numpy as np
import optax

from berthjax.field_missions import FieldSet, fly_gmpc
from berthjax.gradient_mpc import TUNABLE, GMPCParams

from .checkpoint import load_checkpoint, run_identity, save_checkpoint
from .estimators import EstimatorConfig, sigma_at

__all__ = ["BOUNDS", "METHODS", "HarbourTuneConfig", "to_overrides", "from_overrides", "default_z", "mission_loss",
           "candidate_losses", "smoothed_gradient", "tune_harbour", "evaluate"]

BOUNDS = {"d_safe": (20.0, 200.0), "d_land": (15.0, 150.0), "soft": (2.0, 50.0), "w_path": (0.005, 0.5), "w_speed": (0.05, 5.0),
          "w_smooth": (0.005, 0.5)}
METHODS = ("smoothed", "random", "cma")
CLEARANCE_M = 20.0
LAND_WEIGHT = 10.0


def _logit(u):
    u = np.clip(u, 1e-4, 1 - 1e-4)
    return np.log(u) - np.log1p(-u)


def from_overrides(values: dict) -> np.ndarray:
    """(6,) logits of the :data:`TUNABLE` values (a value outside :data:`BOUNDS` is clipped in)."""
    z = []
    for k in TUNABLE:
        lo, hi = (math.log(b) for b in BOUNDS[k])
        z.append(_logit((math.log(float(values[k])) - lo) / (hi - lo)))
    return np.asarray(z, float)


def to_overrides(z) -> dict:
    """The :data:`TUNABLE` values of logits ``z`` (…, 6): name → value (or array of values)."""
    z = np.asarray(z, float)
    out = {}
    for i, k in enumerate(TUNABLE):
        lo, hi = (math.log(b) for b in BOUNDS[k])
        out[k] = np.exp(lo + (hi - lo) / (1.0 + np.exp(-z[..., i])))
    return out


def default_z(ship_length: float = 294.0) -> np.ndarray:
    """The logits of the MPC's default cost (:meth:`GMPCParams.default`): where the tuners start."""
    p = GMPCParams.default(ship_length)
    return from_overrides({k: float(getattr(p, k)) for k in TUNABLE})


def mission_loss(res: dict, duration_s: float, land_weight: float = LAND_WEIGHT) -> np.ndarray:
    """(N,) the loss of each mission of :func:`berthjax.field_missions.fly_gmpc`'s result (module
    docstring); ``land_weight`` = 0 drops the land term (the loss of ``docs/tune_harbour/report.json``)."""
    c = np.asarray(res["clearance_m"], float)
    collide = 10.0 * np.logaddexp(0.0, (CLEARANCE_M - c) / 5.0)
    if land_weight:
        c_land = np.minimum(np.asarray(res["land_clearance_m"], float), 1e6)  # +inf: never in transit
        collide = collide + land_weight * np.logaddexp(0.0, (CLEARANCE_M - c_land) / 5.0)
    missed = 5.0 * (np.asarray(res["passable"]) & ~np.asarray(res["berthed"]))
    t = np.where(res["berthed"], res["t_end_s"], duration_s)
    return collide + missed + np.asarray(res["detour_m"], float) / 1000.0 + t / 3000.0


def _sets(fs) -> list:
    return list(fs) if isinstance(fs, (list, tuple)) else [fs]


def candidate_losses(fs: FieldSet | Sequence[FieldSet], zs: np.ndarray, fields, land_weight: float = LAND_WEIGHT
                     ) -> tuple[np.ndarray, dict]:
    """Fly every candidate of ``zs`` (C, 6) logits — or (C, F, 6), one per field — on every field of
    ``fields`` (indices into each field set of ``fs``: F = their number × the sets') in one batch per
    set: ((C, F) losses, the batches' per-mission results, concatenated; set-major along F)."""
    sets = _sets(fs)
    zs = np.asarray(zs, float)
    fields = [int(f) for f in fields]
    C, F1 = zs.shape[0], len(fields)
    F = F1 * len(sets)
    zz = zs if zs.ndim == 3 else np.broadcast_to(zs[:, None, :], (C, F, zs.shape[-1]))
    losses, parts = [], []
    for j, one in enumerate(sets):
        ov = {k: v.reshape(-1) for k, v in to_overrides(zz[:, j * F1:(j + 1) * F1]).items()}
        res = fly_gmpc(one, [f for _ in range(C) for f in fields], ov)
        losses.append(mission_loss(res, one.n_total * one.dt, land_weight).reshape(C, F1))
        parts.append({k: np.asarray(v).reshape(C, F1) for k, v in res.items() if k != "wall_s"})
    res = {k: np.concatenate([p[k] for p in parts], axis=1).reshape(-1) for k in parts[0]}
    return np.concatenate(losses, axis=1), res


def smoothed_gradient(L_plus: np.ndarray, L_minus: np.ndarray, w: np.ndarray, sigma: float) -> tuple[np.ndarray, int]:
    """The antithetic zeroth-order estimate (module docstring) from (P, F) losses at θ ± σw and the
    (P, F, D) directions: (ĝ (D,), the number of pairs dropped for a non-finite loss)."""
    ok = np.isfinite(L_plus) & np.isfinite(L_minus)
    d = np.where(ok, (L_plus - L_minus) / (2.0 * sigma), 0.0)
    n = max(int(ok.sum()), 1)
    return np.einsum("pf,pfd->d", d, w) / n, int((~ok).sum())


@dataclass
class HarbourTuneConfig:
    """method (:data:`METHODS`); batches: how many batches of F·(1 + 2·pairs) missions (a step of
    Adam, 1 + 2·pairs draws of random search, as many CMA-ES candidates); budget_s: stop after this
    wall time too (None: no limit; a budget-cut run is not reproducible batch for batch, a
    count-limited one is); fields: the training field indices; lr, clip: Adam's; sigma →
    sigma_final: the smoothing scale (logits, cosine); seed: the perturbations', draws' and
    CMA-ES's stream; popsize: CMA-ES's population (a multiple of 1 + 2·pairs fills whole batches);
    land_weight: the loss's land term (:func:`mission_loss`)."""

    method: str = "smoothed"
    batches: int = 8
    budget_s: float | None = None
    fields: tuple = tuple(range(8))
    pairs: int = 2
    lr: float = 0.3
    clip: float = 1.0
    sigma: float = 0.6
    sigma_final: float = 0.15
    seed: int = 0
    popsize: int = 10
    cma_sigma0: float = 0.6
    land_weight: float = LAND_WEIGHT
    checkpoint_path: str | None = None
    checkpoint_every: int = 1

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r} (one of {', '.join(METHODS)})")
        EstimatorConfig("smoothed", self.sigma, self.sigma_final, self.pairs)  # validates σ and pairs
        if int(self.batches) != self.batches or self.batches < 1:
            raise ValueError(f"batches = {self.batches!r} must be a whole number ≥ 1")
        if not self.fields:
            raise ValueError("fields: at least one training field")
        if not (math.isfinite(self.land_weight) and self.land_weight >= 0):
            raise ValueError(f"land_weight = {self.land_weight!r} must be a finite number ≥ 0")

    @property
    def per_batch(self) -> int:
        return 1 + 2 * self.pairs


def _adam(lr: float, clip: float):
    """Adam with global-norm clipping on the logits (Kingma & Ba 2015; optax, as the other tuners):
    the host loop's optimiser, stepping on the estimate ĝ."""
    return optax.chain(optax.clip_by_global_norm(clip), optax.adam(lr))


def _proposer(cfg: HarbourTuneConfig, z0: np.ndarray, F: int):
    """A generator over batches, primed by ``next``; two sends a batch: it is sent the run's progress
    in [0, 1] and yields ((C, F, 6) logits to fly, a record), is sent their (C, F) losses, and yields
    the method's record of the step (Adam's gradient and non-finite pairs).  The method's whole
    state lives in it, so feeding recorded progress and losses replays a run exactly.  Adam's σ
    follows the progress (the cosine from σ to σ_final: over the batches, or over the wall-time
    budget when that ends the run first)."""
    rng = np.random.default_rng([cfg.seed, 21])
    D = z0.size
    progress = yield None
    if cfg.method == "smoothed":
        opt = _adam(cfg.lr, cfg.clip)
        z = jnp.asarray(z0, jnp.float32)
        state = opt.init(z)
        est = EstimatorConfig("smoothed", cfg.sigma, cfg.sigma_final, cfg.pairs)
        for k in range(cfg.batches):
            s = sigma_at(est, progress * (cfg.batches - 1), cfg.batches)
            w = rng.standard_normal((cfg.pairs, F, D))
            zn = np.asarray(z, float)
            zs = np.concatenate([np.broadcast_to(zn, (1, F, D)), zn + s * w, zn - s * w])
            L = yield zs, {"sigma": s, "z": zn.tolist()}
            g, bad = smoothed_gradient(L[1:1 + cfg.pairs], L[1 + cfg.pairs:], w, s)
            upd, state = opt.update(jnp.asarray(g, jnp.float32), state, z)
            z = optax.apply_updates(z, upd)
            progress = yield {"grad": g.tolist(), "nonfinite": bad}
    elif cfg.method == "random":
        for k in range(cfg.batches):
            zs = _logit(rng.uniform(0.0, 1.0, (cfg.per_batch, D)))  # log-uniform within BOUNDS
            L = yield np.broadcast_to(zs[:, None, :], (cfg.per_batch, F, D)), {}
            progress = yield {}
    else:
        try:
            import cma
        except ImportError:  # an optional dependency: pip install 'berthjax[tune]'
            raise ImportError("CMA-ES needs the 'cma' package: pip install 'berthjax[tune]' (or pip install cma)") from None
        es = cma.CMAEvolutionStrategy(z0, cfg.cma_sigma0, {"seed": int(cfg.seed) + 1, "popsize": int(cfg.popsize), "verbose": -9,
                                                          "verb_log": 0, "verb_disp": 0})
        pending, told = [], []
        for k in range(cfg.batches):
            if not pending:
                asked = es.ask()
                pending, told = list(asked), []
                gen = asked
            chunk, pending = pending[: cfg.per_batch], pending[cfg.per_batch:]
            zs = np.asarray(chunk, float)
            L = yield np.broadcast_to(zs[:, None, :], (len(chunk), F, D)), {}
            told += [float(v) if np.isfinite(v) else 1e30 for v in np.mean(L, axis=1)]
            if not pending:
                es.tell(gen, told)
            progress = yield {}


def _progress(k: int, cfg: HarbourTuneConfig, spent_s: float) -> float:
    """How far the run is before batch ``k`` (0-based), in [0, 1]: the batches done, or the budget's
    wall time spent (``spent_s``) where that is further — a budget-cut run anneals σ too."""
    p = k / (cfg.batches - 1) if cfg.batches > 1 else 0.0
    if cfg.budget_s:
        p = max(p, spent_s / cfg.budget_s)
    return float(min(p, 1.0))


def tune_harbour(fs: FieldSet | Sequence[FieldSet], cfg: HarbourTuneConfig, resume: bool = False,
                 progress: Callable[[int, float, dict], None] | None = None, z0: np.ndarray | None = None):
    """Tune the MPC's cost (module docstring) by ``cfg.method`` on the fields ``cfg.fields`` of the
    field set ``fs`` — or of each of a list of them (one port and weather each: every candidate's loss
    is its mean over all of them) — from ``z0`` (default: the default cost, :func:`default_z`).
    Returns (the overrides of the best candidate flown — for Adam the iterates θ, never a perturbed
    point; for the searches their candidates —, history: per batch the wall time, the losses (C,),
    the best so far and its parameters, and the method's record (σ, gradient, non-finite pairs for
    Adam))."""
    sets = _sets(fs)
    if not sets:
        raise ValueError("tune_harbour: at least one field set")
    fields = [int(f) for f in cfg.fields]
    F = len(fields) * len(sets)
    z0 = default_z(float(sets[0].prep.ship.vessel.L)) if z0 is None else np.asarray(z0, float)
    ident = run_identity("harbour", cfg) | {"fields": [*(s_.label for s_ in sets), *map(str, fields)]}
    history: list = []
    if resume and cfg.checkpoint_path and os.path.isfile(cfg.checkpoint_path):
        _, _, _, history = load_checkpoint(cfg.checkpoint_path, np.zeros(1), np.zeros(1), ident)
    gen = _proposer(cfg, z0, F)
    next(gen)
    best, best_z = np.inf, None
    t0 = time.perf_counter() - (history[-1]["wall_s"] if history else 0.0)
    for k in range(cfg.batches):
        if k < len(history):  # replay a recorded batch: the method sees the progress and losses it saw
            prog = float(history[k].get("progress", _progress(k, cfg, 0.0)))
            zs, info = gen.send(prog)
            L = np.asarray(history[k]["mission_losses"], float)
        else:
            spent = history[-1]["wall_s"] if history else 0.0
            if cfg.budget_s is not None and history and spent >= cfg.budget_s:
                break
            prog = _progress(k, cfg, spent)
            zs, info = gen.send(prog)
            L, res = candidate_losses(sets, zs, fields, cfg.land_weight)
        cand = L.mean(axis=1)
        pick = [0] if cfg.method == "smoothed" else list(range(len(cand)))  # Adam's iterate, not its perturbations
        for i in pick:
            if cand[i] < best:
                best, best_z = float(cand[i]), np.asarray(zs[i, 0], float)
        extra = gen.send(L)
        if k >= len(history):
            rec = {"batch": k + 1, "wall_s": time.perf_counter() - t0, "losses": cand.tolist(), "best_loss": best,
                   "best": {n: float(v) for n, v in to_overrides(best_z).items()}, "mission_losses": L.tolist(),
                   "collisions": int(np.sum(res["status"] == "collided")), "progress": prog,
                   "missed": int(np.sum(res["passable"] & ~res["berthed"])),
                   **info, **extra}
            history.append(rec)
            if cfg.checkpoint_path and ((k + 1) % cfg.checkpoint_every == 0 or k + 1 == cfg.batches):
                save_checkpoint(cfg.checkpoint_path, len(history), np.zeros(1), np.zeros(1), history, ident)
            if progress is not None:
                progress(k + 1, float(cand[0]), rec)
    if best_z is None:  # no finite loss at all: the start
        best_z = z0
    return to_overrides(best_z), history


def evaluate(fs: FieldSet | Sequence[FieldSet], overrides: dict | None, fields=None, chunk: int = 40,
             land_weight: float = LAND_WEIGHT) -> dict:
    """Per-field results of one parameter set on ``fields`` (default: all) of the field set ``fs`` —
    or of each of a list of them, concatenated set-major — the arrays of
    :func:`berthjax.field_missions.fly_gmpc` plus ``loss`` (:func:`mission_loss`), flown ``chunk`` at a time."""
    parts = []
    for one in _sets(fs):
        idx_all = list(range(len(one.fields))) if fields is None else [int(f) for f in fields]
        for i in range(0, len(idx_all), chunk):
            idx = idx_all[i:i + chunk]
            ov = None if overrides is None else {k: np.full(len(idx), float(v)) for k, v in overrides.items()}
            r = fly_gmpc(one, idx, ov)
            r["loss"] = mission_loss(r, one.n_total * one.dt, land_weight)
            parts.append(r)
    out = {k: np.concatenate([np.atleast_1d(p[k]) for p in parts]) for k in parts[0] if k != "wall_s"}
    out["wall_s"] = float(sum(p["wall_s"] for p in parts))
    return out
