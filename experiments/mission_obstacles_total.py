"""The totals over several ``experiments/mission_obstacles.py`` reports: per set (scenario ×
mirror × weather × method) and over all of them, the outcomes, berthed among passable, stops and
the hull clearance to the unforeseen obstacles (1st percentile, minimum).

    python experiments/mission_obstacles_total.py REPORT.json [REPORT.json …] [--refly REPORT.json …] [--method M]

``--refly``: reports of ``--only`` runs that flew some fields again (at a later commit): their
fields replace the same set's fields of the same index, and the set says how many were replaced.
A refly report's seed must match its set's (a field index means nothing across seeds).
``--method``: only the sets flown with that avoidance method (a report may hold several side by side).
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def _load(path, ap):
    try:
        with open(path) as f:
            rep = json.load(f)
        for c in rep["cases"].values():  # every field record has what the totals read
            for r in c["per_field"]:
                r["field_index"], r["status"], r["passable"], float(r["obstacle_clearance_m"]), r["stops"]
        return rep["seed"], rep["cases"], json.dumps(rep.get("fields"), sort_keys=True)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        ap.error(f"{path}: cannot read it as a mission_obstacles.py report ({e})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+")
    ap.add_argument("--refly", nargs="*", default=[])
    ap.add_argument("--method", help="only the sets of this method (replan, vpm, thesis, gmpc, gmpc-sample)")
    a = ap.parse_args(argv)
    sets = {}  # (seed, case) -> {field_index: per-field record}
    drawn = {}  # (seed, case) -> how its fields were drawn (obstacles, radii, polygons)
    for path in a.reports:
        seed, cases, how = _load(path, ap)
        for case, c in cases.items():
            if a.method is not None and case.rsplit(" / ", 1)[-1] != a.method:
                continue
            key = (seed, case)
            if key in sets:
                ap.error(f"{path}: set {case!r} of seed {seed} is in two reports")
            sets[key] = {f["field_index"]: f for f in c["per_field"]}
            drawn[key] = how
    replaced = {k: 0 for k in sets}
    for path in a.refly:
        seed, cases, how = _load(path, ap)
        for case, c in cases.items():
            if a.method is not None and case.rsplit(" / ", 1)[-1] != a.method:
                continue
            key = (seed, case)
            if key not in sets:
                ap.error(f"{path}: set {case!r} of seed {seed} is in no report")
            if how != drawn[key]:  # same seed, other draw (e.g. the dense fields): its indices are other fields
                ap.error(f"{path}: its fields were drawn as {how}, set {case!r} of seed {seed} as {drawn[key]}")
            for f in c["per_field"]:
                if f["field_index"] not in sets[key]:
                    ap.error(f"{path}: field {f['field_index']} is not in set {case!r} of seed {seed}")
                sets[key][f["field_index"]] = f
                replaced[key] += 1
    if not sets:
        ap.error(f"no sets{'' if a.method is None else f' of method {a.method!r}'} in the reports")
    rows, every = [], []
    for (seed, case), fields in sorted(sets.items()):
        recs = list(fields.values())
        every += recs
        rows.append((seed, case, recs, replaced[(seed, case)]))

    def line(recs):
        st = [r["status"] for r in recs]
        counts = {k: st.count(k) for k in sorted(set(st))}
        passable = [r for r in recs if r["passable"]]
        berthed_p = sum(r["status"] == "berthed" for r in passable)
        clear = np.array([r["obstacle_clearance_m"] for r in recs])
        return (f"{len(recs)} missions {counts}; berthed {berthed_p}/{len(passable)} passable "
                f"({100.0 * berthed_p / max(len(passable), 1):.1f} %), stopped {sum(s == 'stopped' for s in st)}; "
                f"{sum(r['stops'] > 0 for r in recs)} with a stop; clearance p1 {np.percentile(clear, 1):.1f} m, min {clear.min():.1f} m")

    for seed, case, recs, n_re in rows:
        print(f"seed {seed}  {case:34s} {line(recs)}{f'  ({n_re} flown again)' if n_re else ''}")
    print(f"all {len(rows)} sets: {line(every)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
