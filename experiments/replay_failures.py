"""Replay the failures of a ``mission_obstacles.py`` run and print how each one ended.

Reads the JSON that ``experiments/mission_obstacles.py`` wrote, takes the failed fields of one
case (scenario × weather, method ``replan``), runs them again as one batch through the same
re-planning mission (:func:`berthjax.replan.run_batch`), and prints, for each, its outcome, the
stop it was asked for (if any) and the last ``--minutes`` before it ended every 15 s: surge and
sway speed, yaw rate, heading, speed set-point, whether the VPM steered, phase, hull clearance,
cross-track error and the produced τ — what tells a late decision from a drift from a VPM that
never engaged.

    python experiments/replay_failures.py experiments/out/mission_obstacles_mirrored.json --scenario kiel --mirror --weather weather [--plot DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mission_obstacles as MO  # noqa: E402  (the same field worlds and weather as the run being replayed)

from berthjax import mission as M  # noqa: E402
from berthjax.maps import load_map  # noqa: E402
from berthjax.obstacle_fields import ObstacleField  # noqa: E402
from berthjax.replan import run_batch  # noqa: E402
from berthjax.runner import batch_world, expand, prepare  # noqa: E402
from berthjax.scenario_file import load_scenario, shipped_scenarios  # noqa: E402


def _reason(code: int) -> str:
    """The kind of stop asked for (:data:`berthjax.mission.STOP_REASONS`; the obstacle's number is in the run's JSON)."""
    return {M.STOP_NONE: "none", M.STOP_PAUSE: "a stop-and-go pause"}.get(code, M.STOP_REASONS[code].format(k="…"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--mirror", action="store_true")
    ap.add_argument("--weather", default="weather", choices=sorted(MO.WEATHER))
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--plot", metavar="DIR", help="also draw each failure (harbour, routes, track, hull every 60 s) as DIR/failure_N.png")
    a = ap.parse_args(argv)
    try:
        with open(a.json) as f:
            report = json.load(f)
    except (OSError, ValueError) as e:
        ap.error(f"{a.json}: cannot read it as a mission_obstacles.py report ({e})")
    key = f"{a.scenario}{' (mirrored)' if a.mirror else ''} / {a.weather} / replan"
    if key not in report.get("cases", {}):
        ap.error(f"{a.json}: no case {key!r} (cases: {', '.join(report.get('cases', {}))})")
    fails = report["cases"][key]["failures"]
    if not fails:
        print(f"{key}: no failures")
        return 0
    spec = load_scenario(shipped_scenarios()[a.scenario])
    spec.circles = []
    harbour = load_map(spec.map)
    harbour = harbour.mirrored() if a.mirror else harbour
    prep = prepare(spec, harbour=harbour)
    opts = spec.planner.options(harbour, float(prep.ship.vessel.B))
    goal = (float(prep.berth_initial[0]), float(prep.berth_initial[1]))
    fields = [ObstacleField(tuple(tuple(c) for c in f["field"]["circles"]), tuple(tuple(map(tuple, p)) for p in f["field"]["polygons"]))
              for f in fails]
    worlds = [MO.field_world(prep.world, fld, MO.WEATHER[a.weather]) for fld in fields]
    x0, m0 = expand(prep.x0, len(worlds)), expand(prep.m0, len(worlds))
    n = int(round(spec.duration / spec.dt))
    (_, m, _), recs, log = run_batch(prep.ship, batch_world(worlds), prep.gains, prep.params, x0, m0, n, float(spec.dt), harbour, goal,
                                     opts, record=True)
    rec = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=1), *[jax.device_get(r) for r in recs])
    m = jax.device_get(m)
    back, every = int(round(a.minutes * 60 / spec.dt)), int(round(15.0 / spec.dt))
    for i in range(len(worlds)):
        k = int(round(float(m.t_end[i]) / spec.dt)) - 1 if float(m.t_end[i]) >= 0 else n - 1
        print(f"--- failure {i + 1}: {M.outcome(int(m.status[i]))} at t = {float(m.t_end[i]):.1f} s after {int(log.replans[i])} re-plans; "
              f"stop asked: {bool(m.stop[i])} ({_reason(int(m.stop_reason[i]))}), DP on: {bool(m.dp_on[i])}")
        for j in range(max(0, k - back), k + 1, every):
            nu, eta = rec.x.nu[i, j], rec.x.eta[i, j]
            print(f"  t {rec.t[i, j]:7.1f} s  u {nu[0]:5.2f}  v {nu[1]:5.2f} m/s  r {np.degrees(nu[2]):6.3f} °/s  ψ {np.degrees(eta[2]):7.1f}°  "
                  f"u_d {rec.u_d[i, j]:4.2f}  VPM {'on ' if rec.vpm_active[i, j] else 'off'}  phase {int(rec.phase[i, j])}  "
                  f"clearance {rec.clearance[i, j]:7.1f} m  e {rec.e[i, j]:7.1f} m  τ {np.round(rec.tau[i, j] / 1e3).astype(int)} kN, kN·m")
    if a.plot:
        try:
            os.makedirs(a.plot, exist_ok=True)
        except OSError as e:
            ap.error(f"--plot {a.plot}: cannot make that folder ({e.strerror})")
        for i, fld in enumerate(fields):
            k = int(round(float(m.t_end[i]) / spec.dt)) if float(m.t_end[i]) >= 0 else n
            out = os.path.join(a.plot, f"failure_{i + 1}.png")
            _plot_failure(harbour, prep, fld, rec.x.eta[i, :k], log.routes[i], float(spec.dt),
                          f"{key}, failure {i + 1}: {M.outcome(int(m.status[i]))} at {float(m.t_end[i]):.0f} s, {int(log.replans[i])} re-plans",
                          out)
            print(f"wrote {out}")
    return 0


def _plot_failure(harbour, prep, fld, eta, route, dt, title, out):
    """The harbour round the track, the route planned before the mission, the route flown last, the
    track, the hull every 60 s (grey) and where the mission ended (red), the obstacles."""
    from berthjax.plotting.figure import _draw_obstacles, _plt, draw_map, hull_outline

    plt = _plt()
    L, B = float(prep.ship.vessel.L), float(prep.ship.vessel.B)
    fig, ax = plt.subplots(figsize=(8, 8))
    draw_map(ax, harbour)
    _draw_obstacles(ax, fld)
    plan = np.asarray(prep.plan_points)
    ax.plot(plan[:, 1], plan[:, 0], "k--", lw=0.8, label="route planned before the mission")
    ax.plot(route[:, 1], route[:, 0], "C0-", lw=1.0, label="route flown last")
    ax.plot(eta[:, 1], eta[:, 0], "C3-", lw=0.8, label="track")
    for j in range(0, len(eta), max(1, int(round(60.0 / dt)))):
        hull = hull_outline(*eta[j], L, B)
        ax.plot(hull[:, 0], hull[:, 1], color="0.4", lw=0.5)
    hull = hull_outline(*eta[-1], L, B)
    ax.fill(hull[:, 0], hull[:, 1], color="C3", alpha=0.7, label="the hull at the end")
    lo, hi = eta[:, :2].min(axis=0) - 400.0, eta[:, :2].max(axis=0) + 400.0
    ax.set_xlim(lo[1], hi[1])
    ax.set_ylim(lo[0], hi[0])
    ax.set_title(title, fontsize=9)
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
