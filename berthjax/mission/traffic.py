"""Traffic in the transit and approach phases: the SB-MPC (berthjax.sbmpc) against other ships, with
a grounding cost from the land field, and the hull-to-hull clearance to them."""

from __future__ import annotations


import jax
import jax.numpy as jnp

from .. import trig
from .._xp import wrap_angle
from ..geometry import hull_polygon_clearance
from ..land import sample_sdf
from ..simulate import Ship
from ..traffic import Targets, cpa
from .types import MissionParams, MissionState, MissionWorld, TrafficState
from .parts import named

# the step's parts, each in its own jax.named_scope (berthjax.mission.parts, for the bench's profile)
sample_sdf = named(sample_sdf)


TRAFFIC_DECIDE_EVERY = 50  # steps between SB-MPC decisions (5 s at dt = 0.1 s)


COG_MIN_SPEED, COG_FULL_SPEED = 0.3, 1.0
"""Surge speeds (m/s) between which the traffic course law fades in: no course command below the
first (r_d = 0, the heading held as the mission's own stop holds it), all of it from the second."""


LAND_COST = 20.0  # SB-MPC hazard of a behaviour predicted to bring the hull near land (at t_ref; falls as (t_ref/t)^p)


def _traffic_positions(tg: Targets, t):
    return tg.replace(position=tg.position + t * tg.velocity())


@named
def _traffic_control(ship: Ship, world: MissionWorld, params: "MissionParams", m: "MissionState", eta, nu, chi_p, t, following,
                     vpm_active, r_d, u_d, w_max):
    """Traffic in the transit and approach phases: the encounter loop's SB-MPC
    (:mod:`berthjax.encounter`) takes the yaw-rate and speed commands while it is engaged with a
    target and the VPM is not acting on a static obstacle (the nearer danger); its predictions
    start from the mission's speed set-point and it also scores grounding on the land field.  Returns
    (r_d, u_d, new TrafficState)."""
    from ..colregs import SAFE, ColregsParams, classify, give_way
    from ..encounter import COURSE_GAIN, PAST_AND_CLEAR_M
    from ..sbmpc import SBMPCParams, select_behaviour

    ts = m.traffic
    tg = _traffic_positions(world.traffic, t)
    L = ship.vessel.L
    cp = ColregsParams.default(L)
    sb = SBMPCParams.default(L, params.traffic_omega_max)
    v_own = jnp.stack([trig.cos(eta[2]) * nu[0] - trig.sin(eta[2]) * nu[1], trig.sin(eta[2]) * nu[0] + trig.cos(eta[2]) * nu[1]])
    chi = trig.atan2(v_own[1], v_own[0] + 1e-9)
    U = jnp.sqrt(jnp.sum(v_own**2) + 1e-12)
    t_cpa, d_cpa, rng = cpa(tg, eta[:2], v_own)
    code = classify(cp, eta[:2], chi, U, tg.position, tg.course, tg.speed, t_cpa, d_cpa)
    act = give_way(cp, code, t_cpa, d_cpa) & tg.mask
    past = (t_cpa <= 0.0) & (rng > PAST_AND_CLEAR_M)
    engaged = (ts.engaged | act) & ~past & tg.mask & following
    on = jnp.any(engaged) & ~vpm_active
    half_l = 0.5 * L

    def grounding(pos, tt):  # land (which the SB-MPC's targets do not include) within half a ship length + 50 m
        d = sample_sdf(world.land, pos[..., 0], pos[..., 1])
        hit = jax.nn.sigmoid((half_l + 50.0 - d) / 20.0)
        return LAND_COST * jnp.max(hit * (sb.t_ref / tt[None, :]) ** sb.p, axis=1)

    def choose(_):
        off, fac, _h = select_behaviour(sb, eta[:2], chi, U, chi_p, u_d, tg.position, tg.velocity(), tg.mask,
                                        ((code != SAFE) | engaged) & tg.mask, ts.offset, ts.factor, chi_p, extra_cost=grounding)
        return jnp.where(on, off, 0.0).astype(ts.offset.dtype), jnp.where(on, fac, 1.0).astype(ts.factor.dtype)

    # the 27 predicted behaviours only at decision steps (a real branch for one mission; vmapped it evaluates both)
    decide = (m.k % TRAFFIC_DECIDE_EVERY) < params.guidance_every  # the tick whose hold spans the decision step
    off, fac = jax.lax.cond(decide, choose, lambda _: (ts.offset, ts.factor), None)
    # the course law steers the course over ground, which exists only under way: below
    # COG_FULL_SPEED it fades out to holding the yaw rate at zero (at a standstill the COG is the
    # direction of a few cm/s of drift, or of the hull going astern after braking, and the law spun
    # the waiting ship: port-ferry turned 60° at 0.43°/s while stopped for the ferry, then swung
    # 220 m off its path turning back)
    under_way = jnp.clip((nu[0] - COG_MIN_SPEED) / (COG_FULL_SPEED - COG_MIN_SPEED), 0.0, 1.0)
    r_c = under_way * jnp.clip(COURSE_GAIN * wrap_angle(chi_p + off - chi), -w_max, w_max)
    r_d = jnp.where(on, r_c, r_d)
    u_d = jnp.where(on, jnp.minimum(u_d, fac * params.cruise_speed), u_d)
    return r_d, u_d, TrafficState(off, fac, engaged, ts.min_cpa)


def traffic_clearance(ship: Ship, world: MissionWorld, eta, t):
    """Smallest hull-to-hull clearance (m) between the own hull at η and the traffic at time t."""
    from ..traffic import poa_polygons

    tg = _traffic_positions(world.traffic, t)
    hulls = poa_polygons(tg, jnp.zeros_like(tg.speed), 0.0, 0.0)
    return jnp.min(jnp.where(tg.mask, hull_polygon_clearance(eta, ship.vessel.L, ship.vessel.B, hulls), jnp.inf))
