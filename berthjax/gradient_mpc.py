"""Gradient-based MPC for harbour avoidance: a short-horizon trajectory optimisation of a course-offset
and speed-factor schedule through a differentiable prediction of the ship, solved by a fixed number of
Adam steps from a warm start and a few fixed starts — jittable and vmappable.

The decision (what the sampling SB-MPC of :mod:`berthjax.sbmpc` chooses from a grid) is a schedule
of ``n_knots`` pieces, each ``knot_steps`` prediction samples long: a course offset δ_k (rad) added
to the LOS course command and a propulsion factor P_k ∈ (0, 1) scaling the speed set-point
(P → 0 is a stop).  They are reparametrised as δ_k = δ_max·tanh(θ_k,0), P_k = σ(θ_k,1) so that the
optimisation is unconstrained.

**Prediction** (samples t_j = j·Δt, j = 1…n, n = n_knots·knot_steps), from the own position p_0
(m), course over ground χ_0 and speed U_0, the path (projected as the mission's LOS does,
:func:`berthjax.path.project`):

* the LOS course of the thesis's path-following law (5.1–5.3), χ_LOS = χ_p − atan(e/Δ), plus the
  piece's offset: χ_cmd = χ_LOS + δ_k;
* the turn of the mission's course law (:func:`berthjax.mission.guidance._mpc_guidance`), a
  proportional yaw-rate command k_χ·wrap(χ_cmd − χ) limited to the ship's own sustainable yaw rate
  ω(U) = U/R(U) (the mission's turning capability, :mod:`berthjax.capability`, interpolated in U) —
  smoothly: χ̇ = ω(U)·tanh(k_χ·wrap(χ_cmd − χ)/ω(U)) — at any speed (towards rest the law steers
  the heading, and χ stands for it); the yaw dynamics under the command (the yaw-rate loop's lag)
  are left out;
* the speed lag towards P_k·U_d: U̇ = −a_max·tanh((U − P_k·U_d)/(a_max·T_u)) — first order with
  time constant T_u near the set-point, at most a_max (m/s²) when far from it;
* position p_{j+1} = p_j + Δt·(U_{j+1}·[cos χ_{j+1}, sin χ_{j+1}] + (1 − f(U))·V_c) with
  f(U) = clip((U − 0.3)/0.7, 0, 1): under way U, χ are over ground (the mission's course law
  steers the course over ground, so the current sets the ship on only through the law's errors);
  towards rest the law steers the heading, χ stands for it, and the current V_c sets the ship on; the hull lies at the heading ψ_j = χ_j − β_0, the crab angle now held over the
  horizon — in a 10 m/s beam wind with 0.3 m/s current it is ~10° at 4 m/s, which puts the bow or
  stern ~25 m nearer an obstacle than a hull along the course (measured on Kiel, field 1 of seed 0).

**Cost** (dimensionless; every term smooth in θ):

    J(θ) = Σ_j Σ_o b(c_o,j)  +  w_e Σ_j (e_j/e_ref)²  +  w_u Σ_j (1 − U_j/U_d)²
           +  w_δ [ (δ_0 − δ_last)² + Σ_k (δ_k − δ_{k−1})² ] / δ_ref²  +  Σ_j Σ_i b_T(d_i,j)  +  COLREGS

* b(c) = softplus((d_safe − c)/s)², the barrier on the hull's clearance c (m) to each unforeseen
  circle and polygon and to land.  The hull is the capsule of radius B/2 round the centre line of
  length L − B (a rectangle's inscribed stadium; exact for circles to within the corners, ≤ 0.21·B/2):
  circles by the point–segment distance, land by the signed-distance field
  (:func:`berthjax.land.sample_sdf`, bilinear) and polygons (:func:`berthjax.geometry.polygon_points_distance`)
  at ``n_hull`` points of the centre line.  Inside a polygon the distance is constant (−1), so its
  gradient there is zero: the fixed starts and the barrier's reach beyond d_safe carry the solver;
* b_T(d) = softplus((d_T − d)/s_T)² on the centre distance to each target of the traffic
  (constant-velocity predictions), d_T = 2L + 412 m by default (the SB-MPC's d_safe);
* w_port·(1/n_knots)·Σ_k softplus(−δ_k/δ_ref)² while the own ship must give way (the SB-MPC's μ:
  a give-way ship alters to starboard, Rules 14–17) — a soft preference, so that where land rules
  out starboard the ship slows or stops instead (Rule 8(e)); the classification itself (who gives
  way) is the caller's;
* cross-track error e_j (m) to the path (the detour), the speed deficit (the time lost; a stop pays
  it in full over the horizon), and the schedule's smoothness (hysteresis against the last choice).

**Solver.** Adam (optax) for ``iterations`` steps from each of ``S`` starts — the warm start (last
decision's schedule moved on by one piece), constant offsets ±``start_offset``, a stop and the
best schedule of the sampling grid (below) — vmapped — and the candidate of least J(θ) after its
iterations is returned, the grid's best unrefined among them (Adam's steps are not descent steps).  The fixed starts matter: passing an
obstacle to port or to starboard are two basins of J, and gradient steps from one never reach the
other.  Fixed iteration counts and starts keep the solver a fixed program (jit, vmap, no host loop).

:func:`sample_plan` is the sampling version on the same prediction and cost — the SB-MPC's constant
behaviours (δ, P) over a grid — so the two solvers are compared on one J
(``experiments/gradient_mpc.py``).

Sources: LOS guidance, thesis §5 (5.1–5.3, after Fossen 2011 §10.3.2); the candidate structure
(course offset × propulsion factor) of Johansen, Perez & Cristofaro (2016), IEEE T-ITS 17(12); the
barrier-and-gradient trajectory optimisation follows the direct single-shooting MPC of e.g. Rawlings,
Mayne & Diehl, *Model Predictive Control* (2nd ed. 2017), §8.5; Adam: Kingma & Ba (ICLR 2015).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import optax

from . import trig
from ._xp import wrap_angle
from .geometry import Circles, Polygons, point_segment_distance, polygon_points_distance
from .land import LandField, sample_sdf
from .path import Path, project
from .pytree import pytree_dataclass, static_field

__all__ = ["GMPCParams", "TUNABLE", "with_overrides", "batch_axes", "check_params", "Problem", "predict", "cost", "cost_parts", "optimise", "plan", "sample_plan", "schedule",
           "nominal_theta", "shift"]


@pytree_dataclass
class GMPCParams:
    """The prediction, cost and solver of the gradient MPC (module docstring).

    dt_pred (s) the prediction step; T_u (s), a_max (m/s²) the speed lag; k_chi (1/s) the course
    law's gain; delta (m) the LOS lookahead Δ of the prediction; offset_max (rad) the
    largest course offset δ_max; d_safe (obstacles), d_land (land), soft (m) the clearance barrier; d_traffic, soft_traffic (m)
    the traffic barrier on centre distance; e_ref (m), offset_ref (rad) the scales of the
    cross-track and smoothness terms; w_path, w_speed, w_smooth their weights; w_port the
    COLREGS term's; lr the Adam step;
    start_offset (rad) the fixed starts' offset; n_knots, knot_steps, n_hull, iterations (static);
    grid_start (static): add the best constant schedule of :func:`sample_plan`'s grid as a fifth start
    and, unrefined, as a candidate (sample, then refine by gradient; never worse than the grid on J)."""

    dt_pred: jnp.ndarray
    T_u: jnp.ndarray
    a_max: jnp.ndarray
    k_chi: jnp.ndarray
    delta: jnp.ndarray
    offset_max: jnp.ndarray
    d_safe: jnp.ndarray
    d_land: jnp.ndarray
    soft: jnp.ndarray
    d_traffic: jnp.ndarray
    soft_traffic: jnp.ndarray
    e_ref: jnp.ndarray
    offset_ref: jnp.ndarray
    w_path: jnp.ndarray
    w_speed: jnp.ndarray
    w_smooth: jnp.ndarray
    w_port: jnp.ndarray
    lr: jnp.ndarray
    start_offset: jnp.ndarray
    n_knots: int = static_field(12)
    knot_steps: int = static_field(3)
    n_hull: int = static_field(7)
    iterations: int = static_field(40)
    grid_start: bool = static_field(True)

    @classmethod
    def default(cls, ship_length: float = 294.0, delta: float = 600.0) -> "GMPCParams":
        """360 s ahead in 10 s samples, 12 pieces of 30 s (the decision period of
        :mod:`berthjax.mission.mpc`); a_max = 0.075 m/s² and T_u = 30 s, the mission's surge loop
        as flown (demo port, calm: 0.11 → 2.30 m/s in 30 s at a set-point of 4 m/s, 3.13 → 0.77 m/s
        in 30 s at a set-point of 0 — the PI (3.9) drives the thrusters to saturation both ways); the
        barrier from d_safe = 60 m off unforeseen obstacles and d_land = 40 m off land, 10 m soft
        (three and two times the harbour-avoidance issue's 20 m: the prediction's hull is 10–30 m off the flown one after a minute of turning in the
        wind, measured on Kiel's fields, and with 40 m off obstacles 3 of 15 Kiel missions came
        within 5 m); traffic from 2L + 412 m centre to centre, 100 m soft (the SB-MPC's d_safe); a
        give-way ship's turn to port costs w_port = 2; 40 Adam steps of 0.05 (≈ 4.5° of offset a
        step near δ = 0: larger steps overshoot into tanh's flat tails and stall there) from 5
        starts (warm, ±40°, stop, the grid's best), the grid's best unrefined a sixth candidate."""
        a = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return cls(dt_pred=a(10.0), T_u=a(30.0), a_max=a(0.075), k_chi=a(0.01), delta=a(delta), offset_max=a(math.pi / 2),
                   d_safe=a(60.0), d_land=a(40.0), soft=a(10.0), d_traffic=a(2.0 * ship_length + 412.0), soft_traffic=a(100.0), e_ref=a(100.0),
                   offset_ref=a(math.radians(10.0)), w_path=a(0.05), w_speed=a(0.5), w_smooth=a(0.05), w_port=a(2.0), lr=a(0.05),
                   start_offset=a(math.radians(40.0)))

    @property
    def horizon_s(self) -> float:
        return float(self.dt_pred) * self.n_knots * self.knot_steps


TUNABLE = ("d_safe", "d_land", "soft", "w_path", "w_speed", "w_smooth")  # the cost's margins and weights a tuner sets (berthjax tune harbour)

_POSITIVE = ("dt_pred", "T_u", "a_max", "k_chi", "delta", "offset_max", "soft", "soft_traffic", "e_ref", "offset_ref", "lr")
_NON_NEGATIVE = ("d_safe", "d_land", "d_traffic", "w_path", "w_speed", "w_smooth", "w_port", "start_offset")


def check_params(p: GMPCParams) -> GMPCParams:
    """``p`` if every number is finite, the scales and steps > 0 and the margins and weights ≥ 0,
    and the counts whole numbers ≥ 1; else ValueError naming the first that is not (one line)."""
    import numpy as np

    for name in _POSITIVE + _NON_NEGATIVE:
        v = np.asarray(getattr(p, name), float)
        if v.shape != () or not np.isfinite(v) or (v <= 0 if name in _POSITIVE else v < 0):
            raise ValueError(f"GMPCParams.{name} must be a finite number {'> 0' if name in _POSITIVE else '>= 0'}, got {v!r}")
    for name in ("n_knots", "knot_steps", "n_hull", "iterations"):
        v = getattr(p, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"GMPCParams.{name} must be a whole number >= 1, got {v!r}")
    return p


def with_overrides(p: GMPCParams, overrides: dict | None) -> GMPCParams:
    """``p`` with the :data:`TUNABLE` entries of ``overrides`` (name → number, or an (N,) array: one
    value per mission of a batch, :func:`berthjax.mission.mpc.decide`); None or {} gives ``p``.
    An unknown name is a ValueError naming it."""
    if not overrides:
        return p
    bad = sorted(set(overrides) - set(TUNABLE))
    if bad:
        raise ValueError(f"GMPCParams: '{bad[0]}' cannot be overridden (tunable: {', '.join(TUNABLE)})")
    return p.replace(**{k: jnp.asarray(v, jnp.float32) for k, v in overrides.items()})


def batch_axes(p: GMPCParams):
    """vmap ``in_axes`` for ``p``: 0 on the leaves with a leading batch axis (per-mission
    overrides), None on the shared scalars."""
    return jax.tree_util.tree_map(lambda v: 0 if jnp.ndim(v) == 1 else None, p)


@pytree_dataclass
class Problem:
    """One decision: own position ``p0`` (2,) m [N, E], course over ground ``chi0`` (rad), speed
    ``U0`` (m/s), speed set-point ``U_d`` (m/s), the path and the segment ``idx`` the ship is on, the
    land field, the unforeseen obstacles known to the ship (``circles``, ``polygons`` or None, their
    masks = what was sensed), the traffic now (``tg_pos`` (M, 2) m, ``tg_vel`` (M, 2) m/s,
    ``tg_mask`` (M,); M may be 0), the yaw-rate capability table (``turn_speeds`` m/s,
    ``turn_rates`` rad/s), the hull's ``L``, ``B`` (m), the last offset applied (rad), the crab angle β0 = χ0 − ψ0 now (rad;
    the predicted hull lies at ψ = χ − β0), the current (``v_current`` (2,) NED m/s, None = none; the
    set of a ship too slow to steer its course over ground), and whether the own ship must keep out of the way of a target (``give_way``: a turn to port then costs, Rules
    14–17 as the SB-MPC's μ)."""

    p0: jnp.ndarray
    chi0: jnp.ndarray
    U0: jnp.ndarray
    U_d: jnp.ndarray
    path: Path
    idx: jnp.ndarray
    land: LandField
    circles: Circles
    polygons: Polygons | None
    tg_pos: jnp.ndarray
    tg_vel: jnp.ndarray
    tg_mask: jnp.ndarray
    turn_speeds: jnp.ndarray
    turn_rates: jnp.ndarray
    L: jnp.ndarray
    B: jnp.ndarray
    last_offset: jnp.ndarray
    give_way: jnp.ndarray = False
    beta0: jnp.ndarray = 0.0
    v_current: jnp.ndarray = None


def schedule(p: GMPCParams, theta):
    """(δ (n_knots,) rad, P (n_knots,)) of the decision variables θ (n_knots, 2)."""
    return p.offset_max * jnp.tanh(theta[:, 0]), jax.nn.sigmoid(theta[:, 1])


def nominal_theta(p: GMPCParams, offset=0.0, factor=0.98):
    """θ of a constant schedule (offset rad, factor in (0, 1))."""
    t0 = jnp.arctanh(jnp.clip(offset / p.offset_max, -0.999, 0.999))
    t1 = jnp.log(factor) - jnp.log1p(-factor)
    return jnp.stack([jnp.full((p.n_knots,), t0, jnp.float32), jnp.full((p.n_knots,), t1, jnp.float32)], axis=1)


def shift(theta):
    """The warm start of the next decision: the schedule moved on by one piece, its last piece repeated."""
    return jnp.concatenate([theta[1:], theta[-1:]], axis=0)


def predict(p: GMPCParams, pr: Problem, theta):
    """The predicted own ship under schedule θ: positions (n, 2) m, courses (n,) rad, speeds (n,)
    m/s, cross-track errors (n,) m (module docstring)."""
    delta, P = schedule(p, theta)
    per = jnp.repeat(jnp.arange(p.n_knots), p.knot_steps)
    dt = p.dt_pred

    def step(c, k):
        pos, chi, U, idx = c
        idx, e, chi_p, _kap, _s = project(pr.path, pos[0], pos[1], idx, window=8, back=2)
        chi_cmd = chi_p - jnp.arctan(e / p.delta) + delta[k]
        w = jnp.maximum(jnp.interp(U, pr.turn_speeds, pr.turn_rates), 1e-5)
        chi = chi + dt * w * jnp.tanh(p.k_chi * wrap_angle(chi_cmd - chi) / w)
        U = U - dt * p.a_max * jnp.tanh((U - P[k] * pr.U_d) / (p.a_max * p.T_u))
        pos = pos + dt * U * jnp.stack([trig.cos(chi), trig.sin(chi)])
        if pr.v_current is not None:  # towards rest the law steers the heading, and the current sets the ship on
            pos = pos + dt * (1.0 - jnp.clip((U - 0.3) / 0.7, 0.0, 1.0)) * pr.v_current
        return (pos, chi, U, idx), (pos, chi, U, e)

    _, (pos, chi, U, e) = jax.lax.scan(step, (pr.p0, pr.chi0, pr.U0, pr.idx), per)
    return pos, chi, U, e


def _barrier(c, d_safe, s):
    return jax.nn.softplus((d_safe - c) / s) ** 2


def cost_parts(p: GMPCParams, pr: Problem, theta) -> dict:
    """The terms of J(θ) (module docstring): ``clearance`` (obstacles and land), ``traffic``,
    ``path``, ``speed``, ``smooth``, and ``min_clearance`` (m, the predicted hull clearance to
    obstacles and land, a soft-free diagnostic)."""
    pos, chi, U, e = predict(p, pr, theta)
    half = 0.5 * (pr.L - pr.B)
    r = 0.5 * pr.B
    psi = chi - pr.beta0  # the hull's heading: the course less today's crab angle (wind, current)
    d = jnp.stack([trig.cos(psi), trig.sin(psi)], axis=1)  # (n, 2)
    bow, stern = pos + half * d, pos - half * d
    cir = pr.circles
    # (n, K): centre-line segment to each centre, less radius and half beam
    dc = point_segment_distance(cir.centres[None, :, :], stern[:, None, :], bow[:, None, :]) - cir.radii[None, :] - r
    b_c = jnp.sum(jnp.where(cir.mask[None, :], _barrier(dc, p.d_safe, p.soft), 0.0))
    c_min = jnp.min(jnp.where(cir.mask[None, :], dc, jnp.inf))
    f = jnp.linspace(-1.0, 1.0, p.n_hull)
    q = pos[:, None, :] + half * f[None, :, None] * d[:, None, :]  # (n, n_hull, 2)
    dl = jnp.min(sample_sdf(pr.land, q[..., 0], q[..., 1]), axis=1) - r  # (n,)
    b_l = jnp.sum(_barrier(dl, p.d_land, p.soft))
    c_min = jnp.minimum(c_min, jnp.min(dl))
    b_p = 0.0
    if pr.polygons is not None and pr.polygons.mask.shape[-1] > 0:
        polys = pr.polygons
        dp = jax.vmap(lambda qq: polygon_points_distance(polys, qq))(q) - r  # (n, P)
        b_p = jnp.sum(jnp.where(polys.mask[None, :], _barrier(dp, p.d_safe, p.soft), 0.0))
        c_min = jnp.minimum(c_min, jnp.min(jnp.where(polys.mask[None, :], dp, jnp.inf)))
    b_t = 0.0
    if pr.tg_pos.shape[0] > 0:
        t = p.dt_pred * jnp.arange(1, pos.shape[0] + 1, dtype=pos.dtype)
        q_t = pr.tg_pos[None, :, :] + t[:, None, None] * pr.tg_vel[None, :, :]  # (n, M, 2)
        rel = pos[:, None, :] - q_t
        dt_ = jnp.sqrt(jnp.sum(rel * rel, axis=-1) + 1e-6)
        b_t = jnp.sum(jnp.where(pr.tg_mask[None, :], _barrier(dt_, p.d_traffic, p.soft_traffic), 0.0))
    delta, _P = schedule(p, theta)
    smooth = ((delta[0] - pr.last_offset) ** 2 + jnp.sum(jnp.diff(delta) ** 2)) / p.offset_ref**2
    port = jnp.where(pr.give_way, p.w_port * jnp.sum(jax.nn.softplus(-delta / p.offset_ref) ** 2) / p.n_knots, 0.0)
    U_d = jnp.maximum(pr.U_d, 0.1)
    return {"clearance": b_c + b_l + b_p, "obstacles": b_c + b_p, "traffic": b_t,
            "path": p.w_path * jnp.sum((e / p.e_ref) ** 2), "speed": p.w_speed * jnp.sum((1.0 - U / U_d) ** 2),
            "smooth": p.w_smooth * smooth, "colregs": port, "min_clearance": c_min}


def cost(p: GMPCParams, pr: Problem, theta):
    """J(θ), the scalar the solver minimises."""
    c = cost_parts(p, pr, theta)
    return c["clearance"] + c["traffic"] + c["path"] + c["speed"] + c["smooth"] + c["colregs"]


def optimise(p: GMPCParams, pr: Problem, theta0):
    """``p.iterations`` Adam steps on J from θ0: (θ, J(θ)) — a fixed program (lax.scan)."""
    opt = optax.adam(p.lr)
    vg = jax.value_and_grad(lambda th: cost(p, pr, th))

    def body(c, _):
        th, st = c
        _, g = vg(th)
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        upd, st = opt.update(g, st, th)
        return (optax.apply_updates(th, upd), st), None

    (th, _), _ = jax.lax.scan(body, (theta0, opt.init(theta0)), None, length=p.iterations)
    return th, cost(p, pr, th)


def starts(p: GMPCParams, warm, grid=None):
    """(S, n_knots, 2) starts: the warm start, constant offsets ±start_offset, a stop, and the
    grid's best constant schedule ``grid`` (:func:`sample_plan`) where given."""
    s = [warm, nominal_theta(p, p.start_offset), nominal_theta(p, -p.start_offset), nominal_theta(p, 0.0, 0.02)]
    return jnp.stack(s if grid is None else s + [grid])


def plan(p: GMPCParams, pr: Problem, warm):
    """The gradient MPC's decision: (θ* (n_knots, 2), J(θ*), J of each candidate (S,)) — the starts
    after their iterations and, with ``p.grid_start``, the grid's best as it is (so the choice is
    never worse on J than :func:`sample_plan`'s, Adam's steps not being descent steps)."""
    grid = sample_plan(p, pr) if p.grid_start else None
    th, J = jax.vmap(lambda t0: optimise(p, pr, t0))(starts(p, warm, None if grid is None else grid[0]))
    if grid is not None:
        th, J = jnp.concatenate([th, grid[0][None]]), jnp.concatenate([J, grid[1][None]])
    J = jnp.where(jnp.isfinite(J), J, jnp.inf)
    k = jnp.argmin(J)
    return th[k], J[k], J


def sample_plan(p: GMPCParams, pr: Problem, offsets=None, factors=None):
    """The sampling version on the same prediction and cost: J of every constant schedule (δ, P)
    of the grid ``offsets`` (rad; default −90°…90° in 15° steps) × ``factors`` (default 1, 0.5, 0
    — as P ∈ (0, 1), 0.98 / 0.5 / 0.02), and the least: (θ*, J(θ*), J of all (G,))."""
    offsets = jnp.radians(jnp.arange(-90.0, 91.0, 15.0)) if offsets is None else jnp.asarray(offsets)
    factors = jnp.asarray([0.98, 0.5, 0.02]) if factors is None else jnp.clip(jnp.asarray(factors), 0.02, 0.98)
    o, f = jnp.meshgrid(offsets, factors, indexing="ij")
    th = jax.vmap(lambda a, b: nominal_theta(p, a, b))(o.ravel(), f.ravel())
    J = jax.vmap(lambda t: cost(p, pr, t))(th)
    J = jnp.where(jnp.isfinite(J), J, jnp.inf)
    k = jnp.argmin(J)
    return th[k], J[k], J
