"""Benchmarks behind ``berthjax bench``: throughput of the plant and of the whole mission step,
measured side by side in one process, with the machine described.

* **plant + allocation** — hull (RK4), thrust allocation and actuator lag under a per-vessel,
  time-varying command, ``vmap`` inside one ``lax.scan``, the batch sharded over all devices;
* **mission step** — the full closed loop of :func:`berthjax.mission.mission_step` (plant,
  allocation, path following, VPM with 16 circular obstacles, land field, DP, mission logic)
  on the shipped port, through :func:`berthjax.mission.simulate_batch` exactly as Monte-Carlo
  runs it (blocks of 8 missions, blocks sharded over devices), and for comparison as one plain
  ``vmap`` over the whole batch (faster, but not bit-identical across batch shapes);
* **numpy loop** — the same plant functions, plain numpy, one vessel, a Python loop per step;
* **gradient / forward** — a 6,000-step closed-loop DP berthing mission (10 minutes of
  simulated time with TA), value-and-gradient of the final pose error with respect to the DP
  gains against the forward pass alone;
* **compile** — first-call compile time of the mission segment;
* **profile** — where the time goes, from XLA's profiler, by part of the mission step
  (:data:`PROFILED_PARTS`): a segment in blocks of 32 and of 256, and the value and gradient of
  the DP mission (forward and backward kernels apart).

Timings are medians over ``repeats`` after compilation.  Vessel-steps/s = batch × steps / s.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from dataclasses import replace
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .mission import parts as mission_parts

from . import trig
from .xla_cpu import in_effect as _loop_emitters_in_effect

__all__ = ["run_benchmarks", "machine"]


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    d = jax.devices()
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "jax": jax.__version__,
            "platform": d[0].platform, "devices": len(d), "device_kind": d[0].device_kind,
            "xla_cpu_emitters": "loop" if _loop_emitters_in_effect() else "fusion (XLA's default)"}


def _time(fn: Callable, repeats: int) -> float:
    jax.block_until_ready(fn())
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def _shard(tree, n):
    devs = jax.devices()
    if len(devs) < 2 or n % len(devs):
        return tree, 1
    from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

    sh = NamedSharding(Mesh(np.array(devs), ("b",)), P("b"))
    return jax.device_put(tree, sh), len(devs)


# --------------------------------------------------------------------------------------------- plant
def _plant_command(t, x):
    return jnp.stack([1.5e5 + 2e4 * trig.sin(0.01 * t + x.eta[2]), 5e4 * trig.sin(0.013 * t),
                      1.5e7 * trig.sin(0.005 * t + x.eta[2])])


def bench_plant(batch: int, n_steps: int, repeats: int) -> dict:
    from .environment import Environment
    from .simulate import PlantState, Ship, rollout

    ship = Ship.default()
    env = Environment.from_degrees(0.2, 45.0, 8.0, 200.0)
    k = np.arange(batch)
    x0 = jax.vmap(lambda h, s: PlantState.initial(heading=h, speed=s))(
        jnp.asarray((k * 0.37) % 6.28 - 3.14, jnp.float32), jnp.asarray(1.0 + (k % 7) * 0.5, jnp.float32))
    x0, nd = _shard(x0, batch)

    def one(x):
        xf, _, _ = rollout(ship, x, lambda t, x_, c, rep: (_plant_command(t, x_), c), jnp.float32(0.0), n_steps, env, record=False)
        return xf

    f = jax.jit(jax.vmap(one))
    t0 = time.perf_counter()
    g = f.lower(x0).compile()
    comp = time.perf_counter() - t0
    s = _time(lambda: g(x0), repeats)
    return {"what": "plant+allocation", "batch": batch, "steps": n_steps, "devices": nd, "seconds": s, "compile_s": comp,
            "vessel_steps_per_s": batch * n_steps / s}


def bench_numpy(n_steps: int, repeats: int) -> dict:
    from .environment import Environment
    from .simulate import PlantState, Ship, step, to_numpy

    shp, e = to_numpy(Ship.default()), to_numpy(Environment.from_degrees(0.2, 45.0, 8.0, 200.0))

    def run():
        x = to_numpy(PlantState.initial(speed=3.0))
        for k in range(n_steps):
            t = 0.1 * k
            tau = np.array([1.5e5 + 2e4 * np.sin(0.01 * t + x.eta[2]), 5e4 * np.sin(0.013 * t), 1.5e7 * np.sin(0.005 * t + x.eta[2])])
            x, _ = step(shp, x, tau, e, 0.1)
        return x

    run()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        ts.append(time.perf_counter() - t0)
    s = statistics.median(ts)
    return {"what": "plant+allocation, numpy per-step loop", "batch": 1, "steps": n_steps, "devices": 0, "seconds": s,
            "vessel_steps_per_s": n_steps / s}


# ------------------------------------------------------------------------------------------- mission
def bench_world(n_circles: int = 16):
    """The shipped demo mission with its obstacles topped up to ``n_circles`` circles placed in
    open water off the planned path (deterministic)."""
    from .runner import prepare
    from .scenario_file import load_scenario, shipped_scenarios

    spec = load_scenario(shipped_scenarios()["demo"])
    prep0 = prepare(spec)
    h = prep0.harbour
    rng = np.random.default_rng(0)
    pts = prep0.plan_points
    circles = list(spec.circles)
    while len(circles) < n_circles:
        e0, e1, n0, n1 = h.extent_m
        n, e = rng.uniform(n0, n1), rng.uniform(e0, e1)
        r = float(rng.uniform(30.0, 80.0))
        if h.inside(n, e) and h.is_free(n, e) and np.min(np.hypot(pts[:, 0] - n, pts[:, 1] - e)) > r + 300.0 \
                and np.hypot(n - pts[0, 0], e - pts[0, 1]) > r + 400.0:
            circles.append((float(n), float(e), r))
    spec.circles = circles
    return prepare(spec, harbour=h)


def _mission_inputs(prep, batch: int):
    from .runner import apply_values, mission_values, stack_values
    from .mission import init_batch

    vals = []
    for i in range(batch):  # every mission its own weather, so nothing is shared across the batch
        s = prep.spec
        env = dict(s.environment, current_speed=0.3 * (i % 5) / 4, current_towards_deg=(37.0 * i) % 360.0,
                   wind_speed=2.0 * (i % 6), wind_from_deg=(53.0 * i) % 360.0)
        vals.append(mission_values(replace(s, environment=env), prep.start_pose))
    world, x0 = apply_values(prep.world, stack_values(vals))
    m0 = init_batch(prep.ship, world, prep.gains, x0, 10**8, int(prep.m0.phase))
    return world, x0, m0


def bench_mission(prep, batch: int, n_steps: int, repeats: int, block: int | None = 8, mesh=None, guidance_every: int = 1) -> dict:
    """``block``: missions side by side per block (the bit-identical path, as run and montecarlo
    use it); None = one plain vmap of batch / devices on each device.  ``guidance_every``: the
    multi-rate guidance of :class:`berthjax.mission.MissionParams` (``n_steps`` a multiple of it)."""
    from .mission import simulate_batch

    world, x0, m0 = _mission_inputs(prep, batch)
    nd = 1 if mesh is None else int(mesh.devices.size)
    blk = max(1, batch // nd) if block is None else block
    params = prep.params.replace(guidance_every=guidance_every)
    f = jax.jit(lambda w, x, m: simulate_batch(prep.ship, w, prep.gains, params, x, m, None, n_steps=n_steps,
                                               dt=jnp.float32(0.1), block=blk, mesh=mesh)[0][0].eta)
    t0 = time.perf_counter()
    g = f.lower(world, x0, m0).compile()
    comp = time.perf_counter() - t0
    s = _time(lambda: g(world, x0, m0), repeats)
    what = f"mission step, blocks of {blk}" if block is not None else "mission step, one plain vmap per device"
    if guidance_every > 1:
        what += f", guidance every {guidance_every} steps"
    return {"what": what, "batch": batch, "steps": n_steps, "devices": nd, "block": blk, "guidance_every": guidance_every,
            "seconds": s, "compile_s": comp, "vessel_steps_per_s": batch * n_steps / s}


def _gradient_problem(n_steps: int, batch: int, guidance: bool | None = None):
    """(loss(dp gains), dp gains, berth pose): a closed-loop DP berthing mission of ``n_steps``
    steps from rest 100 m off the final pose, ``batch`` missions in different winds; the loss is
    the mean squared final pose error.  ``guidance``: None = as the library runs a mission that
    starts in DP (:func:`berthjax.mission.needs_guidance`: no path following); True = with the path
    following and VPM computed anyway (their dead branch under ``vmap``)."""
    from .mission import init_batch, needs_guidance, simulate_batch
    from .runner import apply_values, mission_values, prepare, stack_values
    from .scenario_file import MissionSpec

    spec = MissionSpec(name="grad", duration=n_steps * 0.1, start_phase="berth", start={"north": 0.0, "east": 0.0, "heading_deg": 0.0},
                       berth={"north": 0.0, "east": 100.0, "heading_deg": 0.0})
    prep = prepare(spec)
    vals = [mission_values(replace(spec, environment={"wind_speed": 1.0 + i, "wind_from_deg": 30.0 * i}), prep.start_pose)
            for i in range(batch)]
    world, x0 = apply_values(prep.world, stack_values(vals))
    m0 = init_batch(prep.ship, world, prep.gains, x0, n_steps, int(prep.m0.phase))
    bf = prep.world.berth_final
    gd = needs_guidance(m0) if guidance is None else guidance

    def loss(dp):
        g = prep.gains.replace(dp=dp)
        (x, _, _), _ = simulate_batch(prep.ship, world, g, prep.params, x0, m0, None, n_steps=n_steps, dt=jnp.float32(0.1),
                                      guidance=gd)
        err = x.eta - bf[None, :]
        return jnp.mean(err[:, 0] ** 2 + err[:, 1] ** 2 + (1e3 * err[:, 2]) ** 2)

    return loss, prep.gains.dp, bf


def _transit_gradient_problem(prep, n_steps: int, batch: int):
    """(loss(path-following gains), gains): ``n_steps`` of the transit of :func:`bench_world`'s
    mission (path following, the VPM with its obstacles, land, speed profile), ``batch`` missions in
    different weather; the loss is the mean squared cross-track error, differentiated with respect to
    the LOS, low-level and VPM gains."""
    from .mission import simulate_batch

    world, x0, m0 = _mission_inputs(prep, batch)

    def loss(theta):
        los, low, vpm = theta
        g = prep.gains.replace(los=los, low_level=low, vpm=vpm)
        (_, m, _), _ = simulate_batch(prep.ship, world, g, prep.params, x0, m0, None, n_steps=n_steps, dt=jnp.float32(0.1))
        return jnp.mean(m.sum_e2 / jnp.maximum(m.n_follow, 1))

    return loss, (prep.gains.los, prep.gains.low_level, prep.gains.vpm)


def bench_gradient(n_steps: int, batch: int, repeats: int, prep=None) -> list[dict]:
    """Forward vs value-and-gradient of ``n_steps``-step closed-loop rollouts, timed interleaved
    (medians): the DP berthing mission as the library runs it (no path following), the same with
    the path following computed anyway, and — given ``prep`` (:func:`bench_world`) — the transit."""
    problems = [("closed-loop DP berthing mission", *_gradient_problem(n_steps, batch)[:2]),
                ("closed-loop DP berthing mission, path following computed", *_gradient_problem(n_steps, batch, guidance=True)[:2])]
    if prep is not None:
        problems.append(("transit: path following + VPM, 16 obstacles", *_transit_gradient_problem(prep, n_steps, batch)))
    fns = []
    for what, loss, theta in problems:
        fwd = jax.jit(loss)
        vg = jax.jit(jax.value_and_grad(loss))
        t0 = time.perf_counter()
        fwd.lower(theta).compile()
        vg.lower(theta).compile()
        fns.append((fwd, vg, time.perf_counter() - t0))
    t_f = [[] for _ in problems]
    t_g = [[] for _ in problems]
    for k, (fwd, vg, _) in enumerate(fns):  # warm up
        jax.block_until_ready(fwd(problems[k][2]))
        jax.block_until_ready(vg(problems[k][2]))
    for _ in range(repeats):
        for k, (fwd, vg, _) in enumerate(fns):
            theta = problems[k][2]
            t0 = time.perf_counter()
            jax.block_until_ready(fwd(theta))
            t_f[k].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            jax.block_until_ready(vg(theta))
            t_g[k].append(time.perf_counter() - t0)
    rows = []
    for k, ((what, _, theta), (_, vg, comp)) in enumerate(zip(problems, fns)):
        val, grad = vg(theta)
        finite = bool(np.isfinite(float(val)) and all(np.all(np.isfinite(np.asarray(v))) for v in jax.tree_util.tree_leaves(grad)))
        s_f, s_g = statistics.median(t_f[k]), statistics.median(t_g[k])
        rows.append({"what": f"gradient / forward, {what}", "batch": batch, "steps": n_steps, "forward_s": s_f,
                     "value_and_grad_s": s_g, "ratio": s_g / s_f, "compile_s": comp, "gradient_finite": finite})
    return rows


# ------------------------------------------------------------------------------------------- profile
# the parts of the mission step the profile attributes time to: each runs inside a jax.named_scope of
# its name whenever the mission calls it (berthjax.mission.parts), so each compiled kernel's op_name
# says which part it came from — no patching of the mission's code needed
PROFILED_PARTS = mission_parts.PARTS


def _profile_parts(comp, args, n_steps: int, n_blocks: int) -> dict:
    """Run the compiled ``comp(*args)`` once under :func:`jax.profiler.trace` and sum its kernel
    (thunk) times over all threads by mission-step part (the outermost ``part:`` scope in the
    kernel's op_name; ``backward`` marks kernels of the transposed program)."""
    import glob
    import re
    import shutil
    import tempfile
    from collections import Counter

    from jax.profiler import ProfileData

    names = {}
    for line in comp.as_text().splitlines():
        mt = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = .*?op_name=\"([^\"]*)\"", line)
        if mt:
            names[mt.group(1)] = mt.group(2)
    jax.block_until_ready(comp(*args))
    d = tempfile.mkdtemp(prefix="berthjax-prof-")
    try:
        with jax.profiler.trace(d):
            t0 = time.perf_counter()
            jax.block_until_ready(comp(*args))
            wall = time.perf_counter() - t0
        pdata = ProfileData.from_file(glob.glob(os.path.join(d, "**", "*.xplane.pb"), recursive=True)[0])
        dur, cnt = Counter(), Counter()
        for plane in pdata.planes:
            for line in plane.lines:
                if "XLAEigen" not in line.name:
                    continue
                for ev in line.events:
                    if ev.name.startswith(("ThunkExecutor", "end:", "Slinky")):
                        continue
                    op = names.get(ev.name, "")
                    part = next((p[5:] for p in op.split("/") if p.startswith("part:")), None)
                    if part is None:
                        last = op.split("/")[-1] if op else ev.name
                        part = "(outside the parts) " + re.sub(r"\.\d+$", "", last)
                    key = ("backward " if "transpose(" in op else "") + part
                    dur[key] += ev.duration_ns
                    cnt[key] += 1
    finally:
        shutil.rmtree(d, ignore_errors=True)
    total = sum(dur.values())
    rows = [{"part": k, "ms": v / 1e6, "share": v / total if total else None,
             "kernels_per_block_step": cnt[k] / (n_steps * n_blocks)} for k, v in dur.most_common()]
    return {"wall_s_under_profiler": wall, "kernel_ms": total / 1e6,
            "kernels_per_block_step": sum(cnt.values()) / (n_steps * n_blocks), "parts": rows}


def profile_mission(prep, batch: int, n_steps: int, block: int, guidance_every: int = 1) -> dict:
    """Where a mission segment's time goes, by part of the mission step (:data:`PROFILED_PARTS`:
    path projection, VPM, land field, plant, DP, …), from XLA's own profiler: the compiled
    program runs once under :func:`jax.profiler.trace` and its kernels' times are summed over all
    threads by the part they came from."""
    from .mission import simulate_batch

    world, x0, m0 = _mission_inputs(prep, batch)
    params = prep.params.replace(guidance_every=guidance_every)
    f = jax.jit(lambda w, x, m: simulate_batch(prep.ship, w, prep.gains, params, x, m, None, n_steps=n_steps,
                                               dt=jnp.float32(0.1), block=block)[0][0].eta)
    comp = f.lower(world, x0, m0).compile()
    out = _profile_parts(comp, (world, x0, m0), n_steps, -(-batch // block))
    what = "mission segment" + (f", guidance every {guidance_every} steps" if guidance_every > 1 else "")
    return {"what": what, "batch": batch, "steps": n_steps, "block": block, "guidance_every": guidance_every, **out}


def profile_gradient(n_steps: int, batch: int) -> dict:
    """:func:`profile_mission` for the value and gradient of :func:`bench_gradient`'s DP berthing
    mission: forward kernels, and the backward pass's (``backward`` parts) by part."""
    from .mission import BLOCK

    loss, dp, _ = _gradient_problem(n_steps, batch)
    comp = jax.jit(jax.value_and_grad(loss)).lower(dp).compile()
    out = _profile_parts(comp, (dp,), n_steps, -(-batch // BLOCK))
    return {"what": "value and gradient, closed-loop DP mission", "batch": batch, "steps": n_steps, **out}


def run_benchmarks(repeats: int = 3, quick: bool = False, log: Callable[[str], None] = print) -> dict:
    """All benchmarks; ``quick`` shrinks horizons (for tests of the command, not for numbers)."""
    from .batching import device_mesh

    t_all = time.perf_counter()
    rows = []
    mesh = device_mesh()
    sc = 0.05 if quick else 1.0
    for batch, steps in ((1, 6000), (1024, 600), (4096, 150)):
        r = bench_plant(batch, max(10, int(steps * sc)), repeats)
        rows.append(r)
        log(f"plant+allocation   batch {batch:5d}  devices {r['devices']}  {r['vessel_steps_per_s'] / 1e6:8.3f} M vessel-steps/s")
    npr = bench_numpy(max(20, int(600 * sc)), repeats)
    rows.append(npr)
    log(f"numpy per-step loop, 1 vessel: {npr['vessel_steps_per_s'] / 1e3:.2f} k vessel-steps/s")
    prep = bench_world(16)
    mission_rows = []
    # (batch, steps, block): one mission runs like `berthjax run` (one block of 8, one device);
    # batches as montecarlo runs them (blocks of 32, or 256 from 4,096 samples on, spread over the
    # devices; 8 for comparison), and one plain vmap
    # and the 4,096-mission case with the guidance at 1 Hz (MissionParams.guidance_every = 10)
    for batch, steps, block, ge in ((1, 2000, 8, 1), (1024, 100, 8, 1), (1024, 100, 32, 1), (4096, 40, 32, 1), (4096, 40, 256, 1),
                                    (4096, 40, None, 1), (4096, 40, 256, 10)):
        if quick and batch > 64:
            batch = 64
        n = max(5, int(steps * sc))
        r = bench_mission(prep, batch, -(-n // ge) * ge, repeats, block=block, mesh=mesh if batch >= 64 else None, guidance_every=ge)
        mission_rows.append(r)
        log(f"{r['what']:42s} batch {batch:5d}  devices {r['devices']}  {r['vessel_steps_per_s'] / 1e3:9.1f} k vessel-steps/s  "
            f"(compile {r['compile_s']:.1f} s)")
    grads = bench_gradient(max(20, int(6000 * sc)), 8, 1 if quick else max(5, repeats), prep=prep)  # a ratio: 5 repeats at least
    for g in grads:
        log(f"{g['what']}, {g['steps']} steps, batch {g['batch']}: {g['ratio']:.2f}x "
            f"(forward {g['forward_s']:.2f} s, value+grad {g['value_and_grad_s']:.2f} s, finite {g['gradient_finite']})")
    g = grads[0]
    profs = []
    for pr in (profile_mission(prep, 256, 5 if quick else 50, 32), profile_mission(prep, 1024, 5 if quick else 20, 256),
               profile_mission(prep, 1024, 10 if quick else 20, 256, guidance_every=10), profile_gradient(20 if quick else 300, 8)):
        profs.append(pr)
        log(f"profile: {pr['what']}, batch {pr['batch']}" + (f" in blocks of {pr['block']}" if "block" in pr else "")
            + f": {pr['kernel_ms']:.0f} ms in kernels, {pr['kernels_per_block_step']:.0f} kernels per block and step; by part:")
        for r in pr["parts"][:10]:
            log(f"    {100 * r['share']:5.1f} %  {r['kernels_per_block_step']:6.1f} kernels/step  {r['part']}")
    mc_rate = mission_rows[4]["vessel_steps_per_s"]  # blocks of 256: what `berthjax montecarlo` runs 10,000 samples in
    return {
        "machine": machine(),
        "dtype": "float32",
        "quick": quick,
        "plant": rows,
        "mission": mission_rows,
        "gradient": grads,
        "mission_compile_s": mission_rows[0]["compile_s"],
        "profile": profs,
        "targets": {
            "mission_vessel_steps_per_s_at_4096": {"target": 2e6, "blocks_of_32": mission_rows[3]["vessel_steps_per_s"],
                                                   "blocks_of_256": mission_rows[4]["vessel_steps_per_s"],
                                                   "plain_vmap": mission_rows[5]["vessel_steps_per_s"],
                                                   "blocks_of_256_guidance_at_1_hz": mission_rows[6]["vessel_steps_per_s"]},
            "gradient_over_forward": {"target": 4.0, "measured": g["ratio"]},
            "mission_compile_s": {"target": 20.0, "measured": mission_rows[0]["compile_s"]},
            "missions_10000x30min_estimate_s": {"target": 180.0, "measured": 10000 * 18000 / mc_rate,
                                                "guidance_at_1_hz": 10000 * 18000 / mission_rows[6]["vessel_steps_per_s"]},
        },
        "numpy_speedup_plant_best": max(r["vessel_steps_per_s"] for r in rows[:-1]) / npr["vessel_steps_per_s"],
        "wall_s": time.perf_counter() - t_all,
    }
