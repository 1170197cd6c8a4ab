"""The guidance layer of the transit and approach phases: projection on the path, LOS with integral
action (5.1–5.3), the VPM (6.22–6.28) with land awareness, the speed profile, the SB-MPC."""

from __future__ import annotations


import jax.numpy as jnp

from .. import trig
from .._xp import wrap_angle
from ..avoidance import thesis_vpm_command
from ..land import ray_to_land, sample_sdf
from ..path import arc_interp
from ..path_following import los_command
from ..simulate import PlantState, Ship
from ..relaxation import soft_any, soft_clip
from ..vpm import course_relevance, course_weight, obstacle_accel, vpm_accel, yaw_rate_command
from .types import AVOIDANCE_MODES, Guidance, MissionGains, MissionParams, MissionState, MissionWorld, _has_polygons
from .speed import _obstacle_brake, _path_end, speed_setpoint, yaw_rate_capability
from .harbour_avoidance import blocking_obstacles, land_aware_rotor
from .traffic import _traffic_control
from .parts import named

# the step's parts, each in its own jax.named_scope (berthjax.mission.parts, for the bench's profile)
los_command, course_relevance, vpm_accel, ray_to_land, yaw_rate_command, obstacle_accel, sample_sdf = named(
    los_command, course_relevance, vpm_accel, ray_to_land, yaw_rate_command, obstacle_accel, sample_sdf)


def _no_guidance(m: MissionState, dtype) -> Guidance:
    """The guidance of a mission without path following (``guidance=False``): DP in command from the
    first step — no path, no VPM, zero set-points, the integral-LOS state kept."""
    z = jnp.zeros((), dtype)
    return Guidance(idx=m.idx, e=z, chi_p=z, kappa=z, s_rem=z, u_stop=z, u_d=z, r_d=z, active=jnp.zeros((), bool), e_int=m.e_int,
                    traffic=m.traffic)


def _guidance(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState, t, dt,
              window: int) -> Guidance:
    """Path following with the VPM (TRANSIT / APPROACH before the DP handover): projection on the
    path, LOS (5.1–5.3) with integral action, the VPM (6.22–6.28) with land awareness, the speed
    profile and its limits, and the SB-MPC against traffic; ``dt`` is the step of the integral-LOS state."""
    eta, nu = x.eta, x.nu
    path, vpm = world.path, gains.vpm
    ilos = params.los_integral_time > 0
    # LOS (5.1–5.3) with a speed-scaled lookahead and the integral-LOS term, on the projection that
    # looks only 4 segments back (a path doubling back on itself is not mistaken for its earlier leg)
    delta = jnp.where(params.los_lookahead_time > 0,
                      jnp.clip(nu[0] * params.los_lookahead_time, params.los_lookahead_min, gains.los.delta), gains.los.delta)
    idx, e, chi_p, kappa, s_arc, r_los = los_command(gains.los.replace(delta=delta), path, eta, nu, m.idx, window, back=4,
                                                     e_offset=jnp.where(ilos, m.e_int, 0.0))
    s_end = _path_end(path)
    s_rem = jnp.maximum(s_end - s_arc, 0.0)
    if gains.avoidance == "thesis":
        return _thesis_guidance(ship, world, gains, params, x, m, t, dt, idx, e, chi_p, kappa, s_arc, s_end, s_rem, r_los)
    if gains.avoidance == "gmpc":
        return _mpc_guidance(ship, world, gains, params, x, m, t, dt, idx, e, chi_p, kappa, s_arc, s_rem, r_los, delta)
    if gains.avoidance != "harbour":
        raise ValueError(f"MissionGains.avoidance must be one of {AVOIDANCE_MODES}, got {gains.avoidance!r}")
    s_w = jnp.minimum(s_arc + params.vpm_waypoint_ahead, s_end)  # the VPM's waypoint on the path (§6.6)
    w = jnp.stack(arc_interp(path, s_w, [path.points[:, 0], path.points[:, 1]]))
    # The VPM is a kinematic law for the velocity vector (Barisic 2012): steer the course over
    # ground χ = ψ + β (β the crab angle from current and wind), not the heading.
    U_g = jnp.sqrt(nu[0] ** 2 + nu[1] ** 2 + 1e-12)
    chi = eta[2] + trig.atan2(nu[1], jnp.maximum(nu[0], 0.0) + 1e-3)
    prefer = land_aware_rotor(world, vpm, eta[:2], w)
    hull_d_c, hull_d_p = m.hull_d_c, m.hull_d_p
    relax = gains.relax  # None: the hard laws; a Relaxation: the circles' switches smoothed (tuning)
    relevant = blocking_obstacles(params, world, vpm, s_arc, hull_d_c, hull_d_p, eta[:2], chi, relax=relax)
    # obstacles the path was re-planned round engage the VPM only as the last resort
    last_resort_c = ~m.planned_c | (hull_d_c < params.vpm_planned_clearance)
    relevant = (relevant[0] & last_resort_c if relax is None else jnp.where(last_resort_c, relevant[0], 0.0),
                relevant[1] & (~m.planned_p | (hull_d_p < params.vpm_planned_clearance)))
    half_b = 0.5 * ship.vessel.B  # and the VPM's course test (off at Table 8.2's values)
    polys = world.polygons if _has_polygons(world) else None
    course_c = (course_relevance(vpm, eta[:2], chi, half_b, world.circles) if relax is None
                else course_weight(vpm, eta[:2], chi, half_b, world.circles, relax))
    relevant = (relevant[0] & course_c if relax is None else relevant[0] * course_c,
                relevant[1] if polys is None else relevant[1] & course_relevance(vpm, eta[:2], chi, half_b, polys))
    hull_d = (hull_d_c, hull_d_p)
    a, vis = vpm_accel(vpm, eta[:2], chi, world.circles, w, polygons=polys, prefer=prefer, hull_d=hull_d, relevant=relevant,
                       relax=relax)
    if relax is not None:  # weights: the VPM's share of the command (soft "any"); masks at ½ for the rest
        share = soft_any(vis)
        vis = vis > 0.5
    # land, which the planner went round but the VPM's waypoint attraction does not know, repels
    # like an obstacle (6.5) from the hull point nearest to it (no rotor: land has no "other side")
    d_land, n_land = m.land_d, m.land_n
    a = a + obstacle_accel(vpm.A_o, jnp.maximum(d_land, 1e-3)[None], n_land[None, :])[0]
    # land straight ahead on the course: a virtual obstacle with a rotor towards the open side
    c_dir = jnp.stack([trig.cos(chi), trig.sin(chi)])
    bow = eta[:2] + 0.5 * ship.vessel.L * jnp.stack([trig.cos(eta[2]), trig.sin(eta[2])])
    t_hit = ray_to_land(world.land, bow, c_dir, params.probe_distance, 0.5 * ship.vessel.B)
    p_hit = bow + t_hit * c_dir
    perp = jnp.stack([-c_dir[1], c_dir[0]])  # to starboard of the course
    room_s, room_p = sample_sdf(world.land, jnp.stack([p_hit[0] + 200.0 * perp[0], p_hit[0] - 200.0 * perp[0]]),
                                jnp.stack([p_hit[1] + 200.0 * perp[1], p_hit[1] - 200.0 * perp[1]]))
    side = jnp.where(room_s >= room_p, 1.0, -1.0)
    ahead = t_hit < params.probe_distance
    d_hit = jnp.maximum(t_hit, 1.0)
    a_probe = obstacle_accel(vpm.A_o, d_hit[None], -c_dir[None, :])[0] + side * obstacle_accel(vpm.A_r, d_hit[None], perp[None, :])[0]
    a = a + jnp.where(ahead, a_probe, 0.0)
    K = world.circles.radii.shape[0]
    following = ~m.dp_on
    active = jnp.any(vis) & following
    w_max = yaw_rate_capability(params, nu[0])
    vpm_u = vpm.replace(omega_max=w_max, alpha_max=vpm.alpha_max * w_max / vpm.omega_max)
    r_prev = jnp.where(m.vpm_steps > 0, m.r_prev, nu[2])
    u_d, u_stop = speed_setpoint(params, path, s_arc, s_rem, nu[0])
    u_d = jnp.minimum(u_d, _obstacle_brake(params, world, eta, vis[:K], vis[K:]))
    if relax is None:
        r_vpm = yaw_rate_command(vpm_u, a, chi, U_g, r_prev, dt)
        r_vpm = jnp.where(active, r_vpm, 0.0)
        r_d = jnp.clip(jnp.where(active, r_vpm, r_los), -w_max, w_max)
        u_d = jnp.where(active, jnp.minimum(u_d, params.vpm_speed), u_d)
    else:
        # the blend of the VPM's command (6.23, 6.27) and the LOS command, rate-limited (6.28) in
        # proportion to the VPM's share: limiting the VPM's part alone against the blended previous
        # command would pin a partial share's command near zero (r = s·(r + α dt) has r ≈ 0)
        share = jnp.where(following, share, 0.0)
        r_blend = share * yaw_rate_command(vpm_u, a, chi, U_g, None, dt, relax=relax) + (1.0 - share) * r_los
        step = vpm_u.alpha_max * dt
        r_lim = soft_clip(r_blend, r_prev - step, r_prev + step, relax.clip * step)
        r_d = jnp.clip(r_blend + share * (r_lim - r_blend), -w_max, w_max)
        u_d = share * jnp.minimum(u_d, params.vpm_speed) + (1.0 - share) * u_d
    u_d = jnp.minimum(u_d, jnp.sqrt(params.brake_speed**2 + 2 * params.decel * jnp.maximum(d_land - params.land_margin, 0.0)))
    off = jnp.clip(jnp.abs(e) / params.offtrack_distance, 0.0, 1.0)
    u_d = jnp.minimum(u_d, params.cruise_speed - (params.cruise_speed - params.brake_speed) * off)
    return _finish(ship, world, params, x, m, t, dt, idx, e, chi_p, kappa, s_rem, u_stop, u_d, r_d, active, following, w_max,
                   None if relax is None else share)


def _finish(ship: Ship, world: MissionWorld, params: MissionParams, x: PlantState, m: MissionState, t, dt, idx, e, chi_p, kappa, s_rem,
            u_stop, u_d, r_d, active, following, w_max, share) -> Guidance:
    """The guidance's last part, whatever the avoidance: the SB-MPC against traffic, and the
    integral-LOS state (conditional integration: only on straight-ish legs and near the path, no
    wind-up in bends)."""
    eta, nu = x.eta, x.nu
    ilos = params.los_integral_time > 0
    ts = m.traffic
    if world.traffic is not None:
        r_d, u_d, ts = _traffic_control(ship, world, params, m, eta, nu, chi_p, t, following, active, r_d, u_d, w_max)
    integrate = following & ~active & ilos & (jnp.abs(e) < 100.0) & (jnp.abs(kappa) < 1.0 / 1500.0)
    e_int = jnp.where(integrate,
                      jnp.clip(m.e_int + e * dt / jnp.maximum(params.los_integral_time, 1e-3), -params.los_integral_limit,
                               params.los_integral_limit), m.e_int)
    return Guidance(idx, e, chi_p, kappa, s_rem, u_stop, u_d, r_d, active, e_int, ts, share)


def _thesis_guidance(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState, t, dt,
                     idx, e, chi_p, kappa, s_arc, s_end, s_rem, r_los) -> Guidance:
    """``MissionGains.avoidance = "thesis"``: the thesis's VPM as it stands
    (:func:`berthjax.avoidance.thesis_vpm_command` — the law the chapter-8 ``vpm-*`` scenarios fly,
    without their clustering, which was the thesis's proposed fix) over the mission's LOS, speed
    profile and yaw-rate capability; none of the harbour add-ons (hull distances, course over
    ground, land repulsion, bow ray, land-aware rotor, blocking test, obstacle brake, speed caps near
    land and off the path)."""
    path, vpm, nu = world.path, gains.vpm, x.nu
    s_w = jnp.minimum(s_arc + vpm.sensor_range, s_end)  # the waypoint one sensor range ahead (§6.6)
    w = jnp.stack(arc_interp(path, s_w, [path.points[:, 0], path.points[:, 1]]))
    polys = world.polygons if _has_polygons(world) else None
    r_vpm, seen = thesis_vpm_command(vpm, x, world.circles, polys, w, m.r_prev, dt, 0.5 * ship.vessel.B)
    following = ~m.dp_on
    active = seen & following
    w_max = yaw_rate_capability(params, nu[0])
    u_d, u_stop = speed_setpoint(params, path, s_arc, s_rem, nu[0])
    r_d = jnp.clip(jnp.where(active, jnp.clip(r_vpm, -vpm.omega_max, vpm.omega_max), r_los), -w_max, w_max)
    return _finish(ship, world, params, x, m, t, dt, idx, e, chi_p, kappa, s_rem, u_stop, u_d, r_d, active, following, w_max, None)


MPC_COURSE_GAIN = 0.01
"""1/s: course error → yaw-rate command while the gradient MPC steers (the SB-MPC's
:data:`berthjax.encounter.COURSE_GAIN`: 15° of error saturates ω_max at 4 m/s)."""


def _mpc_guidance(ship: Ship, world: MissionWorld, gains: MissionGains, params: MissionParams, x: PlantState, m: MissionState, t, dt,
                  idx, e, chi_p, kappa, s_arc, s_rem, r_los, delta) -> Guidance:
    """``MissionGains.avoidance = "gmpc"``: the gradient MPC's held decision (:attr:`MissionState.mpc`,
    :mod:`berthjax.gradient_mpc`) over the mission's LOS.  While the MPC is in command the course
    over ground is steered to the LOS course plus its offset, χ_cmd = χ_p − atan(e/Δ) + δ (the law
    its prediction flies), by r_d = clip(k_χ·wrap(χ_cmd − χ), ±ω(u)), χ = ψ + f·β with f fading from
    1 at 1 m/s to 0 at 0.3 m/s (towards rest the heading stands in for the course over ground, which
    is then the direction of a few cm/s of drift), and the speed set-point is at most its factor times the cruise speed;
    otherwise the LOS command (5.1–5.3) and the speed profile as with no obstacle.  The land speed
    cap applies throughout; the off-track cap only while the MPC is not in command (its detours are
    chosen with their speed)."""
    from .traffic import COG_FULL_SPEED, COG_MIN_SPEED

    eta, nu = x.eta, x.nu
    cmd = m.mpc
    following = ~m.dp_on
    active = cmd.active & following
    w_max = yaw_rate_capability(params, nu[0])
    # the course over ground under way; towards rest (where the COG is the direction of a few cm/s
    # of drift) the heading: a ship slowed by the MPC still turns to its course command
    under_way = jnp.clip((nu[0] - COG_MIN_SPEED) / (COG_FULL_SPEED - COG_MIN_SPEED), 0.0, 1.0)
    chi = eta[2] + under_way * trig.atan2(nu[1], jnp.maximum(nu[0], 0.0) + 1e-3)
    chi_cmd = chi_p - jnp.arctan(e / delta) + cmd.offset
    r_c = jnp.clip(MPC_COURSE_GAIN * wrap_angle(chi_cmd - chi), -w_max, w_max)
    r_d = jnp.clip(jnp.where(active, r_c, r_los), -w_max, w_max)
    u_d, u_stop = speed_setpoint(params, world.path, s_arc, s_rem, nu[0])
    off = jnp.clip(jnp.abs(e) / params.offtrack_distance, 0.0, 1.0)
    u_d = jnp.where(active, jnp.minimum(u_d, cmd.factor * params.cruise_speed),
                    jnp.minimum(u_d, params.cruise_speed - (params.cruise_speed - params.brake_speed) * off))
    u_d = jnp.minimum(u_d, jnp.sqrt(params.brake_speed**2 + 2 * params.decel * jnp.maximum(m.land_d - params.land_margin, 0.0)))
    return _finish(ship, world, params, x, m, t, dt, idx, e, chi_p, kappa, s_rem, u_stop, u_d, r_d, active, following, w_max, None)
