"""Calibrating to the seed: the tunnel thruster's fall-off speed from one turning circle.

The seed's only calibration fact is a turning circle of about 1500 m radius at 4 m/s with the
largest yaw moment the allocation delivers (thesis §8.2.2).  berthjax explains it by the tunnel's
loss of side force with speed, η_t(u) = 1/(1 + (u/u_half)⁴).  This script starts from a ship
*without* that fall-off (u_half = 50 m/s: the tunnel keeps > 99.9 % at 4 m/s) and

1. records the seed's manoeuvre (4 m/s, 30 min, 1 Hz, default sensor noise) on the shipped ship
   (u_half = 2.0 m/s) and identifies u_half from that single log;
2. maps R(u_half) by simulation, to say how well the single number R ≈ 1500 m pins u_half down:
   the slope dR/du_half and the interval of u_half that R = 1500 m ± 5 % allows;
3. fits u_half together with Clarke's yaw derivative Nr and the cross-flow drag Cd2d from the same
   single turn, to show what one steady turn cannot separate (the identifiability report).

    python experiments/identify_seed.py --out experiments/out/identify_seed.json
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="experiments/out/identify_seed.json")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    from berthjax.compilation_cache import enable_compilation_cache

    enable_compilation_cache()
    import jax.numpy as jnp

    from berthjax import identify as idf
    from berthjax import sea_trials as st
    from berthjax.manoeuvres import fit_circle, turning_circle
    from berthjax.simulate import Ship

    seed_ship = Ship.default()
    no_falloff = Ship(seed_ship.vessel, seed_ship.thrusters.replace(tun_u_half=jnp.float32(50.0)))
    log = st.record("turning-circle", st.TrialTruth(seed_ship), seed_ship, duration=1800.0, seed=args.seed)
    R_log = fit_circle(log.eta[900:, 0], log.eta[900:, 1])[2]
    R_nofall = turning_circle(no_falloff)["turning_radius_m"]
    res = idf.identify([log], ("tunnel_half_speed",), no_falloff)
    u_est = res.estimate["tunnel_half_speed"]
    out = {"logged_radius_m": R_log, "radius_without_falloff_m": R_nofall, "true_u_half_m_s": 2.0,
           "fit": {"u_half_m_s": u_est, "relative_se": res.se_rel["tunnel_half_speed"], "ci95": list(res.ci95["tunnel_half_speed"]),
                   "iterations": res.iterations, "converged": res.converged, "wall_s": res.runtime_s}}
    print(f"logged turn: R = {R_log:.0f} m; the ship without fall-off turns on R = {R_nofall:.0f} m")
    print(f"identified u_half = {u_est:.4f} m/s (truth 2.0), ±{100 * res.se_rel['tunnel_half_speed']:.2f} % "
          f"(95 %: {res.ci95['tunnel_half_speed'][0]:.4f} … {res.ci95['tunnel_half_speed'][1]:.4f}), {res.iterations} iterations")
    # R(u_half): how well the single number R pins it down
    grid = np.array([1.4, 1.6, 1.8, 1.9, 2.0, 2.1, 2.2, 2.4, 2.6, 3.0])
    radii = []
    for uh in grid:
        sh = Ship(seed_ship.vessel, seed_ship.thrusters.replace(tun_u_half=jnp.float32(uh)))
        radii.append(turning_circle(sh)["turning_radius_m"])
    radii = np.array(radii)
    slope = float(np.gradient(radii, grid)[4])
    inv = lambda R: float(np.interp(R, radii[::-1], grid[::-1])) if np.all(np.diff(radii) < 0) else float(np.interp(R, radii, grid))  # noqa: E731
    lo, hi = sorted((inv(1500 * 1.05), inv(1500 * 0.95)))
    out["radius_map"] = {"u_half_m_s": grid.tolist(), "radius_m": radii.tolist(), "dR_du_half_m_per_m_s": slope,
                         "u_half_for_R_1500": inv(1500.0), "u_half_for_R_1500_pm5pct": [lo, hi]}
    print(f"R(u_half): dR/du_half = {slope:.0f} m per m/s at 2.0 m/s; R = 1500 m ↔ u_half = {inv(1500.0):.3f} m/s; "
          f"R = 1500 m ± 5 % ↔ u_half ∈ [{lo:.3f}, {hi:.3f}] m/s")
    # one steady turn cannot separate the fall-off from the hull's yaw damping
    res3 = idf.identify([log], ("tunnel_half_speed", "Nr", "Cd2d"), no_falloff)
    out["joint_fit"] = {n: {"estimate": res3.estimate[n], "nominal": res3.nominal[n], "relative_se": res3.se_rel[n],
                            "identified": res3.identified[n], "advice": res3.advice.get(n)} for n in res3.names}
    out["joint_fit"]["correlation"] = np.round(res3.correlation, 4).tolist()
    out["joint_fit"]["condition_number"] = res3.condition_number
    print("joint fit of u_half, Nr, Cd2d from the one turn:")
    for n in res3.names:
        print(f"  {n:18s} {res3.estimate[n]:.5g} (nominal {res3.nominal[n]:.5g}) ±{100 * res3.se_rel[n]:.1f} %"
              + ("" if res3.identified[n] else f"  NOT identified: {res3.advice[n]}"))
    print(f"  correlation condition number {res3.condition_number:.3g}")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    from berthjax.plotting import _plt

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(grid, radii, "o-", label="R(u_half), simulated (4 m/s, max yaw moment)")
    ax.axhspan(1425, 1575, color="0.9", label="seed: R ≈ 1500 m ± 5 %")
    ax.axvline(u_est, color="C3", label=f"identified from the log: {u_est:.3f} m/s")
    ax.set(xlabel="tunnel half-effectiveness speed u_half (m/s)", ylabel="turning radius (m)",
           title="one number, one parameter: the tunnel fall-off")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.splitext(args.out)[0] + ".png", dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
