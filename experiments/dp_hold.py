"""DP holding where a ship was handed over while still moving (the mission's stop hold), or
taking it to a pose ahead (the approach's hand-over to DP, driven to the initial berthing point),
with and without :func:`berthjax.dp.hold_force_limit`, from random hand-over states in 0.3 m/s
current and 10 m/s wind: how many settle.

    python experiments/dp_hold.py [--n 512] [--seed 2] [--max-speed 1.0] [--approach M] [--no-limit]

Each state: at the origin, any heading, surge speed uniform in ±max-speed, sway in ±0.4 m/s, the
azimuth angles uniform in ±180°, their thrusts in [−1.2, 2] MN and the tunnel's in ±1 MN; the
reference model starts at the ship's pose and velocity (the mission's bumpless hand-over) and is
driven to the hand-over pose — or, with ``--approach M``, to a pose M m off at a bearing within
±45° of the heading, its heading within ±60° of the ship's (the approach hands over at
``MissionParams.handover_distance`` of path left, the berth's heading not yet the ship's).
"Unsettled": more than 5 m off the target, or faster than 0.2 m/s in surge, in the last 500 s of
2000 s.  The ship, gains and weather are the mission's (redistributing
allocation, :meth:`DPGains.tuned_with_ta`, :meth:`RefModelParams.tuned`, wind feed-forward).
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from berthjax.control import run
from berthjax.dp import DPGains, DPTrackingParams, DPTrackingState, approach_force_limit, dp_tracking, hold_force_limit
from berthjax.environment import Environment
from berthjax.reference_model import RefModelParams, RefModelState, ref_model_matrices
from berthjax.simulate import PlantState, Ship
from berthjax.thrusters import ThrusterState


def handover_states(n: int, seed: int, max_speed: float = 1.0, approach_m: float = 0.0):
    """``n`` random hand-over states (see the module docstring): η (n, 3), ν (n, 3), α (n, 2), thrusts
    (n, 3), and the DP's target pose (n, 3): the hand-over pose (a hold), or with ``approach_m`` > 0
    one that far ahead (the draws of a hold's states are the same either way)."""
    rng = np.random.default_rng(seed)
    psi = rng.uniform(-np.pi, np.pi, n)
    u = rng.uniform(-max_speed, max_speed, n)
    v = rng.uniform(-0.4, 0.4, n)
    alpha = rng.uniform(-np.pi, np.pi, (n, 2))
    thrust = np.concatenate([rng.uniform(-1.2e6, 2e6, (n, 2)), rng.uniform(-1e6, 1e6, (n, 1))], 1)
    eta = np.stack([np.zeros(n), np.zeros(n), psi], 1)
    nu = np.stack([u, v, np.zeros(n)], 1)
    target = eta.copy()
    if approach_m > 0:
        bearing = psi + rng.uniform(-np.pi / 4, np.pi / 4, n)
        target = np.stack([approach_m * np.cos(bearing), approach_m * np.sin(bearing), psi + rng.uniform(-np.pi / 3, np.pi / 3, n)], 1)
    return eta, nu, alpha, thrust, target


def hold_outcomes(states, limit: bool = True, approach: bool = False):
    """Fly the DP from each of ``states`` (:func:`handover_states`) to its target for 2000 s.  Returns
    numpy arrays: the largest distance from the target (m), the largest in the last 500 s (m), the
    largest |u| in the last 500 s (m/s), and whether it is unsettled there (> 5 m or > 0.2 m/s)."""
    ship = Ship.default().replace(allocation="redistribute")
    env = Environment.from_degrees(0.3, 45.0, 10.0, 200.0)
    gains, refp = DPGains.tuned_with_ta(), RefModelParams.tuned()
    tau_max = (approach_force_limit if approach else hold_force_limit)(ship.thrusters) if limit else None

    def one(eta, nu, al, thr, target):
        ctl = dp_tracking(target, 0.1, vessel=ship.vessel, env=env, wind_ff=1.0, tau_max=tau_max)
        c, s = jnp.cos(eta[2]), jnp.sin(eta[2])
        v_ned = jnp.stack([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])  # bumpless, as the mission's
        s0 = DPTrackingState(RefModelState(eta, v_ned, jnp.zeros(3)), jnp.zeros(3), ref_model_matrices(refp, 0.1))
        xs = run(ship, ctl, DPTrackingParams(gains, refp), PlantState(eta, nu, ThrusterState(al, thr)), 20000, env, 0.1,
                 state0=s0).trajectory[1]
        off = jnp.hypot(xs.eta[:, 0] - target[0], xs.eta[:, 1] - target[1])
        return off.max(), off[-5000:].max(), jnp.abs(xs.nu[-5000:, 0]).max()

    f32 = lambda x: jnp.asarray(x, jnp.float32)
    mx, late, u_late = (np.asarray(x) for x in jax.device_get(jax.jit(jax.vmap(one))(*(f32(x) for x in states))))
    return mx, late, u_late, (late > 5.0) | (u_late > 0.2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=512)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--max-speed", type=float, default=1.0, help="largest |u| at the hand-over (m/s)")
    ap.add_argument("--approach", type=float, default=0.0, metavar="M",
                    help="the DP's target M m ahead (an approach's hand-over; default 0: a hold where it was handed over)")
    ap.add_argument("--no-limit", action="store_true", help="without the force limit (the hold's, or with --approach the approach's)")
    a = ap.parse_args(argv)
    if a.n < 1 or not np.isfinite(a.max_speed) or a.max_speed < 0 or not np.isfinite(a.approach) or a.approach < 0:
        ap.error("--n must be ≥ 1, --max-speed a finite speed ≥ 0 and --approach a finite distance ≥ 0")
    t0 = time.perf_counter()
    mx, _, _, bad = hold_outcomes(handover_states(a.n, a.seed, a.max_speed, a.approach), limit=not a.no_limit, approach=a.approach > 0)
    kind = f"approach hand-overs {a.approach:g} m short" if a.approach > 0 else "hand-overs"
    print(f"{'without' if a.no_limit else 'with'} the {'approach' if a.approach > 0 else 'hold'} force limit, {a.n} {kind} (seed {a.seed}, |u| ≤ {a.max_speed} m/s): "
          f"{int(bad.sum())} unsettled; largest excursion {mx.max():.1f} m (median {np.median(mx):.1f} m); "
          f"{time.perf_counter() - t0:.0f} s")
    if bad.any():
        print("unsettled:", ", ".join(map(str, np.nonzero(bad)[0])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
