"""Virtual Potential Method for collision avoidance (thesis ch. 6, after Barisic 2012) — core laws.

Pure JAX over fixed-size padded obstacle arrays (circles: centres (K, 2) in
[north, east] m, radii (K,) m, mask (K,)); distances are measured to the
obstacle *boundary*.  Positions are 2-D NED vectors x = [north, east].

* Obstacle potential (6.4): P_o(d) = e^{A_o/d} − 1, acceleration (6.5, 6.14)
  a_o = (A_o/d²) e^{A_o/d} n̂ with n̂ the outward unit normal (obstacle → ship).
  d is floored at A_o/40 so e^{A_o/d} ≤ e^40 and its derivatives stay finite in
  float32 (the ship is then inside the obstacle anyway); obstacles outside the local
  space are evaluated at a safe distance before being masked, so their (unused)
  derivatives cannot overflow into the gradient (the where-NaN pitfall).
* Waypoint potential (6.10, 6.11): a_w = −min(A_w0 d/d_w0, A_w0) n̂_w, n̂_w
  pointing from the waypoint to the ship (saturated attraction).
* Rotor field (6.15–6.18): discriminator r_i = ŵ_i·n̂_i with ŵ_i the unit vector
  from the obstacle's centre to the waypoint; for −1 < r_i ≤ 0 the rotation is
  sign((ŵ_i × n̂_i)_z) (the short way round), for r_i = −1 an arbitrary fixed
  direction, for r_i > 0 (obstacle already passed) none;
  a_r = −(A_r/d²) e^{A_r/d} (ẑ_rot × n̂).
* Local space (§6.5–6.6): obstacles whose boundary is within the sensor range,
  inside the field of view (±FOV about the heading, counting the obstacle's
  angular half-width), and not completely shadowed by a nearer obstacle.
* Course test (``pass_margin``; berthjax's reading of §6.6, off with Table 8.2's values): the
  thesis wants an obstacle disregarded "if it sees that it can pass [it] with a safe margin by
  continuing at its current course angle", and implements that only as the field of view.
  :func:`course_relevance` does it literally: an obstacle counts only while the course line from
  the ship (one sensor range long along ψ) passes within B/2 + ``pass_margin`` of its boundary.
  The VPM then releases as soon as the course clears the obstacle and re-engages when the path
  follower turns back into it, so the ship slides along the safe tangent instead of being pushed
  round the rotor's whole orbit (vpm-single with TA: 815 m → 285 m deviation at pass_margin 50 m).
* Clustering (the thesis's proposed fix for Fig. 8.13): obstacles whose gap is
  narrower than ``min_gap`` (the ship's beam plus margins) are merged — by the
  transitive closure of the "too narrow" relation — into one circle enclosing
  the whole cluster, before rotor directions are chosen.
* Control derivation (6.19–6.28): with the total acceleration in the body
  frame f_b = Rᵀ(ψ) a, r_c = atan2(T f_v, u + T f_u)/T, limited to |r_c| ≤ ω_max
  and |ṙ_c| ≤ α_max (rate limit against the previous command).  The thesis's T is
  the sample time (an Euler step of the velocity): with T = 0.1 s and this ship's
  ω_max = 0.0026 rad/s, a lateral acceleration of only 0.01 m/s² already saturates
  r_c, so the law is bang-bang and its response does not depend on A_o, A_r, A_w0
  except through the sign of f_v.  berthjax keeps T = dt as the thesis default but
  exposes it as ``VPMParams.horizon`` (s): with T of tens of seconds, eq. 6.23 is a
  proportional course law r_c ≈ (angle of the velocity after T)/T, and the
  potentials' amplitudes matter — which is what makes them tunable by gradient
  (:mod:`tuning.vpm`).

Polygons (padded vertex arrays (P, V, 2) with a vertex mask) use the exact
distance to their boundary (negative inside, by the crossing-number test),
the outward normal from the nearest boundary point, their vertex centroid as
the centre for the rotor discriminator and shadowing, and the largest angle
their vertices subtend as angular half-width.  Clustering merges circles only.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from . import trig
from ._xp import ordered_sum, safe_atan2, safe_norm2, wrap_angle
from .geometry import (Circles, Polygons, circle_geometry, obstacle_geometry, point_segment_distance, polygon_edges,
                       polygon_geometry)
from .pytree import pytree_dataclass
from .relaxation import Relaxation, soft_clip, soft_le, soft_or, soft_sign

__all__ = ["VPMParams", "Circles", "Polygons", "circle_geometry", "polygon_geometry", "obstacle_geometry", "obstacle_accel", "waypoint_accel", "rotor_accel",
           "local_space", "local_weight", "course_distance", "course_relevance", "course_weight", "cluster", "vpm_accel", "yaw_rate_command", "pass_side_vector", "rotor_direction", "polygon_edges"]


@pytree_dataclass
class VPMParams:
    """Table 8.2 defaults: A_o = 1000 m, A_r = 2000 m, A_w0 = 0.3 m/s², d_w0 (m), sensor range 1500 m,
    FOV ±45°; limits ω_max (rad/s), α_max (rad/s²); clustering gap (m); ``horizon`` T (s) of the
    control derivation (6.19–6.24; the thesis: the sample time, 0.1 s); ``pass_margin`` (m) of
    :func:`course_relevance` (10⁶: off)."""

    A_o: jnp.ndarray
    A_r: jnp.ndarray
    A_w0: jnp.ndarray
    d_w0: jnp.ndarray
    sensor_range: jnp.ndarray
    fov: jnp.ndarray
    omega_max: jnp.ndarray
    alpha_max: jnp.ndarray
    min_gap: jnp.ndarray
    horizon: jnp.ndarray
    pass_margin: jnp.ndarray

    @classmethod
    def thesis(cls, omega_max: float = 4.0 / 1515.0, alpha_max: float = 4e-5, min_gap: float = 37.9 + 2 * 50.0,
               horizon: float = 0.1, pass_margin: float = 1e6) -> "VPMParams":
        """Table 8.2; ω_max = U/R at 4 m/s on this ship's 1515 m turning circle, α_max ≈ N_max/M66,
        T = the 0.1 s sample time; the course test off (``pass_margin`` 10⁶ m: every obstacle counts)."""
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return cls(f(1000.0), f(2000.0), f(0.3), f(100.0), f(1500.0), f(math.radians(45.0)), f(omega_max), f(alpha_max), f(min_gap),
                   f(horizon), f(pass_margin))


def _exp_gain(A, d):
    d = jnp.maximum(d, A / 40.0)
    return A / (d * d) * jnp.exp(A / d)


def obstacle_accel(A_o, d, n):
    """(K, 2) repulsive accelerations (6.5, 6.14), m/s² (per unit A)."""
    return _exp_gain(A_o, d)[:, None] * n


def waypoint_accel(A_w0, d_w0, x, w):
    """(2,) saturated attraction towards waypoint w (6.11), m/s²."""
    rel = x - w
    d = safe_norm2(rel[0], rel[1])
    return -jnp.minimum(A_w0 * d / d_w0, A_w0) * rel / d


def rotor_accel(A_r, d, n, centres, w, prefer=None):
    """(K, 2) rotor accelerations (6.15–6.18).

    ``prefer`` (K,) optionally forces the rotation where it is ±1 (0 = the discriminator's
    choice): direction +1 passes the obstacle on the side of ŵ_i rotated by +90° (for a waypoint
    due north, the east side), −1 on the other (see :func:`pass_side_vector`)."""
    direction = _rotation(n[:, 0], n[:, 1], centres, w, prefer)
    a_hat = direction[:, None] * jnp.stack([-n[:, 1], n[:, 0]], axis=-1)  # ẑ × n̂ in the horizontal plane
    return -_exp_gain(A_r, d)[:, None] * a_hat


def _rotation(n_n, n_e, centres, w, prefer=None, relax=None):
    """(K,) rotor direction of :func:`rotor_accel` (6.15–6.18) from the normal's components; with a
    :class:`~berthjax.relaxation.Relaxation`, tanh(ζ/s)·σ(−r/s) instead of sign(ζ)·[r ≤ 0]."""
    wvn, wve = w[0] - centres[:, 0], w[1] - centres[:, 1]
    wn = safe_norm2(wvn, wve)
    wh_n, wh_e = wvn / wn, wve / wn
    r = wh_n * n_n + wh_e * n_e  # discriminator (6.17)
    cross_z = wh_n * n_e - wh_e * n_n
    if relax is not None:
        # at r = −1 exactly (ζ = 0) the soft sign is 0: the rotor then weighs nothing, as the
        # hard law's "arbitrary fixed direction" has no gradient either
        direction = soft_sign(cross_z, relax.sign)
        if prefer is not None:
            direction = jnp.where(prefer != 0, prefer, direction)
        return direction * jax.nn.sigmoid(-r / relax.sign)
    direction = jnp.where(r <= -1.0 + 1e-6, 1.0, jnp.sign(cross_z))
    if prefer is not None:
        direction = jnp.where(prefer != 0, prefer, direction)
    return jnp.where(r > 0.0, 0.0, direction)


def pass_side_vector(centres, w):
    """(K, 2) unit vectors s₊ = ŵ_i rotated by +90° ([−ŵ_E, ŵ_N]): rotor direction +1 passes
    obstacle i on its s₊ side, −1 on its −s₊ side."""
    wv = w[None, :] - centres
    wn = safe_norm2(wv[:, 0], wv[:, 1])
    w_hat = wv / wn[:, None]
    return jnp.stack([-w_hat[:, 1], w_hat[:, 0]], axis=-1)


def rotor_direction(x, centres, w):
    """(K,) the discriminator's rotor direction (6.15–6.18) before the passed-obstacle test."""
    n = x[None, :] - centres
    wv = w[None, :] - centres
    cross_z = wv[:, 0] * n[:, 1] - wv[:, 1] * n[:, 0]
    r = (wv[:, 0] * n[:, 0] + wv[:, 1] * n[:, 1]) / jnp.maximum(safe_norm2(wv[:, 0], wv[:, 1]) * safe_norm2(n[:, 0], n[:, 1]), 1e-9)
    return jnp.where(r <= -1.0 + 1e-6, 1.0, jnp.sign(cross_z))


def local_space(p: VPMParams, x, psi, obs):
    """Mask (K,) of obstacles in range, in the field of view and not completely shadowed
    (shadowing among obstacles of the same kind)."""
    if isinstance(obs, Circles):
        return _circle_local_space(p, x, psi, obs)
    d, _, centres, rho, half = obstacle_geometry(x, obs)
    return _angular_local_space(p, x, psi, obs.mask, d, centres, rho, half)


def _angular_local_space(p: VPMParams, x, psi, mask, d, centres, rho, half):
    """:func:`local_space` from bearings and angular half-widths (rad)."""
    bearing = safe_atan2(centres[:, 1] - x[1], centres[:, 0] - x[0])
    inside = d <= 0.0
    in_range = mask & (d <= p.sensor_range)
    in_fov = (jnp.abs(wrap_angle(bearing - psi)) <= p.fov + half) | inside
    cand = in_range & in_fov
    # j is shadowed by i if i is nearer and i's angular interval contains j's
    lo, hi = bearing - half, bearing + half
    rel_lo = wrap_angle(lo[None, :] - bearing[:, None])  # j's interval seen from i's bearing
    rel_hi = wrap_angle(hi[None, :] - bearing[:, None])
    contains = (rel_lo >= -half[:, None]) & (rel_hi <= half[:, None])
    nearer = rho[:, None] < rho[None, :]
    shadow = cand[:, None] & nearer & contains & ~inside[None, :]
    shadowed = jnp.any(shadow & ~jnp.eye(len(rho), dtype=bool), axis=0)
    return cand & ~shadowed


def _circle_local_space(p: VPMParams, x, psi, obs: Circles):
    """:func:`local_space` for circles, with angles compared through their cosines.

    A circle of radius r at centre distance ρ subtends the half-width h = asin(r/ρ) (π/2 from
    inside), so sin h = r/ρ and cos h = √(1 − r²/ρ²); with ê the unit vector to the centre and
    û the heading, the field-of-view test |∠(ê, û)| ≤ FOV + h reads ê·û ≥ cos(FOV + h), and
    circle j lies inside circle i's angular interval (|∠(ê_i, ê_j)| + h_j ≤ h_i) iff h_i ≥ h_j
    and ê_i·ê_j ≥ cos(h_i − h_j).  Same sets as the angle form (up to rounding at the exact
    boundary), without the atan2, asin and angle wrapping that dominated the VPM's cost per
    step on XLA:CPU (``berthjax bench``'s profile), and without the angle form's wrap-around
    at ±π (an interval near the opposite bearing counted as "inside")."""
    rn, re = obs.centres[:, 0] - x[0], obs.centres[:, 1] - x[1]
    rho = safe_norm2(rn, re)
    d = rho - obs.radii
    en, ee = rn / rho, re / rho
    sh = jnp.clip(obs.radii / jnp.maximum(rho, 1e-6), 0.0, 1.0)
    ch = jnp.sqrt(jnp.maximum(1.0 - sh * sh, 0.0))
    inside = d <= 0.0
    in_range = obs.mask & (d <= p.sensor_range)
    cos_b = en * trig.cos(psi) + ee * trig.sin(psi)
    cf, sf = trig.cos(p.fov), trig.sin(p.fov)
    in_fov = (cos_b >= cf * ch - sf * sh) | (ch <= -cf) | inside  # (ch ≤ −cos FOV: FOV + h ≥ π)
    cand = in_range & in_fov
    return cand & ~_circle_shadowed(cand, inside, rho, en, ee, sh, ch)


def _circle_shadowed(cand, inside, rho, en, ee, sh, ch):
    """(K,) circles completely shadowed by a nearer candidate (the cosine form of
    :func:`_circle_local_space`)."""
    cos_ij = en[:, None] * en[None, :] + ee[:, None] * ee[None, :]
    contains = (sh[:, None] >= sh[None, :]) & (cos_ij >= ch[:, None] * ch[None, :] + sh[:, None] * sh[None, :])
    nearer = rho[:, None] < rho[None, :]
    shadow = cand[:, None] & nearer & contains & ~inside[None, :]
    return jnp.any(shadow & ~jnp.eye(len(rho), dtype=bool), axis=0)


def local_weight(p: VPMParams, x, psi, obs: Circles, relax: Relaxation):
    """(K,) the relaxed :func:`local_space` of circles (:mod:`berthjax.relaxation`): σ((R − d)/s_d)
    for the sensor range R, soft_or(σ((cos∠ − cos(FOV + h))/s_c), σ(−d/s_d)) for the field of view
    or being inside, times the hard mask of padding and shadowing."""
    rn, re = obs.centres[:, 0] - x[0], obs.centres[:, 1] - x[1]
    rho = safe_norm2(rn, re)
    d = rho - obs.radii
    en, ee = rn / rho, re / rho
    sh = jnp.clip(obs.radii / jnp.maximum(rho, 1e-6), 0.0, 1.0)
    ch = jnp.sqrt(jnp.maximum(1.0 - sh * sh, 1e-12))
    cos_b = en * trig.cos(psi) + ee * trig.sin(psi)
    cf, sf = trig.cos(p.fov), trig.sin(p.fov)
    w_range = soft_le(d, p.sensor_range, relax.distance)
    w_fov = soft_or(soft_le(cf * ch - sf * sh, cos_b, relax.cosine), soft_le(d, 0.0, relax.distance))
    hard = obs.mask & ~_circle_shadowed(obs.mask, d <= 0.0, rho, en, ee, sh, ch)  # padding and shadowing, kept hard
    return jnp.where(hard, w_range * w_fov, 0.0)


def course_distance(p: VPMParams, x, psi, obs):
    """(K,) distance (m) from the course line — the segment from x along ψ, one sensor range
    long — to each obstacle's boundary (exact; 0 when the segment enters it or the ship is
    inside)."""
    u = jnp.stack([trig.cos(psi), trig.sin(psi)])
    end = x + p.sensor_range * u
    if isinstance(obs, Polygons):
        a, b = polygon_edges(obs)
        d = jnp.minimum(jnp.minimum(point_segment_distance(x, a, b), point_segment_distance(end, a, b)),
                        jnp.minimum(point_segment_distance(a, x, end), point_segment_distance(b, x, end)))
        cross = lambda o, q, r: (q[..., 0] - o[..., 0]) * (r[..., 1] - o[..., 1]) - (q[..., 1] - o[..., 1]) * (r[..., 0] - o[..., 0])  # noqa: E731
        hits = ((cross(x, end, a) > 0) != (cross(x, end, b) > 0)) & ((cross(a, b, x) > 0) != (cross(a, b, end) > 0))
        d = jnp.where(obs.vmask & ~hits, d, jnp.where(obs.vmask, 0.0, jnp.inf))
        inside = polygon_geometry(x, obs)[0] <= 0.0
        return jnp.where(inside, 0.0, jnp.min(d, axis=1))
    return jnp.maximum(point_segment_distance(obs.centres, x[None, :], end[None, :]) - obs.radii, 0.0)


def course_relevance(p: VPMParams, x, psi, half_beam, obs):
    """Mask (K,) of obstacles whose :func:`course_distance` is below ``half_beam`` +
    ``p.pass_margin`` (m): the obstacles the ship would not pass with that margin on its course."""
    return obs.mask & (course_distance(p, x, psi, obs) < half_beam + p.pass_margin)


def course_weight(p: VPMParams, x, psi, half_beam, obs: Circles, relax: Relaxation):
    """(K,) the relaxed :func:`course_relevance` of circles: σ((B/2 + pass_margin − d_course)/s_d)."""
    return jnp.where(obs.mask, soft_le(course_distance(p, x, psi, obs), half_beam + p.pass_margin, relax.distance), 0.0)


def cluster(p: VPMParams, obs: Circles) -> Circles:
    """Merge obstacles whose gaps are narrower than ``min_gap`` into enclosing circles."""
    K = obs.radii.shape[0]
    dc = obs.centres[:, None, :] - obs.centres[None, :, :]
    dist = safe_norm2(dc[..., 0], dc[..., 1])
    gap = dist - obs.radii[:, None] - obs.radii[None, :]
    adj = (gap < p.min_gap) & obs.mask[:, None] & obs.mask[None, :]
    adj = adj | jnp.eye(K, dtype=bool)
    reach = adj
    for _ in range(max(1, math.ceil(math.log2(max(K, 2))))):  # transitive closure by squaring
        reach = reach | (jnp.einsum("ij,jk->ik", reach.astype(jnp.float32), reach.astype(jnp.float32)) > 0)
    rep = jnp.argmax(reach, axis=1)  # lowest index in each component
    is_rep = (rep == jnp.arange(K)) & obs.mask
    member = reach & obs.mask[None, :]  # member[i, j]: j in i's component
    wts = member * obs.radii[None, :] ** 2
    centre = (wts @ obs.centres) / jnp.maximum(jnp.sum(wts, axis=1, keepdims=True), 1e-9)
    dcm = centre[:, None, :] - obs.centres[None, :, :]
    reach_r = safe_norm2(dcm[..., 0], dcm[..., 1]) + obs.radii[None, :]
    radius = jnp.max(jnp.where(member, reach_r, 0.0), axis=1)
    return Circles(jnp.where(is_rep[:, None], centre, obs.centres), jnp.where(is_rep, radius, obs.radii), is_rep)


def vpm_accel(p: VPMParams, x, psi, obs, w, polygons: Polygons | None = None, prefer=None, hull_d=None, relevant=None,
              prefer_polygons=None, relax: Relaxation | None = None):
    """Total decentralised control (2,) m/s² and the local-space mask (K,) (or (K + P,) with polygons).

    ``prefer`` / ``prefer_polygons``: optional (K,) / (P,) forced rotor directions for the circles /
    polygons (see :func:`rotor_accel`).
    ``hull_d``: optional tuple of distances ((K,), (P,)) from the *hull outline* to each obstacle
    (:mod:`berthjax.geometry`) to use in the potentials instead of the distance from the point x:
    a 294 m ship is not a point, and its stern swings 147 m from its centre.
    ``relevant``: optional tuple of masks ((K,), (P,)) ANDed with the local space.
    ``relax``: a :class:`~berthjax.relaxation.Relaxation` — the circles' local space, relevance
    (then weights in [0, 1]) and rotor direction relaxed, each obstacle's terms weighted by its
    weight, and the second output the weights (polygons stay hard, their mask as 0/1)."""
    a = waypoint_accel(p.A_w0, p.d_w0, x, w)
    masks = []
    for i, o in enumerate((obs,) if polygons is None else (obs, polygons)):
        soft = relax is not None and i == 0
        if soft:
            vis = local_weight(p, x, psi, o, relax)
            vis = vis if relevant is None else vis * relevant[i]
        else:
            vis = local_space(p, x, psi, o)
            if relevant is not None:
                vis = vis & (relevant[i] > 0.5 if relax is not None else relevant[i])
        d, n, centres, _, _ = obstacle_geometry(x, o)
        if hull_d is not None:
            d = jnp.maximum(jnp.minimum(d, hull_d[i]), 1e-3)
        if soft:
            d = jnp.where(o.mask, jnp.maximum(d, 1e-3), 1e6)  # padding: a safe distance
        else:
            d = jnp.where(vis, d, 1e6)  # masked obstacles: a safe distance (their terms are discarded below)
        # obstacle_accel + rotor_accel, component by component (as (K, 2) arrays XLA:CPU evaluated
        # the shared exponentials once per component)
        g_o, g_r = _exp_gain(p.A_o, d), -_exp_gain(p.A_r, d)
        rot = _rotation(n[:, 0], n[:, 1], centres, w, prefer if i == 0 else prefer_polygons, relax=relax if soft else None)
        a_n = g_o * n[:, 0] + g_r * (rot * -n[:, 1])
        a_e = g_o * n[:, 1] + g_r * (rot * n[:, 0])
        if soft:
            a = a + jnp.stack([ordered_sum(vis * a_n), ordered_sum(vis * a_e)])
        else:
            a = a + jnp.stack([ordered_sum(jnp.where(vis, a_n, 0.0)), ordered_sum(jnp.where(vis, a_e, 0.0))])
            vis = vis.astype(jnp.float32) if relax is not None else vis
        masks.append(vis)
    return a, jnp.concatenate(masks)


def yaw_rate_command(p: VPMParams, a, psi, u, r_c_prev, dt, relax: Relaxation | None = None):
    """r_c from eqs. 6.22–6.24 with the limits 6.27–6.28 (rad/s): the Euler step of 6.23 over
    ``p.horizon`` T (s), the rate limit 6.28 against the previous command ``r_c_prev`` over the step
    ``dt`` (s; None: no rate limit);
    with ``relax``, both limits are soft clips, of widths ``relax.clip``·ω_max and ``relax.clip``·α_max·dt."""
    c, s = trig.cos(psi), trig.sin(psi)
    f_u = c * a[0] + s * a[1]
    f_v = -s * a[0] + c * a[1]
    T = p.horizon
    r_c = safe_atan2(T * f_v, u + T * f_u) / T
    if relax is not None:  # each soft clip's width a fraction of its own half-range (wider, it flattens the middle)
        r_c = soft_clip(r_c, -p.omega_max, p.omega_max, relax.clip * p.omega_max)
        if r_c_prev is None:
            return r_c
        return soft_clip(r_c, r_c_prev - p.alpha_max * dt, r_c_prev + p.alpha_max * dt, relax.clip * p.alpha_max * dt)
    r_c = jnp.clip(r_c, -p.omega_max, p.omega_max)
    if r_c_prev is None:
        return r_c
    return jnp.clip(r_c, r_c_prev - p.alpha_max * dt, r_c_prev + p.alpha_max * dt)
