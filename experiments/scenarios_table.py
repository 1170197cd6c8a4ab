"""Run every built-in scenario with thrust allocation and with ideal actuators; write a
markdown table of the result.json metrics beside the thesis's reported outcome, one figure per
run, and the thesis's chapter-8 controller figures laid out as in the thesis — (a) without TA,
(b) with TA side by side — as ``fig-8.NN.png`` (Figs. 8.9–8.15 and the DP steps of 8.16–8.19).

    python experiments/scenarios_table.py [--outdir experiments/out/scenarios] [--layout-only]
"""

from __future__ import annotations

import argparse
import json
import os

from berthjax import plotting
from berthjax.results import json_clean as _json_clean
from berthjax.scenarios import SCENARIOS, run_scenario
from berthjax.simulate import Ship

COLUMNS = ["status", "collided", "min_clearance_m", "cross_track_rms_m", "cross_track_max_m", "cross_track_steady_m", "max_heading_deviation_deg",
           "berth_position_error_m", "berth_heading_error_deg", "time_to_berth_s", "turning_radius_m"]


# what the thesis reports for each scenario (chapter 8), (without TA, with TA)
THESIS = {
    "turning-circle": ("—", "R ≈ 1500 m at 4 m/s with the TA's maximum yaw moment (§8.2.2)"),
    "pf-straight": ("smooth, non-oscillatory (Fig. 8.9a)", "slower to react: azimuth rotation and thrust lag (Fig. 8.9b)"),
    "pf-circle": ("small steady-state error (Fig. 8.10a)", "small steady-state error, slower (Fig. 8.10b)"),
    "pf-planned": ("path almost perfectly followed (Fig. 8.11a)", "cannot follow a sharp bend at cruise speed; deviation after bends (Fig. 8.11b)"),
    "vpm-single": ("avoided, deviation ~500 m (Fig. 8.12a)", "avoided, deviation ~800 m (Fig. 8.12b)"),
    "vpm-cluster": ("collision: tries to pass between (Fig. 8.13a)", "collision (Fig. 8.13b)"),
    "vpm-narrow": ("passes between the rows (Fig. 8.14a)", "passes, oscillatory (Fig. 8.14b)"),
    "vpm-planned": ("follows the path, avoids the obstacles (Fig. 8.15a)", "avoids them (Fig. 8.15b)"),
    "dp-step-100m-10deg": ("satisfactory step response (Fig. 8.16)", "satisfactory, heading disturbed (Figs. 8.17, 8.18)"),
    "dp-step-100m-0deg": ("—", "heading significantly disturbed by the sway step (Fig. 8.19)"),
}

# thesis figure → scenario laid out (a) without TA, (b) with TA
FIGURES = {"8.9": "pf-straight", "8.10": "pf-circle", "8.11": "pf-planned", "8.12": "vpm-single", "8.13": "vpm-cluster",
           "8.14": "vpm-narrow", "8.15": "vpm-planned", "8.16-8.18": "dp-step-100m-10deg", "8.19": "dp-step-100m-0deg"}


def layout(outdir: str) -> list[str]:
    """Compose each thesis figure from the per-run PNGs: (a) without TA | (b) with TA."""
    plt = plotting._plt()
    import matplotlib.image as mpimg

    written = []
    for fig_no, name in FIGURES.items():
        paths = [os.path.join(outdir, f"{name}-{m}.png") for m in ("ideal", "TA")]
        if not all(os.path.exists(p) for p in paths):
            continue
        fig, axes = plt.subplots(1, 2, figsize=(16, 6.5))
        for ax, p, label in zip(axes, paths, ("(a) without TA", "(b) with TA")):
            ax.imshow(mpimg.imread(p))
            ax.set_axis_off()
            ax.set_title(label)
        fig.suptitle(f"Fig. {fig_no} (thesis) — {name}: {SCENARIOS[name][0]}", fontsize=10)
        fig.tight_layout()
        out = os.path.join(outdir, f"fig-{fig_no}.png")
        fig.savefig(out, dpi=100)
        plt.close(fig)
        written.append(out)
    return written


def fmt(v):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--outdir", default="experiments/out/scenarios")
    ap.add_argument("--layout-only", action="store_true", help="only compose the thesis figures from existing runs")
    args = ap.parse_args()
    os.makedirs(args.outdir, exist_ok=True)
    if args.layout_only:
        print("\n".join(layout(args.outdir)))
        return
    ship = Ship.default()
    L, B = float(ship.vessel.L), float(ship.vessel.B)
    lines = ["| scenario | actuators | " + " | ".join(COLUMNS) + " | thesis reports |", "|---|---|" + "---|" * (len(COLUMNS) + 1)]
    allres = {}
    for name in (n for n in SCENARIOS if not n.startswith(("encounter-", "imazu-"))):  # chapter 8 only; traffic is not the thesis's
        for ideal in (False, True):
            res = run_scenario(name, ideal)
            mode = "ideal" if ideal else "TA"
            metrics = _json_clean({k: v for k, v in res.items() if k != "trajectory"})
            allres[f"{name} {mode}"] = metrics
            reported = THESIS.get(name, ("—", "—"))[0 if ideal else 1]
            lines.append(f"| {name} | {mode} | " + " | ".join(fmt(metrics.get(c)) for c in COLUMNS) + f" | {reported} |")
            print(lines[-1], flush=True)
            png = os.path.join(args.outdir, f"{name}-{mode}.png")
            if name == "turning-circle":
                plotting.plot_turning_circle(res, png, L, B)
            elif name.startswith(("pf-", "vpm-")):
                plotting.plot_path_following(res, png, L, B, title=f"{name}, {mode}")
            else:
                plotting.plot_dp(res, png, L, B, title=f"{name}, {mode}")
    with open(os.path.join(args.outdir, "scenarios.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(args.outdir, "scenarios.json"), "w") as f:
        json.dump(allres, f, indent=2)
    print(f"wrote {args.outdir}/scenarios.md")
    print("\n".join(layout(args.outdir)))


if __name__ == "__main__":
    main()
