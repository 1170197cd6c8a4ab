"""The thesis's planner study (Figs. 8.2–8.8) on the ``rijeka`` map, as figures and a table.

Configurations: plain 8-connected A*; connecting distance 4 and 8; k = 8 with
eq. 4.1 and with eq. 4.2; k = 8 with the turn penalty; all together (k = 8,
eq. 4.2, turn penalty); and all together with the exact heading-aware search.
Runtimes are medians over repeats after a warm-up, beside the thesis's MATLAB
runtimes.

    python experiments/planner_study.py [--repeats 3] [--outdir experiments/out]
"""

from __future__ import annotations

import argparse
import os
import statistics

from berthjax.maps import load_map
from berthjax.planner import PlannerOptions, plan

CONFIGS = [
    ("plain (Fig. 8.2)", dict(connect=1, proximity="none", turn_penalty=0.0), 5.5),
    ("k = 4 (Fig. 8.3)", dict(connect=4, proximity="none", turn_penalty=0.0), 5.7),
    ("k = 8 (Fig. 8.4)", dict(connect=8, proximity="none", turn_penalty=0.0), 7.2),
    ("k = 8, eq. 4.1 (Fig. 8.5)", dict(connect=8, proximity="inverse", turn_penalty=0.0), 8.4),
    ("k = 8, eq. 4.2 (Fig. 8.6)", dict(connect=8, proximity="exp", turn_penalty=0.0), 8.4),
    ("k = 8, turn penalty (Fig. 8.7)", dict(connect=8, proximity="none"), 37.2),
    ("all: k = 8, eq. 4.2, turn (Fig. 8.8)", dict(connect=8, proximity="exp"), 42.8),
    ("all, heading-aware (exact)", dict(connect=8, proximity="exp", heading_aware=True), None),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--outdir", default="experiments/out")
    args = ap.parse_args()
    os.makedirs(args.outdir, exist_ok=True)
    m = load_map("rijeka")
    rows = []
    results = []
    for name, kw, thesis_s in CONFIGS:
        opts = PlannerOptions.for_map(m, **kw)
        res = plan(m, options=opts)  # warm-up
        reps = 1 if kw.get("heading_aware") else args.repeats
        times = [plan(m, options=opts).runtime_s for _ in range(reps)]
        rt = statistics.median(times)
        results.append((name, res))
        rows.append(f"| {name} | {rt:.3f} | {thesis_s if thesis_s is not None else '—'} | {res.length_m:.0f} | "
                     f"{res.min_clearance_m:.1f} | {res.min_turn_radius_m:.0f} | {res.cost:.1f} | {res.nodes_expanded} |")
        print(rows[-1], flush=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from berthjax.plotting import draw_map

    fig, axes = plt.subplots(4, 2, figsize=(13, 12))
    for ax, (name, res) in zip(axes.ravel(), results):
        draw_map(ax, m, res.options.safety_margin)
        n = int(res.mask.sum())
        ax.plot(res.grid_path[:, 1], res.grid_path[:, 0], color="C1", lw=0.8)
        ax.plot(res.path[:n, 1], res.path[:n, 0], color="C0", lw=1.5)
        ax.plot(res.start.east, res.start.north, "o", color="green")
        ax.plot(res.goal[1], res.goal[0], "o", color="red")
        ax.set_title(f"{name}: {res.length_m:.0f} m, clearance {res.min_clearance_m:.0f} m", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    png = os.path.join(args.outdir, "planner_study.png")
    fig.savefig(png, dpi=100)
    header = ["| configuration | search [s] | thesis [s] | length [m] | min clearance [m] | min radius [m] | cost | nodes |",
              "|---|---|---|---|---|---|---|---|"]
    md = os.path.join(args.outdir, "planner_study.md")
    with open(md, "w") as f:
        f.write("\n".join(header + rows) + "\n\nCost map (dilation + distance transform + weights): see bench_planner.json; thesis 13.6 s.\n")
    print(f"wrote {png}, {md}")


if __name__ == "__main__":
    main()
