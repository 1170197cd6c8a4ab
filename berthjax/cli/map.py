"""``berthjax map import SOURCE``: a harbour map (TOML + PNG) from OpenStreetMap data or GeoJSON."""

from __future__ import annotations

import argparse
import json
import os
import sys

from .common import UserError, _check_output, _parse_floats, _text_writer, _write_together


def cmd_map_import(args: argparse.Namespace) -> int:
    from ..charts import ChartError, import_chart

    _check_output(args.out, "out")
    if not args.out.lower().endswith(".toml"):
        raise UserError(f"--out {args.out!r}: write the map as a .toml file (its image goes beside it as .png)")
    bbox = _parse_floats(args.bbox, (4,), "--bbox")
    quay = _parse_floats(args.quay, (2,), "--quay") if args.quay else None
    start = _parse_floats(args.start, (3, 4), "--start") if args.start else None
    planner = {}
    if args.margin is not None:
        planner["safety_margin"] = args.margin
    for k in ("turn_penalty", "min_turn_radius"):
        if getattr(args, k) is not None:
            planner[k] = getattr(args, k)
    if args.berth_offset is not None and not (0 < args.berth_offset <= 200):
        raise UserError(f"--berth-offset {args.berth_offset} m must lie in (0, 200]")
    png = os.path.splitext(args.out)[0] + ".png"
    try:
        m = import_chart(args.source, bbox, args.resolution, name=args.name, image_name=os.path.basename(png), quay=quay,
                         berth_offset_m=args.berth_offset or 24.0, berth_heading_deg=args.berth_heading, start=start,
                         planner=planner or None, attribution=args.attribution)
    except ChartError as e:
        raise UserError(str(e)) from None
    import cv2

    def write_png(tmp):
        if not cv2.imwrite(tmp, m.image):
            raise UserError(f"cannot write {png}")

    files = [(png, write_png), (args.out, _text_writer(m.toml))]
    if args.report:
        files.append((args.report, _text_writer(json.dumps(m.report, indent=1) + "\n")))
    _write_together(files)  # the map file, its image and the report: all or none
    if not args.quiet:
        r = m.report
        print(f"map import: {r['source']} -> {args.out} + {os.path.basename(png)}: {r['pixels'][1]}x{r['pixels'][0]} px at "
              f"{args.resolution:g} m ({r['size_m'][1]:.0f} x {r['size_m'][0]:.0f} m), water {100 * r['water_fraction']:.0f} %, "
              f"{r['coastline_ways']} coastline ways ({r['chain_ends_extended_to_the_box_edge']} chain ends extended to the box), "
              f"{r['structure_areas'] + r['structure_lines']} structures; projection error <= {r['projection_error_bound_m']:.2f} m",
              file=sys.stderr)
        if m.berth:
            print(f"  berth at north {m.berth['north']:.1f} m, east {m.berth['east']:.1f} m, heading {m.berth['heading_deg']:.1f} deg",
                  file=sys.stderr)
    return 0


def register(sub) -> None:
    """Add ``berthjax map import`` and its flags to the subcommand parsers."""
    mp = sub.add_parser("map", help="harbour maps: import one from OpenStreetMap (.osm, .osm.pbf) or GeoJSON")
    msub = mp.add_subparsers(dest="map_command", metavar="SUBCOMMAND")
    imp = msub.add_parser("import", help="project, assemble and rasterise a chart into a map (TOML + PNG)")
    imp.add_argument("source", help="chart file: .osm (XML), .osm.pbf (needs pip install osmium) or .geojson (WGS84)")
    imp.add_argument("--bbox", required=True, help="MIN_LON,MIN_LAT,MAX_LON,MAX_LAT (deg, WGS84)")
    imp.add_argument("--resolution", type=float, required=True, help="metres per pixel")
    imp.add_argument("--out", required=True, help="the map TOML to write (the PNG goes beside it)")
    imp.add_argument("--name", help="map name (default: the source's)")
    imp.add_argument("--quay", help="LAT,LON near the quay edge to berth at (the berth goes on its water side)")
    imp.add_argument("--berth-heading", type=float, help="preferred berthing heading, deg (the edge's direction nearest it)")
    imp.add_argument("--berth-offset", type=float, help="berth distance from the quay edge, m (half beam + gap; default 24)")
    imp.add_argument("--start", help="LAT,LON,HEADING_DEG[,SPEED] default start pose")
    imp.add_argument("--margin", type=float, help="planner safety margin for this map (m)")
    imp.add_argument("--turn-penalty", type=float, help="planner turn penalty for this map (m/rad²)")
    imp.add_argument("--min-turn-radius", type=float, help="planner minimum turning radius for this map (m)")
    imp.add_argument("--attribution", help="one line naming the data's source and licence, written into the map file")
    imp.add_argument("--report", help="write the import report (JSON) here")
    imp.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    imp.set_defaults(func=cmd_map_import)

    def no_sub(args):
        raise UserError("map: a subcommand is required (import)")

    mp.set_defaults(func=no_sub)
