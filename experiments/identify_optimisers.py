"""Which optimiser for identification: Levenberg–Marquardt on the Gauss–Newton normal equations
(berthjax.identify's) against optax's Adam on the same multiple-shooting loss, at equal wall time.

One hidden ship (six parameters ±30 %), the three 30-minute trials of the identification study;
both start from the nominal ship and the log's segment states.  Adam works on scaled variables
(log-factors as they are, each segment state divided by its measurement σ) with the gradient of
the loss by reverse mode (``jax.value_and_grad``), learning rate 0.05 (the best of 0.005, 0.02 and
0.05 tried: after 60 s they reached losses of 4.5·10⁶, 1.4·10⁵ and 6.7·10⁴ against LM's 3.2·10⁴).  Reported: loss and worst parameter error against wall time, for both.

    python experiments/identify_optimisers.py --out experiments/out/identify_optimisers.json
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="experiments/out/identify_optimisers.json")
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    from berthjax.compilation_cache import enable_compilation_cache

    enable_compilation_cache()
    import jax
    import jax.numpy as jnp
    import optax

    from berthjax import identify as idf
    from berthjax import sea_trials as st
    from berthjax import ship_parameters as sp
    from berthjax import shooting
    from berthjax.simulate import Ship

    names = idf.DEFAULT_PARAMS
    rng = np.random.default_rng(args.seed)
    factors = rng.uniform(0.7, 1.3, len(names))
    nominal = Ship.default()
    ship, cs, cur = sp.apply(jnp.asarray(np.log(factors), jnp.float32), names, nominal)
    truth = st.TrialTruth(ship, tuple(float(c) for c in cs), tuple(float(c) for c in cur))
    logs = [st.record(tr, truth, nominal, duration=1800.0, seed=i) for i, tr in enumerate(("turning-circle", "zig-zag", "dp-box"))]
    worst = lambda th: float(np.max(np.abs(np.exp(np.asarray(th)) / factors - 1.0)))  # noqa: E731

    # Levenberg–Marquardt, with its history timed per accepted step
    lm_hist = []
    t0 = time.perf_counter()
    res = idf.identify(logs, names, nominal, progress=lambda it, c, lam: lm_hist.append((time.perf_counter() - t0, c)))
    lm_wall = time.perf_counter() - t0
    print(f"LM: {res.iterations} iterations, {lm_wall:.1f} s, cost {res.cost_history[-1]:.1f}, worst error {100 * worst(res.theta):.3f} %")

    pb = res.problem
    w = jnp.asarray(1.0 / np.asarray(idf.DEFAULT_SIGMA), jnp.float32)
    sig_x = jnp.asarray(idf.DEFAULT_SIGMA, jnp.float32)
    csig = jnp.asarray(idf.CONTINUITY_SIGMA, jnp.float32)

    def loss(z):
        th, Xs = z
        X0 = Xs * sig_x
        r, xend = shooting._outputs(th, X0, pb, names, nominal)
        d = (xend[:-1] - X0[1:]) / csig * pb.link[:-1, None]
        return jnp.sum((r * w) ** 2) + jnp.sum(d * d) + jnp.sum(th * th)

    vg = jax.jit(jax.value_and_grad(loss))
    opt = optax.adam(args.lr)
    z = (jnp.zeros(len(names), jnp.float32), jnp.asarray(pb.X0, jnp.float32) / sig_x)
    state = opt.init(z)

    @jax.jit
    def update(z, state, g):
        u, state = opt.update(g, state, z)
        return optax.apply_updates(z, u), state

    t0 = time.perf_counter()
    v, g = vg(z)
    jax.block_until_ready(g)
    adam_compile = time.perf_counter() - t0
    adam_hist = []
    t0 = time.perf_counter()
    budget = max(3.0 * lm_wall, 60.0)
    k = 0
    while time.perf_counter() - t0 < budget:
        z, state = update(z, state, g)
        v, g = vg(z)
        k += 1
        if k % 10 == 0:
            adam_hist.append((time.perf_counter() - t0, float(v), worst(z[0])))
    print(f"Adam: {k} steps in {budget:.0f} s (compile {adam_compile:.1f} s), loss {float(v):.1f}, worst error {100 * worst(z[0]):.2f} %")
    out = {"lm": {"wall_s": lm_wall, "iterations": res.iterations, "final_cost": res.cost_history[-1], "worst_error": worst(res.theta),
                  "history": lm_hist},
           "adam": {"lr": args.lr, "budget_s": budget, "steps": k, "final_cost": float(v), "worst_error": worst(z[0]),
                    "compile_s": adam_compile, "history": adam_hist},
           "true_factors": factors.tolist()}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    from berthjax.plotting import _plt

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.semilogy([h[0] for h in lm_hist], [h[1] for h in lm_hist], "o-", label=f"Levenberg–Marquardt ({res.iterations} steps)")
    ax.semilogy([h[0] for h in adam_hist], [h[1] for h in adam_hist], "-", label=f"Adam, lr {args.lr} ({k} steps)")
    ax.set(xlabel="wall time (s, after compiling)", ylabel="multiple-shooting loss", title="identification: LM vs Adam, same loss")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.splitext(args.out)[0] + ".png", dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
