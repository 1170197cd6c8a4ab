"""Monte-Carlo robustness studies: thousands of randomised missions through one compiled program.

A study takes one mission scenario (planned once: every sample shares the
path, the harbour and the berth) and draws, per sample, from the
distributions of a :class:`MonteCarloSpec` (a scenario file's
``[montecarlo]`` table):

* current speed and direction, wind speed and direction, gust strength and
  gust phases (:class:`berthjax.uncertainty.Gusts`);
* model error of the plant against the controllers' nominal model — mass,
  added mass, damping, thrust (:class:`berthjax.uncertainty.ModelError`);
* the initial pose and speed (``[start_offset]``: the ship is not where the
  plan starts);
* the unforeseen obstacles' positions (jittered, but never onto the start or
  the berth).

Each sample is a complete :class:`~berthjax.scenario_file.MissionSpec`,
drawn from its own generator ``numpy.random.default_rng([seed, i])`` — so
sample i is the same whatever the chunk size, and any sample can be written
out as an ordinary scenario file (:func:`sample_spec` →
:func:`~berthjax.scenario_file.spec_to_toml`) that ``berthjax run`` replays
bit for bit: both go through :func:`berthjax.runner.mission_values` and the
same blocked program (:func:`berthjax.mission.simulate_batch`).

Chunks of samples stream through one compiled segment function; each chunk's
blocks are spread over all devices of a 1-D :class:`jax.sharding.Mesh`
(``jax.shard_map``), so the same code runs on several host CPU devices
(``XLA_FLAGS=--xla_force_host_platform_device_count=N`` or
``jax.config.update("jax_num_cpu_devices", N)``), GPUs or TPUs, and over
hosts after ``jax.distributed.initialize()``.  Memory is bounded by the
chunk: only per-sample scalars (and the tracks of a few samples for the
outcome map) are kept.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, replace
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import mission as M
from .montecarlo_spec import _REL_KEYS, MonteCarloSpec
from .batching import device_mesh  # re-exported (montecarlo.device_mesh)
from .lookahead import host as _to_host  # a (possibly multi-process sharded) result on the host
from .metrics import BATCH_METRICS, final_metrics
from .mission.mpc import MPCOptions
from .replan import ReplanOptions
from .runner import Prepared, apply_values, mission_values, replans, stack_values
from .scenario_file import MAX_CIRCLES, MAX_POLYGONS, MissionSpec
from .uncertainty import N_GUST

__all__ = ["MonteCarloSpec", "default_block", "field_source", "sample_spec", "run_montecarlo", "MonteCarloResult", "summarise", "worst_samples", "device_mesh",
           "METRICS"]

from .montecarlo_spec import LARGE_BLOCK, LARGE_BLOCK_FROM, SMALL_BLOCK, default_block  # noqa: E402,F401 (re-exported)


def field_source(prep: Prepared, mc: MonteCarloSpec) -> Callable | None:
    """The random unforeseen-obstacle fields of a study with ``mc.random_obstacles`` > 0: a function
    of a generator drawing 1…N obstacles (circles, and polygons in the fraction ``mc.random_polygons``) near the prepared mission's route
    (:func:`berthjax.obstacle_fields.draw_field`); None when the study draws none."""
    if mc.random_obstacles <= 0:
        return None
    if prep.harbour is None or prep.spec.start_phase != "transit":
        raise ValueError(f"{prep.spec.path}: random obstacles need a harbour mission that starts in transit")
    from .costmap import distance_to_obstacles
    from .obstacle_fields import draw_field

    n, spec = mc.random_obstacles, prep.spec
    if len(spec.circles) + n > MAX_CIRCLES:
        raise ValueError(f"{spec.path}: {len(spec.circles)} circles and up to {n} random obstacles exceed the {MAX_CIRCLES} circle slots "
                         f"(draw at most {MAX_CIRCLES - len(spec.circles)})")
    if mc.random_polygons > 0 and len(spec.polygons) + n > MAX_POLYGONS:
        raise ValueError(f"{spec.path}: {len(spec.polygons)} polygons and up to {n} random polygons exceed the {MAX_POLYGONS} polygon "
                         f"slots (draw at most {MAX_POLYGONS - len(spec.polygons)} random obstacles with random_polygons > 0)")

    dist = distance_to_obstacles(prep.harbour.free, prep.harbour.resolution)
    route, goal = prep.plan_points, prep.berth_initial[:2]
    return lambda rng: draw_field(rng, prep.harbour, route, route[0], goal, n_obstacles=(1, mc.random_obstacles),
                                 polygon_fraction=mc.random_polygons, land_distance=dist)


def sample_spec(base: MissionSpec, mc: MonteCarloSpec, seed: int, i: int, start_xy, berth_xy, L: float,
                block: int | None = None, start_speed: float | None = None, fields: Callable | None = None) -> MissionSpec:
    """Sample ``i`` of the study with seed ``seed``: a complete mission spec.

    ``start_xy``, ``berth_xy``: the nominal start and berth positions (m), ``L``: ship length (m) —
    a jittered obstacle is re-drawn (up to 20 times, else left where it was) while it comes
    within L/2 + 50 m of either.  ``start_speed``: the nominal start speed (m/s); the speed jitter
    is clipped so the sample never starts going astern.  ``fields`` (:func:`field_source`): adds
    the sample's random obstacle field, drawn from a generator of its own
    (``default_rng([seed, i, 1])``, so that the other draws are those of a study without it)."""
    rng = np.random.default_rng([int(seed), int(i)])
    u = lambda r: float(rng.uniform(r[0], r[1]))  # noqa: E731
    env = dict(base.environment)
    env.update(current_speed=u(mc.current_speed), current_towards_deg=u(mc.current_towards_deg),
               wind_speed=u(mc.wind_speed), wind_from_deg=u(mc.wind_from_deg), gust_std=u(mc.gust_std),
               gust_phases_deg=[float(p) for p in rng.uniform(0.0, 360.0, N_GUST)])
    model = {k: float(base.model.get(k, 1.0)) * (1.0 + float(rng.uniform(-getattr(mc, k), getattr(mc, k)))) for k in _REL_KEYS}
    off = dict(base.start_offset)
    d = rng.normal(0.0, 1.0, 4)
    off["north"] = off.get("north", 0.0) + mc.start_position_std * float(d[0])
    off["east"] = off.get("east", 0.0) + mc.start_position_std * float(d[1])
    off["heading_deg"] = off.get("heading_deg", 0.0) + mc.start_heading_std_deg * float(d[2])
    if base.start_phase == "transit":
        off["speed"] = off.get("speed", 0.0) + mc.start_speed_std * float(d[3])
        if start_speed is not None:
            off["speed"] = max(off["speed"], -float(start_speed))
    keep_out = [np.asarray(start_xy, float), np.asarray(berth_xy, float)]

    def jitter(centre, radius):
        for _ in range(20):
            j = rng.normal(0.0, mc.obstacle_jitter_std, 2)
            c = np.asarray(centre, float) + j
            if all(np.hypot(*(c - p)) > radius + 0.5 * L + 50.0 for p in keep_out):
                return j
        return np.zeros(2)

    circles = []
    for n, e, r in base.circles:
        j = jitter((n, e), r)
        circles.append((n + float(j[0]), e + float(j[1]), r))
    polygons = []
    for pts in base.polygons:
        a = np.asarray(pts, float)
        c = a.mean(axis=0)
        j = jitter(c, float(np.max(np.hypot(*(a - c).T))))
        polygons.append([[p[0] + float(j[0]), p[1] + float(j[1])] for p in pts])
    if fields is not None and mc.random_obstacles > 0:
        fld = fields(np.random.default_rng([int(seed), int(i), 1]))
        circles += list(fld.circles)
        polygons += [[list(v) for v in p] for p in fld.polygons]
    return replace(base, name=f"{base.name}-mc{seed}-{i:06d}", block=base.block if block is None else int(block), environment=env, model=model, start_offset=off,
                   circles=circles, polygons=polygons,
                   description=f"Monte-Carlo sample {i} of scenario {base.name!r} with seed {seed}")


METRICS = BATCH_METRICS  # the per-sample metrics a study keeps (berthjax.metrics)


@dataclass
class MonteCarloResult:
    """Per-sample outcomes (numpy arrays of length ``samples``) and a few tracks."""

    seed: int
    samples: int
    chunk: int
    devices: int
    block: int
    status: np.ndarray          # int, mission.STATUSES (0 running = timeout)
    metrics: dict               # name → float array (NaN where the number does not exist)
    params: dict                # sampled parameters, name → float array
    steps: np.ndarray           # simulated steps until each mission terminated
    runtime_s: float
    tracks: dict                # sample → (T, 3) array of η every segment
    track_dt: float
    passable: np.ndarray | None = None  # bool per sample: its obstacle field leaves a route (random-obstacle studies)
    stop_reasons: list | None = None    # per sample: why it stopped ('' = it did not)


def _sample_params(s: MissionSpec) -> dict:
    e, m, o = s.environment, s.model, s.start_offset
    return {"current_speed": e["current_speed"], "current_towards_deg": e["current_towards_deg"], "wind_speed": e["wind_speed"],
            "wind_from_deg": e["wind_from_deg"], "gust_std": e["gust_std"], "mass": m["mass"], "added_mass": m["added_mass"],
            "damping": m["damping"], "thrust": m["thrust"], "start_north_offset": o["north"], "start_east_offset": o["east"],
            "start_heading_offset_deg": o["heading_deg"], "start_speed_offset": o.get("speed", 0.0)}


def run_montecarlo(prep: Prepared, mc: MonteCarloSpec, samples: int, seed: int = 0, chunk: int = 256, mesh=None,
                   ideal: bool | None = None, segment_s: float = 20.0, keep_tracks: int = 64, block: int | None = None,
                   progress: Callable[[dict], None] | None = None, journal: str | None = None,
                   resume: bool = False) -> MonteCarloResult:
    """Run ``samples`` randomised versions of the prepared mission in chunks of ``chunk``.

    Every chunk has the same shape (the last is padded with copies), so one compiled segment
    serves the whole study.  Missions are computed in blocks of ``block`` (default: the
    scenario's ``block``): results are bit-identical for any chunk and device count, and equal
    to ``berthjax run`` of a sample's scenario file with the same block (which
    :func:`sample_spec` records).  Tracks (η every segment) are kept for the first ``keep_tracks``
    samples and for up to ``keep_tracks`` failures.

    ``journal``: a file to which each finished chunk is appended (:mod:`berthjax.mc_journal`);
    with ``resume=True`` the chunks already there are read back instead of run again, and the
    study ends with the results of one uninterrupted run."""
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    spec = prep.spec
    block = spec.block if block is None else int(block)
    ideal = (not spec.thrust_allocation) if ideal is None else ideal
    dt = float(spec.dt)
    n_total = int(round(spec.duration / dt))
    seg = max(1, min(int(round(segment_s / dt)), n_total))  # one study, one duration: one compiled segment either way
    G = prep.params.guidance_every
    seg = -(-seg // G) * G  # whole guidance periods (steps past the end are frozen: k_stop)
    start_xy = np.asarray(prep.plan_points[0], float)
    berth_xy = np.asarray(prep.berth_final[:2], float)
    L = float(prep.ship.vessel.L)
    start_pose = prep.start_pose
    n_dev = 1 if mesh is None else int(mesh.devices.size)
    C = min(chunk, samples)
    status = np.zeros(samples, np.int32)
    steps = np.zeros(samples, np.int64)
    met = {k: np.full(samples, np.nan) for k in METRICS}
    params: dict = {}
    tracks: dict = {}
    n_fail_tracked = 0
    t0 = time.perf_counter()
    phase0 = int(prep.m0.phase)
    guidance = M.needs_guidance(prep.m0)  # a study that starts in DP never computes path following
    fields = field_source(prep, mc)
    mpc = prep.gains.avoidance == "gmpc"  # the gradient MPC, deciding between segments (berthjax.mission.mpc): no re-planning
    replan = (replans(prep) or fields is not None) and not mpc  # as berthjax run flies each sample (runner.run_mission)
    judge = fields is not None
    passable_ = np.zeros(samples, bool) if judge else None
    reasons: list = [""] * samples
    if replan:
        from .obstacle_fields import ObstacleField, passable as is_passable
        from .replan import run_batch

        opts = spec.planner.options(prep.harbour, float(prep.ship.vessel.B))
        goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    jr, done_chunks = None, set()
    if journal is not None:
        from .mc_journal import Journal, study_identity

        jr = Journal(journal, study_identity(prep, mc, samples, seed, C, block, ideal, keep_tracks, segment_s), resume)
        for rec in jr.chunks:  # what an interrupted run of this study already finished
            sl = slice(rec["c0"], rec["c0"] + len(rec["status"]))
            status[sl], steps[sl] = rec["status"], rec["steps"]
            for k, v in rec["metrics"].items():
                met[k][sl] = [np.nan if x is None else x for x in v]
            for k, v in rec["params"].items():
                params.setdefault(k, np.full(samples, np.nan))[sl] = [np.nan if x is None else x for x in v]
            if judge:
                passable_[sl] = rec["passable"]
            reasons[sl] = rec["reasons"]
            tracks.update({int(i): np.asarray(v, np.float32) for i, v in rec["tracks"].items()})
            n_fail_tracked = rec["n_fail_tracked"]
            done_chunks.add(rec["c0"])
    for c0 in range(0, samples, C):
        if c0 in done_chunks:
            continue
        ids = list(range(c0, min(samples, c0 + C)))
        specs = [sample_spec(spec, mc, seed, i, start_xy, berth_xy, L, block, start_pose.speed, fields) for i in ids]
        if judge:
            for i, s in zip(ids, specs):
                fld = ObstacleField(tuple(tuple(c) for c in s.circles), tuple(tuple(map(tuple, p)) for p in s.polygons))
                passable_[i] = is_passable(prep.harbour, fld, start_pose, goal, opts)
        for i, s in zip(ids, specs):
            for k, v in _sample_params(s).items():
                params.setdefault(k, np.full(samples, np.nan))[i] = v
        vals = [mission_values(s, start_pose) for s in specs]
        vals += [vals[0]] * (C - len(vals))  # pad the last chunk: same shape, same program
        world, x0 = apply_values(prep.world, stack_values(vals))
        m = M.init_batch(prep.ship, world, prep.gains, x0, n_total, phase0, block=block, mesh=mesh)
        carry = (x0, m, None)
        trk = []

        def seen(done, x, m):  # after each segment: the track sample and the progress line
            st = _to_host(m.status)[: len(ids)]
            trk.append(_to_host(x.eta)[: len(ids)])
            if progress is not None:
                progress({"chunk_start": c0, "chunk_size": len(ids), "samples": samples, "t": min(done, n_total) * dt,
                          "duration": n_total * dt, "running": int(np.sum(st == M.RUNNING)),
                          "elapsed": time.perf_counter() - t0})
            return st

        if mpc:
            from .mission.mpc import run_batch as run_mpc

            carry, _, _ = run_mpc(prep.ship, world, prep.gains, prep.params, x0, m, n_total, dt, ideal=ideal, block=block, mesh=mesh,
                                  on_segment=seen)
        elif replan:  # re-planning round sensed obstacles, stopping where none is left (berthjax.replan)
            carry, _, log = run_batch(prep.ship, world, prep.gains, prep.params, x0, m, n_total, dt, prep.harbour, goal, opts, ideal=ideal,
                                      block=block, mesh=mesh, on_segment=seen)
            for j, i in enumerate(ids):
                reasons[i] = log.reasons[j]
        else:
            done = 0
            while done < n_total:
                (x, m, rep), _ = M.simulate_batch(prep.ship, world, prep.gains, prep.params, carry[0], carry[1], carry[2], n_steps=seg,
                                                  dt=jnp.float32(dt), ideal=ideal, record=False, block=block, mesh=mesh,
                                                  guidance=guidance)
                carry = (x, m, rep)
                done += seg
                if not np.any(seen(done, x, m) == M.RUNNING):
                    break
        x, m = jax.tree_util.tree_map(_to_host, (carry[0], carry[1]))
        k = len(ids)
        sl = slice(c0, c0 + k)
        st = np.asarray(m.status)[:k]
        status[sl] = st
        fm = final_metrics(m, x, prep.berth_final, L, n_total * dt)
        t_end = np.asarray(m.t_end, float)[:k]
        steps[sl] = np.where(t_end >= 0, np.round(t_end / dt), n_total).astype(np.int64)
        for name in METRICS:
            met[name][sl] = fm[name][:k]
        tr = np.stack(trk, axis=1)  # (k, T, 3)
        kept = {}
        for j, i in enumerate(ids):
            failed = st[j] != M.BERTHED
            if i < keep_tracks or (failed and n_fail_tracked < keep_tracks):
                n_fail_tracked += int(failed and i >= keep_tracks)
                tracks[i] = kept[i] = tr[j]
        if jr is not None:
            jr.append({"c0": c0, "status": status[sl], "steps": steps[sl], "metrics": {k: v[sl] for k, v in met.items()},
                       "params": {k: v[sl] for k, v in params.items()}, "passable": None if passable_ is None else passable_[sl],
                       "reasons": reasons[sl], "tracks": kept, "n_fail_tracked": n_fail_tracked})
    return MonteCarloResult(seed=seed, samples=samples, chunk=C, devices=n_dev, block=block, status=status, metrics=met, params=params,
                            steps=steps, runtime_s=time.perf_counter() - t0, tracks=tracks,
                            track_dt=(ReplanOptions().segment_s if replan else MPCOptions().segment_s if mpc else seg * dt), passable=passable_, stop_reasons=reasons)


def _pct(a: np.ndarray) -> dict:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"n": 0, "min": None, "p50": None, "p95": None, "p99": None, "max": None}
    q = np.percentile(a, [50, 95, 99])
    return {"n": int(a.size), "min": float(a.min()), "p50": float(q[0]), "p95": float(q[1]), "p99": float(q[2]),
            "max": float(a.max())}


def summarise(res: MonteCarloResult, mc: MonteCarloSpec, spec: MissionSpec, ideal: bool) -> dict:
    """The mc.json dictionary."""
    counts = {name: int(np.sum(res.status == k)) for k, name in enumerate(M.OUTCOMES)}
    ok = res.status == M.BERTHED
    live = int(res.steps.sum())
    return {
        "scenario": spec.name,
        "samples": res.samples,
        "seed": res.seed,
        "success_rate": float(np.mean(ok)),
        "success_definition": "berthed: within the mission's berth tolerances (position, heading, speed, yaw rate) "
                              "for berth_dwell seconds, with no hull contact on the way",
        "status_counts": counts,
        "collisions": counts["collided"],
        **_obstacle_summary(res),
        "percentiles": {k: _pct(v) for k, v in res.metrics.items()},
        "duration_s": float(spec.duration),
        "thrust_allocation": not ideal,
        "guidance_every": int(spec.mission.get("guidance_every", 1)),
        "distributions": mc.as_dict(),
        "simulated_vessel_steps": live,
        "runtime_s": res.runtime_s,
        "vessel_steps_per_s": live / res.runtime_s if res.runtime_s > 0 else None,
        "block": res.block,
        "devices": res.devices,
        "chunk": res.chunk,
    }


def _obstacle_summary(res: MonteCarloResult) -> dict:
    """mc.json's judgement of a random-obstacle study: how many samples had a passage, and how many
    of those berthed; how many of the others stopped (the right answer there); the stop reasons."""
    if res.passable is None:
        return {}
    ok = res.passable
    st = res.status
    reasons: dict = {}
    for r in res.stop_reasons or []:
        if r:
            key = re.sub(r" by obstacle \S+$", "", r)  # counted by kind ("passage blocked"), not by obstacle
            reasons[key] = reasons.get(key, 0) + 1
    return {"passable": int(ok.sum()), "berthed_among_passable": int(np.sum(ok & (st == M.BERTHED))),
            "berthed_among_passable_rate": float(np.mean(st[ok] == M.BERTHED)) if ok.any() else None,
            "stopped_among_impassable": int(np.sum(~ok & (st == M.STOPPED))), "impassable": int((~ok).sum()),
            "stop_reasons": reasons}


def worst_samples(res: MonteCarloResult, k: int) -> list[int]:
    """The ``k`` worst samples: failures first (collided, diverged, timeout; least clearance first;
    then samples that stopped although their field was passable), then berthed ones by their
    largest heading deviation under DP."""
    ok = res.passable if res.passable is not None else np.ones(res.samples, bool)
    order = {M.COLLIDED: 0, M.DIVERGED: 1, M.RUNNING: 2, M.STOPPED: 3, M.BERTHED: 5}
    order = {i: (4 if (int(res.status[i]) == M.STOPPED and not ok[i]) else order[int(res.status[i])]) for i in range(res.samples)}
    clear = np.nan_to_num(res.metrics["min_clearance_m"], nan=1e9)
    dev = np.nan_to_num(res.metrics["max_heading_deviation_deg"], nan=0.0)
    keys = sorted(range(res.samples), key=lambda i: (order[i], clear[i] if res.status[i] != M.BERTHED else -dev[i], i))
    return keys[: max(0, k)]
