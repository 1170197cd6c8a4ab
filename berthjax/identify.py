"""System identification: fit the ship to logged manoeuvres by gradient through the simulator.

Model.  The logged thruster set-points (or their feedback) drive the plant of
:mod:`berthjax.simulate` — actuator lag and slew (:func:`berthjax.thrusters.actuate`), produced
force (:func:`~berthjax.thrusters.thrust_force`), wind (Blendermann) and the hull's RK4
(:func:`~berthjax.simulate.hull_rk4`) at dt = 0.1 s, inputs held between samples — for the ship
:func:`berthjax.ship_parameters.apply` makes of the parameters θ being fitted.

Multiple shooting (Bock & Plitt 1984).  Every gap-free piece of every log is cut into segments
(120 s by default); each segment starts from its own state X_k = (η, ν) — free variables,
initialised from the log — and the loss is

    Σ_k Σ_j ‖W (ŷ(t_j; θ, X_k) − y_j)‖²  +  Σ_k ‖W_c (x_end,k(θ, X_k) − X_{k+1})‖²  +  ‖θ / σ_prior‖²,

measurement residuals (position, heading wrapped, and ν where logged, each channel weighted by
1/σ), continuity defects at the segment joints with tight weights W_c (a penalty that makes the
joined trajectory continuous to ~1 cm), and a weak prior (σ_prior = 1 on each log-factor, 1 m/s
on the current) that keeps the normal equations regular when a parameter is not excited.  The
actuator state is not a shooting variable: the actuators are a stable input-driven system, run
once over each piece (single shooting) and fed to the segments.

Solver.  Levenberg–Marquardt (Marquardt's diagonal scaling) in float64 on the Gauss–Newton normal
equations.  The Jacobian comes from forward mode: ``jax.jvp`` in p + 6 tangent directions (θ,
and each state component of *all* segments at once — segment k's outputs depend on X_k only, so
one direction serves every segment), assembled into the block-arrow matrix JᵀJ.

Uncertainty.  At the optimum each channel's noise σ̂ is re-estimated from its residuals; the
covariance of θ is the θ-block of (JᵀWJ)⁻¹ (Gauss–Newton approximation of the inverse Fisher
information; the segments' states are nuisance parameters it accounts for).  θ is a log-factor,
so its standard error is a relative one and the 95 % interval is value · exp(±1.96 σ_θ).
A parameter whose relative standard error exceeds 10 %, or that the smallest eigenvector of the
correlation matrix loads on with a condition number over 10⁶, is flagged as not identified, with
the sea trial that excites it (:data:`berthjax.ship_parameters.PARAMETERS`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .ship_parameters import DEFAULT_PARAMS, PARAMETERS, apply, check_names, fitted_spec, values
from .ship_spec import ShipSpec
from .shiplog import ManoeuvreLog
from .shooting import CHANNELS, DEFAULT_SIGMA, IdentifyOptions, Problem, _eval, _jit_traj, _linearise, build_problem
from .simulate import Ship

__all__ = ["IdentifyOptions", "IdentifyResult", "identify", "Problem", "build_problem", "predict", "DEFAULT_PARAMS", "DEFAULT_SIGMA",
           "CHANNELS"]

CONTINUITY_SIGMA = np.array([0.01, 0.01, 1e-4, 1e-3, 1e-3, 1e-5])  # m, m, rad, m/s, m/s, rad/s
SE_LIMIT = 0.10  # a relative standard error above this: not identified
COND_LIMIT = 1e6
MAX_STEP = 0.5  # largest change of a log-factor (or of the current, m/s) in one LM step


def _prior_sigma(names):
    return np.array([1.0 if PARAMETERS[n].log_scaled else 1.0 for n in names])


def _cost(res, xend, theta, X0, pb: Problem, w, names):
    link = np.asarray(pb.link, float)
    d = (np.asarray(xend, float)[:-1] - np.asarray(X0, float)[1:]) / CONTINUITY_SIGMA * link[:-1, None]
    r = np.asarray(res, float) * w
    return float(np.sum(r * r) + np.sum(d * d) + np.sum((np.asarray(theta, float) / _prior_sigma(names)) ** 2))


def _normal_equations(res, xend, dres, dxend, theta, X0, pb: Problem, w, names):
    """H = JᵀJ and g = Jᵀr over z = [θ, X_1 … X_K] (float64), from the forward-mode Jacobian."""
    p = len(names)
    K = X0.shape[0]
    n = p + 6 * K
    res, dres = np.asarray(res, float) * w, np.asarray(dres, float) * w
    dxend, xend, X0 = np.asarray(dxend, float), np.asarray(xend, float), np.asarray(X0, float)
    Kr = res.reshape(K, -1)
    J = dres.reshape(p + 6, K, -1).transpose(1, 2, 0)  # (K, R, p+6)
    Jt, Jx = J[..., :p], J[..., p:]
    H = np.zeros((n, n))
    g = np.zeros(n)
    H[:p, :p] = np.einsum("kri,krj->ij", Jt, Jt)
    g[:p] = np.einsum("kri,kr->i", Jt, Kr)
    Htx = np.einsum("kri,krj->kij", Jt, Jx)
    Hxx = np.einsum("kri,krj->kij", Jx, Jx)
    gx = np.einsum("kri,kr->ki", Jx, Kr)
    for k in range(K):
        sl = slice(p + 6 * k, p + 6 * k + 6)
        H[:p, sl] = Htx[k]
        H[sl, :p] = Htx[k].T
        H[sl, sl] = Hxx[k]
        g[sl] = gx[k]
    link = np.asarray(pb.link, float)
    E = dxend.transpose(1, 2, 0)  # (K, 6 outputs, p+6 tangents)
    Wc = 1.0 / CONTINUITY_SIGMA
    for k in range(K - 1):
        if link[k] == 0:
            continue
        a, b = slice(p + 6 * k, p + 6 * k + 6), slice(p + 6 * (k + 1), p + 6 * (k + 2))
        idx = np.r_[np.arange(p), np.arange(a.start, a.stop), np.arange(b.start, b.stop)]
        Jl = np.concatenate([E[k] * Wc[:, None], -np.diag(Wc)], axis=1)  # (6, p+12)
        dl = (xend[k] - X0[k + 1]) * Wc
        H[np.ix_(idx, idx)] += Jl.T @ Jl
        g[idx] += Jl.T @ dl
    ps = _prior_sigma(names)
    H[np.arange(p), np.arange(p)] += 1.0 / ps**2
    g[:p] += np.asarray(theta, float) / ps**2
    return H, g


def _levenberg_marquardt(pb: Problem, names, ship: Ship, theta, X0, w, opts: IdentifyOptions, progress=None):
    """Minimise the multiple-shooting loss over z = [θ, X] (Marquardt-scaled LM, float64 steps).
    Returns (θ, X, linearisation at the optimum, cost history, converged, iterations, compile s, fit s)."""
    p = len(names)
    t_start = time.perf_counter()
    lin = _linearise(jnp.asarray(theta, jnp.float32), jnp.asarray(X0, jnp.float32), pb, names, ship)
    jax.block_until_ready(lin)
    compile_s = time.perf_counter() - t_start
    t_fit = time.perf_counter()
    cost = _cost(lin[0], lin[1], theta, X0, pb, w, names)
    history = [cost]
    lam, converged, it = 1e-3, False, 0
    for it in range(1, opts.max_iter + 1):
        H, g = _normal_equations(*lin, theta, X0, pb, w, names)
        D = np.maximum(np.diag(H), 1e-12 * np.diag(H).max())
        accepted = False
        for _ in range(12):
            try:
                delta = -np.linalg.solve(H + lam * np.diag(D), g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            if p and np.max(np.abs(delta[:p])) > MAX_STEP:  # a trust region on θ: at most ×e^0.5 per step
                delta = delta * (MAX_STEP / np.max(np.abs(delta[:p])))
            th_new = theta + delta[:p]
            X_new = X0 + delta[p:].reshape(X0.shape)
            res, xend = _eval(jnp.asarray(th_new, jnp.float32), jnp.asarray(X_new, jnp.float32), pb, names, ship)
            c_new = _cost(res, xend, th_new, X_new, pb, w, names) if np.all(np.isfinite(np.asarray(res))) else math.inf
            if c_new < cost:
                accepted = True
                break
            lam *= 4.0
        if not accepted:
            converged = True  # no step lowers the cost: a (local) minimum at float32 resolution
            break
        rel = (cost - c_new) / max(cost, 1e-30)
        theta, X0, cost = th_new, X_new, c_new
        history.append(cost)
        lam = max(lam / 3.0, 1e-9)
        lin = _linearise(jnp.asarray(theta, jnp.float32), jnp.asarray(X0, jnp.float32), pb, names, ship)
        if progress is not None:
            progress(it, cost, lam)
        if rel < opts.tol and (p == 0 or np.max(np.abs(delta[:p])) < 1e-4):
            converged = True
            break
    return theta, X0, lin, history, converged, it, compile_s, time.perf_counter() - t_fit


@dataclass
class IdentifyResult:
    """What :func:`identify` found.  ``estimate``/``nominal`` SI values per parameter;
    ``se_rel`` relative standard errors (absolute, m/s, for the current); ``ci95`` intervals;
    ``correlation`` (p, p); ``identified`` per parameter with ``advice`` where not; ``sigma``
    the channels' re-estimated noise and ``rms`` their residual RMS (SI, headings in rad);
    ``spec`` the fitted ``[ship]`` table (:class:`ShipSpec`); ``theta`` the log-factors."""

    names: tuple
    theta: np.ndarray
    estimate: dict
    nominal: dict
    se_rel: dict
    ci95: dict
    correlation: np.ndarray
    identified: dict
    advice: dict
    sigma: dict
    rms: dict
    spec: ShipSpec
    ship: Ship
    iterations: int
    cost_history: list
    converged: bool
    runtime_s: float
    compile_s: float
    n_measurements: int
    n_segments: int
    condition_number: float
    X0: np.ndarray = field(repr=False, default=None)
    problem: Problem = field(repr=False, default=None)
    nominal_ship: Ship = field(repr=False, default=None)

    def segment_trajectories(self):
        """The fitted multiple-shooting trajectories: (t (K, S+1), x (K, S+1, 6), log index (K,))."""
        pb = self.problem
        traj = np.asarray(_jit_traj(jnp.asarray(self.theta, jnp.float32), jnp.asarray(self.X0, jnp.float32), pb, self.names,
                                    self.nominal_ship), float)
        t = np.asarray(pb.seg_t0, float)[:, None] + pb.dt * np.arange(traj.shape[1])[None, :]
        return t, traj, np.asarray(pb.seg_log)

    def to_json(self) -> dict:
        return {
            "parameters": {n: {"estimate": self.estimate[n], "nominal": self.nominal[n], "unit": PARAMETERS[n].unit,
                               "relative_standard_error" if PARAMETERS[n].log_scaled else "standard_error": self.se_rel[n],
                               "ci95": list(self.ci95[n]), "identified": self.identified[n], "advice": self.advice.get(n)}
                           for n in self.names},
            "correlation": {"names": list(self.names), "matrix": np.round(self.correlation, 4).tolist()},
            "condition_number": self.condition_number,
            "noise_sigma": self.sigma, "residual_rms": self.rms,
            "iterations": self.iterations, "converged": self.converged, "cost_history": self.cost_history,
            "runtime_s": self.runtime_s, "compile_s": self.compile_s,
            "n_measurements": self.n_measurements, "n_segments": self.n_segments,
        }


def _channel_weights(sigma):
    return (1.0 / np.asarray(sigma, float))[None, None, :]


def identify(logs, params=DEFAULT_PARAMS, ship: Ship | None = None, base_spec: ShipSpec | None = None,
             opts: IdentifyOptions = IdentifyOptions(), theta0=None, progress=None) -> IdentifyResult:
    """Fit ``params`` (names of :data:`berthjax.ship_parameters.PARAMETERS`) of the nominal
    ``ship`` (default :meth:`Ship.default`; ``base_spec`` its ``[ship]`` table, for the fitted
    table) to one or more :class:`~berthjax.shiplog.ManoeuvreLog` by Levenberg–Marquardt on the
    multiple-shooting loss (module docstring).  ``progress(iteration, cost, lam)`` is called
    after each accepted step.  Returns an :class:`IdentifyResult`."""
    from .ship_parameters import DEFAULT_SPEC

    names = check_names(params)
    logs = [logs] if isinstance(logs, ManoeuvreLog) else list(logs)
    if not logs:
        raise ValueError("identify: no logs given")
    ship = Ship.default() if ship is None else ship
    base_spec = DEFAULT_SPEC if base_spec is None else base_spec
    pb = build_problem(logs, opts)
    if pb.feedback:
        dead = [n for n in names if n in ("azimuth_lag", "tunnel_lag", "azimuth_slew")]
        if dead:
            raise ValueError(f"identify: {dead[0]!r} cannot be fitted from thruster feedback (it needs the set-points)")
    p = len(names)
    theta = np.zeros(p) if theta0 is None else np.asarray(theta0, float)
    w = _channel_weights(opts.sigma)
    theta, X0, lin, history, converged, it, compile_s, fit_s = _levenberg_marquardt(pb, names, ship, theta,
                                                                                     np.asarray(pb.X0, float), w, opts, progress)
    # noise re-estimated per channel, then the covariance at the optimum
    res = np.asarray(lin[0], float)
    mask = np.asarray(pb.meas_mask, float)
    n_meas = int(mask.sum())
    n_par = p + X0.size
    dof = max(n_meas - n_par, 1) / max(n_meas, 1)
    sig = np.array([math.sqrt(np.sum(res[..., c] ** 2) / (mask[..., c].sum() * dof)) if mask[..., c].sum() > 0 else opts.sigma[c]
                    for c in range(6)])
    sig = np.maximum(sig, 1e-6 * np.asarray(opts.sigma))
    H, _ = _normal_equations(*lin, theta, X0, pb, _channel_weights(sig), names)
    try:
        cov = np.linalg.inv(H)[:p, :p]
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(H)[:p, :p]
    dvar = np.diag(cov)
    se = np.where(np.isfinite(dvar) & (dvar > 0), np.sqrt(np.abs(dvar)), np.inf)
    corr = cov / np.outer(se, se) if np.all(np.isfinite(se)) and np.all(se > 0) else np.eye(p)
    ev, evec = np.linalg.eigh(corr)
    cond = float(ev.max() / max(ev.min(), 1e-300))
    weak = set()
    if cond > COND_LIMIT:
        weak |= {names[i] for i in np.nonzero(np.abs(evec[:, 0]) > 0.3)[0]}
    est = values(theta, names, ship)
    from .ship_parameters import nominal_values

    nom = nominal_values(names, ship)
    se_d, ci, ok, advice = {}, {}, {}, {}
    for i, n in enumerate(names):
        if PARAMETERS[n].log_scaled:
            se_d[n] = float(se[i])
            ci[n] = (est[n] * math.exp(-1.96 * se[i]), est[n] * math.exp(1.96 * se[i]))
            ok[n] = bool(se[i] <= SE_LIMIT and n not in weak)
        else:
            se_d[n] = float(se[i])
            ci[n] = (est[n] - 1.96 * se[i], est[n] + 1.96 * se[i])
            ok[n] = bool(se[i] <= 0.02 and n not in weak)  # 2 cm/s
        if not ok[n]:
            why = (f"relative standard error {se[i]:.0%}" if PARAMETERS[n].log_scaled else f"standard error {se[i]:.3f} m/s")
            if n in weak:
                why += f"; confounded with {', '.join(m for m in weak if m != n) or 'the others'} (condition {cond:.1e})"
            advice[n] = f"not identified by these logs ({why}); record a '{PARAMETERS[n].manoeuvre}' trial"
    spec = fitted_spec(theta, names, ship, base_spec)
    fitted_ship, _, _ = apply(jnp.asarray(theta, jnp.float32), names, ship)
    rms = {CHANNELS[c]: (float(math.sqrt(np.sum(res[..., c] ** 2) / mask[..., c].sum())) if mask[..., c].sum() else None)
           for c in range(6)}
    return IdentifyResult(
        names=names, theta=theta, estimate=est, nominal=nom, se_rel=se_d, ci95=ci, correlation=corr, identified=ok,
        advice=advice, sigma={CHANNELS[c]: float(sig[c]) for c in range(6)}, rms=rms, spec=spec, ship=fitted_ship,
        iterations=it, cost_history=history, converged=converged, runtime_s=fit_s + compile_s,
        compile_s=compile_s, n_measurements=n_meas, n_segments=int(X0.shape[0]), condition_number=cond, X0=X0, problem=pb,
        nominal_ship=ship)


def predict(log: ManoeuvreLog, ship: Ship, opts: IdentifyOptions = IdentifyOptions(), current=(0.0, 0.0)):
    """Validation on a held-out log: the trajectory of ``ship`` in the ``current`` (V_N, V_E, m/s)
    driven by the log's inputs, from the initial state that fits the log best with every parameter
    held fixed (the same multiple-shooting loss, states only: one continuous trajectory, no state
    taken from a single noisy sample).  Returns (t (n,), η̂ (n, 3)) at the log's sample times."""
    opts = IdentifyOptions(**{**opts.__dict__, "segment_s": max(log.duration_s + 2 * opts.dt, 10 * opts.dt)})
    pb = build_problem([log], opts)  # one segment per gap-free piece: single shooting
    pb = pb.replace(current=jnp.asarray(current, jnp.float32))
    w = _channel_weights(opts.sigma)
    _, X0, *_ = _levenberg_marquardt(pb, (), ship, np.zeros(0), np.asarray(pb.X0, float), w, opts)
    traj = np.asarray(_jit_traj(jnp.zeros(0, jnp.float32), jnp.asarray(X0, jnp.float32), pb, (), ship), float)
    t = np.asarray(pb.seg_t0, float)[:, None] + pb.dt * np.arange(traj.shape[1])[None, :]
    out = np.column_stack([np.interp(log.t, t.ravel(), traj[..., c].ravel()) for c in range(3)])
    return log.t, out


