"""``berthjax plan``: A* on a harbour map (numpy/numba; no JAX) → plan.json and a figure."""

from __future__ import annotations

import argparse
import json
import sys

from .common import UserError, _check_outputs, _json_clean, _parse_floats, _text_writer, _write_together


def cmd_plan(args: argparse.Namespace) -> int:
    from ..maps import MapError, Pose, load_map
    from ..planner import PlanError, PlannerOptions, plan

    _check_outputs(args, ("out", "plot"), inputs=(args.map,))
    try:
        m = load_map(args.map)
        start = None
        if args.start is not None:
            v = _parse_floats(args.start, (2, 3), "--start")
            start = Pose(v[0], v[1], v[2] if len(v) == 3 else (m.start.heading_deg if m.start else 0.0))
        goal = tuple(_parse_floats(args.goal, (2,), "--goal")) if args.goal is not None else None
        if args.connect is not None and args.connect < 1:
            raise UserError(f"--connect must be >= 1, got {args.connect}")
        opts = PlannerOptions.for_map(m, connect=args.connect, proximity=args.proximity, turn_penalty=args.turn_penalty,
                                      heading_aware=True if args.heading_aware else None, min_turn_radius=args.min_turn_radius,
                                      safety_margin=args.margin)
        res = plan(m, start, goal, opts)
    except (MapError, PlanError) as e:
        raise UserError(str(e)) from None
    out = _json_clean(res.to_json())
    print(f"plan on {m.name}: {res.length_m:.0f} m, cost {res.cost:.1f}, {res.nodes_expanded} nodes expanded, "
          f"search {res.runtime_s:.3f} s (+ {res.compile_s:.2f} s numba compiling or loading it), cost map {res.costmap_s:.3f} s, min clearance {res.min_clearance_m:.1f} m, "
          f"min radius {_radius(res.min_turn_radius_m)}"
          + ("" if res.smooth_ok else "; the smoothed path leaves the dilated free space (smooth_ok = false)"), file=sys.stderr)
    if args.out is None:
        print(json.dumps(out))
    files = [(args.out, _text_writer(json.dumps(out, indent=1) + "\n"))] if args.out is not None else []
    if args.plot is not None:
        from ..plotting import plot_plan

        files.append((args.plot, lambda tmp: plot_plan(m, res, tmp)))
    _write_together(files)
    return 0


def _radius(r: float) -> str:
    """A turning radius for the summary: 'straight' beyond 100 km (a path without a bend)."""
    return "straight" if not r < 1e5 else f"{r:.0f} m"


def register(sub) -> None:
    """Add ``berthjax plan`` and its flags to the subcommand parsers."""
    pl = sub.add_parser("plan", help="plan a path on a harbour map (A* with the thesis's augmentations)")
    pl.add_argument("map", help="map TOML file or a shipped map name (rijeka, port)")
    pl.add_argument("--start", help="N,E[,HDG] start pose in m (and deg); default the map's [start]")
    pl.add_argument("--goal", help="N,E goal in m; default the berth's approach point P_b^i")
    pl.add_argument("--connect", type=int, help="connecting distance k (default 8)")
    pl.add_argument("--proximity", choices=("none", "inverse", "exp"), help="proximity weighting: eq. 4.1 (inverse) or 4.2 (exp, default)")
    pl.add_argument("--turn-penalty", type=float, help="r in r·θ² (m/rad²); 0 disables")
    pl.add_argument("--heading-aware", action="store_true", help="exact search over cell × heading (slower)")
    pl.add_argument("--min-turn-radius", type=float, help="minimum turning radius for the heading-aware search (m)")
    pl.add_argument("--margin", type=float, help="obstacle dilation / safety margin (m)")
    pl.add_argument("--out", help="write plan.json here (default: print it)")
    pl.add_argument("--plot", help="write a figure (PNG) here")
    pl.add_argument("-q", "--quiet", action="store_true", help="no progress or summary on stderr")
    pl.set_defaults(func=cmd_plan)
