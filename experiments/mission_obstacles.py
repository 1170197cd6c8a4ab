"""Unforeseen-obstacle robustness: random obstacle fields on the planned route of each shipped harbour
mission, calm and in 0.3 m/s current + 10 m/s wind, thrust allocation on, side by side for the
avoidance methods on the same fields.

    python experiments/mission_obstacles.py [--fields 32] [--seed 0] [--mirror] [--method replan,vpm,thesis,gmpc,gmpc-sample]
        [--scenarios demo,kiel] [--polygons 0.3] [--allocation scale|redistribute] [--tight-guidance] [--only 6,15]
        [--resume-margins 60,40,20] [--step-off 60|off] [--gains FILE]

Fields: :func:`berthjax.obstacle_fields.draw_field` (1–3 obstacles of radius 20–80 m within ±120 m
of the route; ``--polygons`` the fraction that are polygons), each classified *passable* or not by
re-running the planner with the field burnt in (:func:`berthjax.obstacle_fields.passable`).
Methods: ``replan`` — the mission default: re-plan round sensed obstacles between 30 s segments,
stop where no passage is left (:mod:`berthjax.replan`), the mission's VPM underneath; ``vpm`` — the
mission's harbour VPM alone (the method before re-planning); ``thesis`` — the thesis's VPM as it
stands (``MissionGains.avoidance = "thesis"``: point distances, heading, the waypoint one sensor
range ahead, no harbour add-ons, no clustering) over the same path following, speed profile and DP;
``gmpc`` — the gradient MPC in place of the VPM (:mod:`berthjax.gradient_mpc`, a decision every
30 s, :mod:`berthjax.mission.mpc`), ``gmpc-sample`` — its sampling version on the same prediction and
cost (the constant course-offset × speed-factor grid).  With ``--mirror`` every harbour is
mirrored east–west (an unseen layout: nothing was tuned on it).  ``--allocation`` sets the ship's
thrust allocation (the scenario key ``allocation``: the shipped harbour scenarios redistribute);
``--tight-guidance`` plans with that allocation's own, tighter turning capability (the variant
measured and not chosen: :mod:`berthjax.capability`).

Writes experiments/out/mission_obstacles[_mirrored].json: per scenario × weather × method the
status counts, berthed among passable, stopped among impassable, the 1st-percentile hull
clearance to the unforeseen obstacles, and every failure's field (replayable).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax import mission as M
from berthjax.costmap import distance_to_obstacles
from berthjax.field_missions import WEATHER, detours as _detours, field_world, obstacle_clearance as _obstacle_clearance
from berthjax.maps import load_map
from berthjax.mission.mpc import MPCOptions, run_batch as run_mpc
from berthjax.obstacle_fields import draw_field, passable
from berthjax.replan import ReplanOptions, run_batch
from berthjax.runner import batch_world, expand, prepare
from berthjax.scenario_file import load_gains, load_scenario, shipped_scenarios


def _tight_guidance(ship) -> dict:
    """Gains and mission parameters that plan with the turning capability of the ship's own allocation
    (the redistributing one turns on 247 m at 4 m/s instead of 1515 m: berthjax.capability)."""
    from berthjax.capability import capability
    from berthjax.vpm import VPMParams

    cap = capability(ship, allocation=ship.allocation)
    gains = M.MissionGains.default(ship)
    gains = gains.replace(vpm=VPMParams.thesis(omega_max=cap.omega_max, alpha_max=cap.alpha_max, min_gap=cap.vpm_min_gap))
    f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    params = M.MissionParams.for_ship(ship).replace(turn_radii=f(cap.turn_radii), vpm_trigger=f(cap.blocking_margin),
                                                     traffic_omega_max=f(cap.omega_max))
    return {"gains": gains, "params": params}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mirror", action="store_true")
    ap.add_argument("--method", default="replan,vpm")
    ap.add_argument("--scenarios", default="")
    ap.add_argument("--weather", default="calm,weather")
    ap.add_argument("--polygons", type=float, default=0.0, help="fraction of the obstacles that are polygons")
    ap.add_argument("--obstacles", default="1,3", help="fewest,most obstacles per field (default 1,3)")
    ap.add_argument("--radii", default="20,80", help="smallest,largest radius (m; default 20,80)")
    ap.add_argument("--allocation", choices=("scale", "redistribute"),
                    help="the ship's thrust allocation (default: the scenario's key `allocation`; Ship.allocation)")
    ap.add_argument("--tight-guidance", action="store_true",
                    help="plan with the R(u) and VPM ω_max of --allocation itself (default: of the scaling allocation, "
                         "berthjax.capability) — the variant measured and not chosen")
    ap.add_argument("--check-clearance", type=float, default=None, metavar="M",
                    help="the re-planner's predictive check asks for this hull clearance (m; default ReplanOptions.safe_clearance)")
    ap.add_argument("--turn-on-spot", type=float, default=None, metavar="DEG",
                    help="a paused ship whose route is not yet safe turns on the spot onto it first, where it leaves more than DEG off "
                         "its heading (ReplanOptions.turn_on_spot_deg; default off)")
    ap.add_argument("--resume-margins", default=None, metavar="M,M,…",
                    help="a paused ship's route farther off the land: the first of these extra margins (m) that leaves one "
                         "(ReplanOptions.resume_land_margin_m; default 60,40,20; 60 alone is the law before 9a7802c)")
    ap.add_argument("--step-off", default=None, metavar="M|off",
                    help="a paused ship held closer than the check's clearance steps off this far first (ReplanOptions.step_off_m; "
                         "default 60; off is the law before 9a7802c)")
    ap.add_argument("--mpc-segment", type=float, default=None, metavar="S",
                    help="gmpc: the decision period (s; default MPCOptions.segment_s, 30)")
    ap.add_argument("--mpc-replan", type=float, default=None, metavar="S",
                    help="gmpc: a pause that has lasted S seconds is handed to the A* re-planner (MPCOptions.replan_after_s)")
    ap.add_argument("--mpc-check-handback", action="store_true",
                    help="gmpc: when the MPC hands back, fly the LOS's way back ahead; predicted to touch, a route round what was sensed "
                         "(MPCOptions.check_handback)")
    ap.add_argument("--mpc-plan-first", action="store_true",
                    help="gmpc: when the MPC engages for an obstacle, a route round what was sensed first where one flies clear "
                         "(MPCOptions.plan_first)")
    ap.add_argument("--gains", default=None, metavar="FILE",
                    help="a gains file applied to every mission (e.g. the [gmpc] table of berthjax tune harbour for --method gmpc)")
    ap.add_argument("--only", default="", metavar="I,J,…",
                    help="fly only these fields (0-based indices of the --fields drawn; the draw is the same) — to look again at a few")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "out", "mission_obstacles.json"))
    a = ap.parse_args(argv)
    try:
        MPCOptions(**({} if a.mpc_segment is None else {"segment_s": a.mpc_segment}), replan_after_s=a.mpc_replan)
    except ValueError as e:
        ap.error(f"--mpc-segment / --mpc-replan: {e}")
    methods = [s for s in a.method.split(",") if s]
    if not methods or set(methods) - {"replan", "vpm", "thesis", "gmpc", "gmpc-sample"}:
        ap.error(f"--method: a comma-separated list of replan, vpm, thesis, gmpc, gmpc-sample, got {a.method!r}")
    if a.check_clearance is not None and not (math.isfinite(a.check_clearance) and a.check_clearance >= 0):
        ap.error(f"--check-clearance: a finite number of metres >= 0, got {a.check_clearance!r}")
    if a.turn_on_spot is not None and not (math.isfinite(a.turn_on_spot) and 0 < a.turn_on_spot <= 180):
        ap.error(f"--turn-on-spot: a number of degrees in (0, 180], got {a.turn_on_spot!r}")
    resume_opts = {}
    if a.resume_margins is not None:
        try:
            resume_opts["resume_land_margin_m"] = ReplanOptions(resume_land_margin_m=tuple(float(v) for v in a.resume_margins.split(","))
                                                                ).resume_land_margin_m
        except ValueError:
            ap.error(f"--resume-margins: a comma-separated list of finite metres >= 0, got {a.resume_margins!r}")
    if a.step_off is not None:
        try:
            resume_opts["step_off_m"] = None if a.step_off == "off" else ReplanOptions(step_off_m=float(a.step_off)).step_off_m
        except ValueError:
            ap.error(f"--step-off: a finite number of metres > 0, or off, got {a.step_off!r}")
    names = [s for s in a.scenarios.split(",") if s] or [n for n in shipped_scenarios() if n != "rijeka-x10"]
    report = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}", "seed": a.seed,
              "fields": {"obstacles": a.obstacles, "radii_m": a.radii, "polygon_fraction": a.polygons},
              "check_clearance_m": ReplanOptions().safe_clearance if a.check_clearance is None else a.check_clearance,
              "only": a.only or None, "turn_on_spot_deg": a.turn_on_spot,
              "resume_land_margin_m": list(resume_opts.get("resume_land_margin_m", ReplanOptions().resume_land_margin_m)),
              "step_off_m": resume_opts.get("step_off_m", ReplanOptions().step_off_m), "gains": a.gains,
              "mpc_segment_s": MPCOptions().segment_s if a.mpc_segment is None else a.mpc_segment,
              "mpc_replan_after_s": a.mpc_replan, "mpc_check_handback": a.mpc_check_handback,
              "mpc_plan_first": a.mpc_plan_first, "cases": {}}
    for name in names:
        spec = load_scenario(shipped_scenarios()[name])
        if a.allocation is not None:
            spec.allocation = a.allocation
        spec.circles = []
        if a.polygons > 0:  # polygon slots in the world (empty, masked), filled per field: as a study drawing random polygons
            spec.montecarlo = dict(spec.montecarlo, random_polygons=a.polygons)
        harbour = load_map(spec.map)
        if a.mirror:
            harbour = harbour.mirrored()
        if a.tight_guidance:
            prep = prepare(spec, harbour=harbour, **_tight_guidance(spec.build_ship()))
        else:
            prep = prepare(spec, harbour=harbour)
        base_gains = load_gains(a.gains, prep.gains) if a.gains else prep.gains  # e.g. a [gmpc] table from berthjax tune harbour
        opts = spec.planner.options(harbour, float(prep.ship.vessel.B))
        goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
        rng = np.random.default_rng([a.seed, sum(map(ord, name)), int(a.mirror)])
        dist = distance_to_obstacles(harbour.free, harbour.resolution)
        lo, hi = (int(v) for v in a.obstacles.split(","))
        r_lo, r_hi = (float(v) for v in a.radii.split(","))
        fields = [draw_field(rng, harbour, prep.plan_points, prep.plan_points[0], goal, n_obstacles=(lo, hi), polygon_fraction=a.polygons,
                             radii=(r_lo, r_hi), land_distance=dist) for _ in range(a.fields)]
        index = list(range(len(fields)))
        if a.only:
            try:
                index = sorted({int(v) for v in a.only.split(",")})
            except ValueError:
                ap.error(f"--only: a comma-separated list of field indices, got {a.only!r}")
            if not all(0 <= i < len(fields) for i in index):
                ap.error(f"--only: indices must lie in 0…{len(fields) - 1} (--fields {a.fields}), got {a.only!r}")
            fields = [fields[i] for i in index]
        t0 = time.perf_counter()
        ok = np.array([passable(harbour, f, prep.start_pose, goal, opts) for f in fields])
        print(f"{name}{' (mirrored)' if a.mirror else ''}: {ok.sum()}/{len(fields)} fields passable ({time.perf_counter() - t0:.0f} s)", flush=True)
        n = int(round(spec.duration / spec.dt))
        for wname in a.weather.split(","):
            worlds = [field_world(prep.world, f, WEATHER[wname]) for f in fields]
            wb = batch_world(worlds)
            x0, m0 = expand(prep.x0, len(worlds)), expand(prep.m0, len(worlds))
            for method in methods:
                t0 = time.perf_counter()
                mpc_info = {}
                if method == "replan":
                    ropts = ReplanOptions(turn_on_spot_deg=a.turn_on_spot, **resume_opts)
                    if a.check_clearance is not None:
                        ropts = dataclasses.replace(ropts, safe_clearance=a.check_clearance)
                    (x, m, _), recs, log = run_batch(prep.ship, wb, base_gains, prep.params, x0, m0, n, float(spec.dt), harbour, goal, opts,
                                                     options=ropts, record=True)
                    replans, reasons, stops = log.replans.tolist(), log.reasons, log.stops.tolist()
                elif method.startswith("gmpc"):  # the gradient MPC (gmpc) or its sampling version on the same cost (gmpc-sample)
                    gains = base_gains.replace(avoidance="gmpc")
                    m0g = m0.replace(mpc=expand(M.MPCCommand.idle(), len(worlds)))
                    (x, m, _), recs, mlog = run_mpc(prep.ship, wb, gains, prep.params, x0, m0g, n, float(spec.dt),
                                                    MPCOptions(method="sample" if method == "gmpc-sample" else "gradient",
                                                               replan_after_s=a.mpc_replan, check_handback=a.mpc_check_handback, plan_first=a.mpc_plan_first,
                                                               **({} if a.mpc_segment is None else {"segment_s": a.mpc_segment})), record=True,
                                                    replan=(harbour, goal, opts))
                    replans, reasons, stops = mlog.replans.tolist(), mlog.reasons, mlog.stops.tolist()
                    mpc_info = {"mpc_engaged_decisions": int(mlog.engaged.sum()), "mpc_decisions": int(mlog.decisions.sum()),
                                "mpc_resumes": int(mlog.resumes.sum()), "mpc_replans": int(mlog.replans.sum()),
                                "mpc_handback_checks": mlog.handback_checks, "mpc_handback_routes": int(mlog.handbacks.sum()),
                                "mpc_planned_first": int(mlog.planned_first.sum()),
                                "mpc_solve_s": mlog.solve_s}
                else:  # vpm: the mission's harbour VPM alone; thesis: the thesis's VPM as it stands (MissionGains.avoidance)
                    gains = base_gains if method == "vpm" else base_gains.replace(avoidance="thesis")
                    recs = []
                    x, m, rep = x0, m0, None
                    seg = 300
                    for k in range(0, n, seg):
                        (x, m, rep), rec = M.simulate_batch(prep.ship, wb, gains, prep.params, x, m, rep, n_steps=seg, dt=jnp.float32(spec.dt),
                                                            record=True)
                        recs.append(jax.device_get(rec))
                        if not bool(np.any(np.asarray(m.status) == M.RUNNING)):
                            break
                    replans, reasons, stops = [0] * len(worlds), [""] * len(worlds), [0] * len(worlds)
                wall = time.perf_counter() - t0
                m = jax.device_get(m)
                st = [M.outcome(v) for v in m.status]
                clear = _obstacle_clearance(prep, worlds, recs)
                detour = _detours(prep, recs)
                B = float(prep.ship.vessel.B)
                single = [i for i in range(len(fields)) if len(fields[i]) == 1 and fields[i].circles and st[i] == "berthed"]
                excess = [detour[i] - (fields[i].circles[0][2] + B + 150.0) for i in single]
                # traffic (a scenario with [[traffic]]): each mission's least hull-to-hull distance to a target
                cpa = (np.asarray(m.traffic.min_cpa, float) if m.traffic is not None and m.traffic.min_cpa is not None
                       else np.full(len(st), np.nan))
                cpa = np.where(np.isfinite(cpa) & (cpa < 1e6), cpa, np.nan)
                counts = {k: st.count(k) for k in sorted(set(st))}
                berthed_p = sum(1 for i in range(len(st)) if ok[i] and st[i] == "berthed")
                stopped_i = sum(1 for i in range(len(st)) if not ok[i] and st[i] == "stopped")
                key = f"{name}{' (mirrored)' if a.mirror else ''} / {wname} / {method}"
                report["cases"][key] = {
                    "allocation": spec.allocation, "tight_guidance": bool(a.tight_guidance),
                    "counts": counts, "fields": len(fields), "passable": int(ok.sum()), "berthed_among_passable": berthed_p,
                    "stopped_among_impassable": stopped_i, "wall_s": wall,
                    "obstacle_clearance_p1_m": float(np.percentile(clear, 1)), "obstacle_clearance_min_m": float(clear.min()),
                    "replans": int(np.sum(replans)), "stops": int(np.sum(stops)), **mpc_info,
                    "traffic_cpa_min_m": float(np.nanmin(cpa)) if np.isfinite(cpa).any() else None,
                    "traffic_cpa_p1_m": float(np.nanpercentile(cpa, 1)) if np.isfinite(cpa).any() else None,
                    "single_obstacle_fields": len(single),
                    "detour_over_target_max_m": float(max(excess)) if excess else None,
                    "detour_target_met": int(sum(e <= 0 for e in excess)),
                    "per_field": [{"field_index": index[i], "status": st[i], "passable": bool(ok[i]), "obstacle_clearance_m": float(clear[i]), "replans": int(replans[i]),
                                   "stops": int(stops[i]), "traffic_cpa_m": None if np.isnan(cpa[i]) else float(cpa[i]), "detour_m": float(detour[i]), "n_obstacles": len(fields[i]),
                                   "reason": reasons[i]} for i in range(len(st))],
                    "closest_fields": [fields[i].to_json() for i in np.argsort(clear)[:3]],
                    "failures": [{"field_index": index[i], "field": fields[i].to_json(), "passable": bool(ok[i]), "status": st[i], "reason": reasons[i],
                                  "obstacle_clearance_m": float(clear[i])}
                                 for i in range(len(st)) if st[i] not in ("berthed",) and not (st[i] == "stopped" and not ok[i])]}
                _write(a, report)
                print(f"  {wname:7s} {method:6s}: {counts}; berthed {berthed_p}/{int(ok.sum())} passable, stopped {stopped_i}/"
                      f"{int((~ok).sum())} impassable; obstacle clearance p1 {np.percentile(clear, 1):.0f} m, min {clear.min():.0f} m; "
                      f"{int(np.sum(replans))} re-plans, {int(np.sum(stops))} stops; "
                      + (f"traffic CPA min {np.nanmin(cpa):.0f} m; " if np.isfinite(cpa).any() else "")
                      + f"detour ≤ r + B + 150 m on {sum(e <= 0 for e in excess)}/{len(single)} single-obstacle fields "
                      f"({wall:.0f} s)", flush=True)
    _write(a, report)
    return 0


def _write(a, report) -> None:
    out = a.out if not a.mirror else a.out.replace(".json", "_mirrored.json")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with open(out, "w") as f:
        json.dump(report, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
