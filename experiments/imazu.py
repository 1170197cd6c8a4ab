"""The 22 Imazu encounter situations: table of CPA, deviation and COLREGS compliance per case,
for the SB-MPC (berthjax's traffic method) and, side by side, the VPM with projected obstacle
areas; one figure per case and a contact sheet.

    python experiments/imazu.py [--method sbmpc|vpm|both] [--figures]

Writes experiments/out/imazu.json, experiments/out/imazu_table.md, docs/imazu_sbmpc.png (the
contact sheet) and, with --figures, experiments/out/imazu-NN.png.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from berthjax.encounter import encounter, encounter_batch
from berthjax.imazu import IMAZU, imazu_case
from berthjax.scenarios import IMAZU_DURATION_S
from berthjax.simulate import Ship

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "out")
DOCS = os.path.join(HERE, "..", "docs")


def table(rows: dict[str, list[dict]], L: float) -> str:
    methods = list(rows)
    head = "| case | targets (course°) | " + " | ".join(f"{m}: status, CPA m, max dev m, compliant" for m in methods) + " |"
    lines = [head, "|" + "---|" * (2 + len(methods))]
    for i, case in enumerate(sorted(IMAZU)):
        ts = ", ".join(f"{c:03.0f}" + ("s" if slow else "") for c, slow in IMAZU[case])
        cells = []
        for m in methods:
            r = rows[m][i]
            cpa = r["min_cpa_m"]
            ok = "yes" if r["compliant"] else "**no**"
            flag = "" if cpa is not None and cpa >= L else " **<L**"
            cells.append(f"{r['status']}, {cpa:.0f}{flag}, {r['cross_track_max_m']:.0f}, {ok}")
        lines.append(f"| {case:02d} | {ts} | " + " | ".join(cells) + " |")
    for m in methods:
        rs = rows[m]
        n_col = sum(r["status"] != "passed" for r in rs)
        n_L = sum((r["min_cpa_m"] or 0) >= L for r in rs)
        n_ok = sum(r["compliant"] for r in rs)
        lines.append(f"\n{m}: {22 - n_col}/22 without collision, {n_L}/22 with CPA ≥ L = {L:.0f} m, {n_ok}/22 compliant; "
                     f"min CPA {min(r['min_cpa_m'] for r in rs):.0f} m")
    return "\n".join(lines)


def contact_sheet(method: str, path: str, L: float, B: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from berthjax.plotting import hull_outline

    fig, axes = plt.subplots(4, 6, figsize=(20, 14))
    for ax, case in zip(axes.ravel(), sorted(IMAZU)):
        r = encounter(imazu_case(case), duration=IMAZU_DURATION_S, method=method)
        tr = r["trajectory"]
        eta, tg = tr["eta"], tr["targets"]
        ax.plot(eta[:, 1], eta[:, 0], "k", lw=1.2)
        for j in range(tg.shape[1]):
            ax.plot(tg[:, j, 1], tg[:, j, 0], f"C{j + 1}--", lw=0.9)
            k = int(np.argmin(tr["clearance"][:, j]))
            ax.plot([eta[k, 1], tg[k, j, 1]], [eta[k, 0], tg[k, j, 0]], f"C{j + 1}-", lw=2)
            Lt, Bt = tr["target_size"][j]
            o = hull_outline(tg[k, j, 0], tg[k, j, 1], tr["target_course"][j], Lt, Bt)
            ax.fill(o[:, 0], o[:, 1], color=f"C{j + 1}")
            o = hull_outline(eta[k, 0], eta[k, 1], eta[k, 2], L, B)
            ax.fill(o[:, 0], o[:, 1], color="k")
        ax.set_xlim(-4000, 4000)
        ax.set_ylim(-500, 9500)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        col = "k" if r["compliant"] and r["min_cpa_m"] >= L else "r"
        ax.set_title(f"Imazu {case:02d}: CPA {r['min_cpa_m']:.0f} m, {'compliant' if r['compliant'] else 'NOT compliant'}",
                     fontsize=8, color=col)
    for ax in axes.ravel()[22:]:
        ax.axis("off")
    fig.suptitle(f"The 22 Imazu situations, {method}, with thrust allocation (own ship black, from the origin north; "
                 "hulls drawn at each target's CPA)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", choices=("sbmpc", "vpm", "both"), default="both")
    ap.add_argument("--figures", action="store_true", help="also one encounter figure per case (experiments/out/imazu-NN.png)")
    args = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    ship = Ship.default()
    L, B = float(ship.vessel.L), float(ship.vessel.B)
    methods = ["sbmpc", "vpm"] if args.method == "both" else [args.method]
    cases = [imazu_case(k) for k in sorted(IMAZU)]
    rows, walls = {}, {}
    for m in methods:
        t0 = time.perf_counter()
        rows[m] = encounter_batch(cases, duration=IMAZU_DURATION_S, method=m)
        walls[m] = time.perf_counter() - t0
        print(f"{m}: 22 cases in one vmapped batch, {walls[m]:.1f} s", flush=True)
    md = table(rows, L)
    print(md)
    with open(os.path.join(OUT, "imazu_table.md"), "w") as f:
        f.write(md + "\n")
    with open(os.path.join(OUT, "imazu.json"), "w") as f:
        json.dump({"machine": platform.platform(), "wall_s": walls, "duration_s": IMAZU_DURATION_S,
                   "results": {m: [dict(r, case=k) for k, r in zip(sorted(IMAZU), rows[m])] for m in methods}}, f, indent=1)
    contact_sheet(methods[0], os.path.join(DOCS, f"imazu_{methods[0]}.png"), L, B)
    if args.figures:
        from berthjax.plotting import plot_encounter

        for case in sorted(IMAZU):
            r = encounter(imazu_case(case), duration=IMAZU_DURATION_S, method=methods[0])
            plot_encounter(r, os.path.join(OUT, f"imazu-{case:02d}.png"), L, B, title=f"Imazu {case:02d}, {methods[0]}")


if __name__ == "__main__":
    main()
