"""The multiple-shooting layout of manoeuvring logs and the model that replays them
(:mod:`berthjax.identify` fits it).

:func:`build_problem` lays the logs out on the model's grid: inputs held between samples, gap-free
pieces cut into segments of equal length with their own initial states (from the log), and the
measurement slots of each segment.  :func:`_trajectories` replays the logged set-points (or
feedback) through the plant's own pieces — :func:`berthjax.thrusters.actuate`,
:func:`~berthjax.thrusters.thrust_force`, :func:`~berthjax.vessel.wind_force`,
:func:`~berthjax.simulate.hull_rk4` — for the ship that
:func:`berthjax.ship_parameters.apply` makes of θ; :func:`_linearise` gives its forward-mode
Jacobian in p + 6 tangent directions (θ, and each state component of all segments at once: a
segment's outputs depend on its own initial state only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ._xp import wrap_angle
from .environment import Environment
from .pytree import pytree_dataclass, static_field
from .ship_parameters import apply
from .shiplog import ManoeuvreLog, pieces
from .simulate import Ship, hull_rk4
from .thrusters import ThrusterState, actuate, thrust_force
from .vessel import wind_force

__all__ = ["IdentifyOptions", "Problem", "build_problem", "DEFAULT_SIGMA", "CHANNELS"]

CHANNELS = ("north", "east", "heading", "u", "v", "r")
MAX_GRID_STEPS = 500_000  # model steps over all logs (14 h at dt = 0.1 s): bounds the Jacobian's memory (~0.2 GB)
DEFAULT_SIGMA = (0.5, 0.5, math.radians(0.2), 0.05, 0.05, math.radians(0.02))  # m, m, rad, m/s, m/s, rad/s


@dataclass(frozen=True)
class IdentifyOptions:
    """``dt`` the model's step (s); ``segment_s`` the multiple-shooting segment length (s);
    ``use`` 'commands' (set-points through the actuator model), 'feedback' (logged actuator
    feedback as the produced thrust; lags and turning rate are then not identifiable) or 'auto'
    (set-points when logged); ``sigma`` the six channels' noise for the first weights (m, m, rad,
    m/s, m/s, rad/s); ``max_iter``/``tol`` stop the Levenberg–Marquardt loop (relative cost
    decrease); ``max_gap_s`` splits the logs (None: ten times the median interval)."""

    dt: float = 0.1
    segment_s: float = 120.0
    use: str = "auto"
    sigma: tuple = DEFAULT_SIGMA
    max_iter: int = 40
    tol: float = 1e-7
    max_gap_s: float | None = None

    def check(self) -> "IdentifyOptions":
        if not (math.isfinite(self.dt) and 0.005 <= self.dt <= 2.0):
            raise ValueError(f"identify: dt = {self.dt} s is outside [0.005, 2]")
        if not (math.isfinite(self.segment_s) and 10 * self.dt <= self.segment_s <= 86400.0):
            raise ValueError(f"identify: segment_s = {self.segment_s} s is outside [{10 * self.dt:g}, 86400]")
        if self.use not in ("auto", "commands", "feedback"):
            raise ValueError(f"identify: use = {self.use!r} must be 'auto', 'commands' or 'feedback'")
        if len(self.sigma) != 6 or not all(math.isfinite(s) and s > 0 for s in self.sigma):
            raise ValueError("identify: sigma must be six positive numbers (north, east, heading, u, v, r)")
        if not 1 <= self.max_iter <= 1000:
            raise ValueError(f"identify: max_iter = {self.max_iter} is outside [1, 1000]")
        return self


@pytree_dataclass
class Problem:
    """The logs laid out on the model's grid (numpy arrays; G grid steps over all pieces, K
    segments of S steps, M measurement slots per segment).  Built by :func:`build_problem`."""

    alpha_in: jnp.ndarray  # (G, 2) set-points or feedback angle, rad
    thrust_in: jnp.ndarray  # (G, 3) set-points or feedback thrust, N
    reset: jnp.ndarray  # (G,) bool: a piece starts here (actuators re-initialised)
    wind_speed: jnp.ndarray  # (G,)
    wind_towards: jnp.ndarray  # (G,)
    seg_idx: jnp.ndarray  # (K, S) grid index of each segment step (clamped at the piece's end)
    meas_i: jnp.ndarray  # (K, M) local step of each measurement
    meas_f: jnp.ndarray  # (K, M) fraction towards the next step
    meas_y: jnp.ndarray  # (K, M, 6)
    meas_mask: jnp.ndarray  # (K, M, 6) 1 where measured
    link: jnp.ndarray  # (K,) 1 where segment k+1 continues segment k
    X0: jnp.ndarray  # (K, 6) initial guess of each segment's state
    seg_t0: jnp.ndarray  # (K,) start time of each segment (s, log time)
    seg_log: jnp.ndarray  # (K,) index of the log
    current: jnp.ndarray  # (2,) a known current [V_N, V_E] (m/s) added to any fitted one
    dt: float = static_field(default=0.1)
    feedback: bool = static_field(default=False)


def _unwrap_interp(t, tq, y):
    ok = np.isfinite(y)
    return np.interp(tq, t[ok], y[ok])


def build_problem(logs: list[ManoeuvreLog], opts: IdentifyOptions) -> Problem:
    """Lay the logs out for the fit (pure numpy): grid, held inputs, segments, measurement slots
    and the segments' initial states from the log (ν from the speed log and gyro where present,
    else from finite differences of η)."""
    opts.check()
    feedback = opts.use == "feedback" or (opts.use == "auto" and not all(lg.has_commands for lg in logs))
    for lg in logs:
        if feedback and not lg.has_feedback:
            raise ValueError(f"identify: {lg.name}: the log has no thruster feedback (and not every log has set-points)")
        if not feedback and not lg.has_commands:
            raise ValueError(f"identify: {lg.name}: the log has no thruster set-points")
    dt = opts.dt
    S = int(round(opts.segment_s / dt))
    G_parts = {k: [] for k in ("alpha", "thrust", "reset", "ws", "wt")}
    segs, seg_t0, seg_log, X0s, meas = [], [], [], [], []
    g_off = 0
    for li, lg in enumerate(logs):
        psi_unw = np.full(len(lg), np.nan)
        ok = np.isfinite(lg.eta[:, 2])
        psi_unw[ok] = np.unwrap(lg.eta[ok, 2])
        alpha_src = lg.fb_alpha if feedback else lg.cmd_alpha
        thrust_src = lg.fb_thrust if feedback else lg.cmd_thrust
        for i0, i1 in pieces(lg, opts.max_gap_s):
            t = lg.t[i0:i1 + 1]
            n = int(round((t[-1] - t[0]) / dt))
            if n < 1:
                continue
            tg = t[0] + dt * np.arange(n + 1)
            row = np.clip(np.searchsorted(t, tg[:n] + 1e-6 * dt, side="right") - 1, 0, len(t) - 1) + i0
            G_parts["alpha"].append(alpha_src[row])
            G_parts["thrust"].append(thrust_src[row])
            r = np.zeros(n, bool)
            r[0] = True
            G_parts["reset"].append(r)
            G_parts["ws"].append(lg.wind_speed[row] if lg.wind_speed is not None else np.zeros(n))
            G_parts["wt"].append(lg.wind_towards[row] if lg.wind_towards is not None else np.zeros(n))
            n_seg = -(-n // S)
            first = len(segs)
            for j in range(n_seg):
                segs.append(np.minimum(g_off + j * S + np.arange(S), g_off + n - 1))
                seg_t0.append(t[0] + j * S * dt)
                seg_log.append(li)
            # measurement slots: the segment containing each sample (a joint belongs to the later one)
            pos = (t - t[0]) / dt
            jseg = np.minimum(np.floor(pos / S + 1e-9).astype(int), n_seg - 1)
            loc = pos - jseg * S
            iloc = np.minimum(np.floor(loc + 1e-6).astype(int), S - 1)
            frac = np.clip(loc - iloc, 0.0, 1.0)
            frac[frac < 1e-6] = 0.0
            y = np.column_stack([lg.eta[i0:i1 + 1, :2], lg.eta[i0:i1 + 1, 2], lg.nu[i0:i1 + 1]])
            for j in range(n_seg):
                sel = jseg == j
                meas.append((iloc[sel], frac[sel], y[sel]))
            # initial states of the segments, from the log
            ts = t[0] + dt * S * np.arange(n_seg)
            tt = lg.t[i0:i1 + 1]
            N_ = _unwrap_interp(tt, ts, lg.eta[i0:i1 + 1, 0])
            E_ = _unwrap_interp(tt, ts, lg.eta[i0:i1 + 1, 1])
            P_ = _unwrap_interp(tt, ts, psi_unw[i0:i1 + 1])
            if np.isfinite(lg.nu[i0:i1 + 1]).any(axis=0).all():
                nu0 = np.column_stack([_unwrap_interp(tt, ts, lg.nu[i0:i1 + 1, k]) for k in range(3)])
            else:  # finite differences of the (smoothed) positions, rotated into {b}
                w = max(1, int(round(5.0 / max(np.median(np.diff(tt)), 1e-9))))
                ker = np.ones(2 * w + 1) / (2 * w + 1)
                sm = lambda a: np.convolve(np.pad(a, w, mode="edge"), ker, mode="valid")  # noqa: E731
                nf = _unwrap_interp(tt, tt, lg.eta[i0:i1 + 1, 0])
                ef = _unwrap_interp(tt, tt, lg.eta[i0:i1 + 1, 1])
                pf = _unwrap_interp(tt, tt, psi_unw[i0:i1 + 1])
                dN, dE, dP = (np.interp(ts, tt, np.gradient(sm(a), tt)) for a in (nf, ef, pf))
                nu0 = np.column_stack([np.cos(P_) * dN + np.sin(P_) * dE, -np.sin(P_) * dN + np.cos(P_) * dE, dP])
            X0s.append(np.column_stack([N_, E_, P_, nu0]))
            g_off += n
            del first
    if not segs:
        raise ValueError("identify: the logs hold no interval longer than one model step")
    if g_off > MAX_GRID_STEPS:
        raise ValueError(f"identify: the logs span {g_off:,} model steps of dt = {dt} s, more than {MAX_GRID_STEPS:,} "
                         f"(fit fewer or shorter logs, or a larger dt)")
    K = len(segs)
    M = max(1, max(len(m[0]) for m in meas))
    mi, mf = np.zeros((K, M), np.int32), np.zeros((K, M))
    my, mm = np.zeros((K, M, 6)), np.zeros((K, M, 6))
    for k, (i, f, y) in enumerate(meas):
        c = len(i)
        mi[k, :c], mf[k, :c] = i, f
        fin = np.isfinite(y)
        my[k, :c] = np.where(fin, y, 0.0)
        mm[k, :c] = fin
    link = np.zeros(K)
    for k in range(K - 1):
        link[k] = float(segs[k + 1][0] == segs[k][0] + S)  # the next segment continues this piece
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
    cat = lambda k: np.concatenate(G_parts[k])  # noqa: E731
    return Problem(
        alpha_in=f32(cat("alpha")), thrust_in=f32(cat("thrust")), reset=jnp.asarray(cat("reset")),
        wind_speed=f32(cat("ws")), wind_towards=f32(cat("wt")), seg_idx=jnp.asarray(np.stack(segs), jnp.int32),
        meas_i=jnp.asarray(mi), meas_f=f32(mf), meas_y=f32(my), meas_mask=f32(mm), link=f32(link),
        X0=f32(np.concatenate(X0s)), seg_t0=f32(np.asarray(seg_t0)), seg_log=jnp.asarray(seg_log, jnp.int32),
        current=jnp.zeros(2, jnp.float32), dt=dt, feedback=feedback)


def _trajectories(theta, X0, pb: Problem, names, ship0: Ship):
    """Each segment's trajectory (K, S+1, 6) from its initial state X0 under θ."""
    ship, cmd_scale, cur = apply(theta, names, ship0)
    cur = cur + pb.current
    thr = ship.thrusters
    lo = jnp.concatenate([-thr.az_rev, -thr.tun_max[None]])
    hi = jnp.concatenate([thr.az_max, thr.tun_max[None]])
    thrust_in = pb.thrust_in * cmd_scale
    if pb.feedback:
        alphas, thrusts = pb.alpha_in, thrust_in
    else:  # the actuators, once over every piece, restarted (steady) at each piece's first set-points
        def act(s, inp):
            a_c, F_c, reset = inp
            s = ThrusterState(jnp.where(reset, a_c, s.alpha), jnp.where(reset, jnp.clip(F_c, lo, hi), s.thrust))
            return actuate(thr, s, a_c, F_c, pb.dt), (s.alpha, s.thrust)

        _, (alphas, thrusts) = jax.lax.scan(act, ThrusterState(pb.alpha_in[0], thrust_in[0]),
                                            (pb.alpha_in, thrust_in, pb.reset))
    seg_a, seg_F = alphas[pb.seg_idx], thrusts[pb.seg_idx]
    seg_ws, seg_wt = pb.wind_speed[pb.seg_idx], pb.wind_towards[pb.seg_idx]
    zero = jnp.zeros((), jnp.float32)

    def segment(x0, a, F, ws, wt):
        def body(x, inp):
            a_k, F_k, ws_k, wt_k = inp
            eta, nu = x[:3], x[3:]
            tau = thrust_force(thr, ThrusterState(a_k, F_k), nu[0])
            tau_w = wind_force(ship.vessel, Environment(zero, zero, ws_k, wt_k), eta[2], nu)
            eta, nu = hull_rk4(ship.vessel, eta, nu, tau + tau_w, cur[0], cur[1], pb.dt)
            x = jnp.concatenate([eta, nu])
            return x, x

        _, xs = jax.lax.scan(body, x0, (a, F, ws, wt))
        return jnp.concatenate([x0[None], xs])

    return jax.vmap(segment)(X0, seg_a, seg_F, seg_ws, seg_wt)


def _outputs(theta, X0, pb: Problem, names, ship0: Ship):
    """Raw residuals ŷ − y (K, M, 6; heading wrapped; 0 where not measured) and segment ends (K, 6)."""
    traj = _trajectories(theta, X0, pb, names, ship0)
    take = jax.vmap(lambda tr, i: tr[i])
    x_a, x_b = take(traj, pb.meas_i), take(traj, pb.meas_i + 1)
    f = pb.meas_f[..., None]
    pred = (1.0 - f) * x_a + f * x_b
    d = pred - pb.meas_y
    d = d.at[..., 2].set(wrap_angle(d[..., 2]))
    return d * pb.meas_mask, traj[:, -1, :]


@partial(jax.jit, static_argnames=("names",))
def _eval(theta, X0, pb, names, ship0):
    return _outputs(theta, X0, pb, names, ship0)


@partial(jax.jit, static_argnames=("names",))
def _linearise(theta, X0, pb, names, ship0):
    p = theta.shape[0]
    t_theta = jnp.concatenate([jnp.eye(p, dtype=theta.dtype), jnp.zeros((6, p), theta.dtype)])
    t_X = jnp.concatenate([jnp.zeros((p,) + X0.shape, X0.dtype),
                           jnp.broadcast_to(jnp.eye(6, dtype=X0.dtype)[:, None, :], (6,) + X0.shape)])
    f = lambda th, x: _outputs(th, x, pb, names, ship0)  # noqa: E731
    (res, xend), (dres, dxend) = jax.vmap(lambda a, b: jax.jvp(f, (theta, X0), (a, b)), out_axes=((None, None), 0))(t_theta, t_X)
    return res, xend, dres, dxend


@partial(jax.jit, static_argnames=("names",))
def _jit_traj(theta, X0, pb, names, ship0):
    return _trajectories(theta, X0, pb, names, ship0)
