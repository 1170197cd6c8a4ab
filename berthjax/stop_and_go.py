"""Stop-and-go, the host's side (:mod:`berthjax.replan`): a ship paused and held by DP plans again
from where it stands and goes on where the predictive check (:mod:`berthjax.lookahead`) flies its
new route clear — slowed, on a route with more room off the land, or at speed — or first turns on
the spot onto that route (``ReplanOptions.turn_on_spot_deg``), or first steps off from what it is
held too close to (``ReplanOptions.step_off_m``); else it waits, and stops for good after
``ReplanOptions.wait_s``."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import mission as M
from ._xp import wrap_angle
from .lookahead import host, rollout
from .reroute import is_astern, obstacle_centre, replan_route, route_path, sensed_field

__all__ = ["resume", "lift_caps", "route_course", "route_off_land"]


def route_course(points: np.ndarray, ahead_m: float) -> float:
    """The course (rad, from north) from a route's first point (points (M, 2) [north, east] m) to
    its first point at least ``ahead_m`` away (else its last): where the route leaves, past the
    smoothing of its first bend."""
    pts = np.asarray(points, float)
    d = np.hypot(pts[:, 0] - pts[0, 0], pts[:, 1] - pts[0, 1])
    far = np.flatnonzero(d >= ahead_m)
    j = int(far[0]) if len(far) else len(pts) - 1
    return math.atan2(pts[j, 1] - pts[0, 1], pts[j, 0] - pts[0, 0])


def route_off_land(harbour, planner, fld, eta, goal, options) -> tuple[np.ndarray, float] | None:
    """A paused ship's route from pose η (at rest) round the sensed field ``fld`` to ``goal``, planned
    with the planner's land margin widened by the first of ``options.resume_land_margin_m`` that
    leaves one: (route (M, 2) [north, east] m, the margin added, m), or None."""
    for extra in options.resume_land_margin_m:
        wide = dataclasses.replace(planner, safety_margin=planner.safety_margin + extra)
        route = replan_route(harbour, wide, fld, eta, 0.0, goal, options)
        if route is not None:
            return route, extra
    return None


def away_from_nearest(eta, L: float, land_d: float, land_n, d_c, c_cen, d_p=(), p_cen=()) -> np.ndarray:
    """The unit direction (north, east) straight away from whatever the hull at pose η (hull length
    ``L`` m) is nearest to: land (clearance ``land_d`` m, outward normal ``land_n``), a circle k
    (clearance ``d_c[k]``, centre ``c_cen[k]``) or a polygon j (``d_p[j]``, centre ``p_cen[j]``) —
    from the obstacle's centre to the nearest point of the hull's centre line (inf clearances:
    ignored)."""
    d = [float(land_d)] + [float(v) for v in d_c] + [float(v) for v in d_p]
    k = int(np.argmin(d))
    if k == 0:
        u = np.asarray(land_n, float)
    else:
        q = np.asarray((list(c_cen) + list(p_cen))[k - 1], float)
        h = np.array([math.cos(float(eta[2])), math.sin(float(eta[2]))])
        p = np.asarray(eta[:2], float)
        u = p + np.clip(np.dot(q - p, h), -0.5 * L, 0.5 * L) * h - q
    n = float(np.hypot(*u))
    return u / n if n > 0 else np.array([math.cos(float(eta[2]) + math.pi), math.sin(float(eta[2]) + math.pi)])


def resume(ship, world, gains, params, x, m, rep, held, paused, slowed, paths, routes, replans, reasons, known_c, known_p, c, p, has_p,
           K, harbour, planner, goal, eta, options, seg, dt, ideal, axes, block, mesh, n_pts, sigma, spacing, done, turning=None,
           turned=None, stop_reason_text=None, stepped=None, p_cen=None):
    """Stop-and-go: missions paused and now held by DP plan again from where they stand, and go
    on — slowed — if the new route flies clear in the predictive check (else one planned farther
    off the land by the first of ``options.resume_land_margin_m`` that leaves a route, slowed, then
    at speed; else the first at speed); with ``options.turn_on_spot_deg``, one whose route is not safe yet and leaves more than
    that off its heading turns on the spot onto it first, where the check predicts the turn safe
    (``turning`` and ``turned`` are the host's records of that, updated here); with
    ``options.step_off_m``, one held closer than ``options.safe_clearance`` to something and with no
    safe way on steps off from it first (:func:`away_from_nearest`; ``stepped`` is the host's record,
    ``p_cen`` the polygons' centres (N, P, 2)); a mission with no
    route left, or still without a safe one after ``options.wait_s``, stops for good, with
    ``stop_reason_text(reason, obstacle, n_circles)``'s reason (:func:`berthjax.replan.stop_reason_text`)."""
    turning = {} if turning is None else turning
    turned = set() if turned is None else turned
    stepped = set() if stepped is None else stepped
    mh = jax.tree_util.tree_map(np.asarray, m)
    stop, reason, obst = np.array(mh.stop), np.array(mh.stop_reason), np.array(mh.stop_obstacle)
    hold = np.array(mh.hold)
    dp_on, idx, e_int, integ, dwell = np.array(mh.dp_on), np.array(mh.idx), np.array(mh.e_int), np.array(mh.integ), np.array(mh.dwell)
    planned_c, planned_p, u_cap = np.array(mh.planned_c), np.array(mh.planned_p), np.array(mh.u_cap)
    decided, flds = {}, {}
    for i in held:
        fld = flds[i] = sensed_field(c.centres[i], c.radii[i], known_c[i] & c.mask[i],
                     p.vertices[i] if has_p else [], p.vmask[i] if has_p else [], known_p[i] & p.mask[i] if has_p else [])
        route = replan_route(harbour, planner, fld, eta[i], 0.0, goal, options)
        k = paused[i][0]
        if route is None:
            reason[i] = M.STOP_BLOCKED if k >= 0 else M.STOP_TRAFFIC
            reasons[i] = stop_reason_text(reason[i], k, K)
            del paused[i]
        else:
            decided[i] = (route_path(route, n_pts, sigma, spacing), k)
    if decided:
        # a ship held closer than safe_clearance to something may leave it as long as it gets no closer (less 5 m)
        d_c = np.where(c.mask, np.asarray(mh.hull_d_c), np.inf)
        now = np.minimum(np.asarray(mh.land_d), np.min(d_c, axis=-1))
        if has_p:
            now = np.minimum(now, np.min(np.where(p.mask, np.asarray(mh.hull_d_p), np.inf), axis=-1))
        need = {i: min(0.0, float(now[i]) - options.safe_clearance - 5.0) for i in decided}
        clr = rollout(ship, world, gains, params, x, m, rep, list(decided), decided, "resume", known_c, known_p, has_p, options, seg, dt,
                       ideal, axes, block, mesh)
        ok = {i for i in decided if clr[i] >= need[i]}
        fast: set = set()
        # not safe slowed: a route with more room off the land (A* keeps only the ship's centre the
        # planner's margin off it; a 294 m hull turning alongside a pier swings its stern towards it,
        # and sweeps wider still in a crosswind), slowed; then that route or the first at speed (more
        # steerage against the wind and current).  The first of the margins that leaves a route: a
        # ship paused in a narrow passage may have room for 40 m more and not for 60
        wide = {}
        for i in [i for i in decided if i not in ok]:
            found = route_off_land(harbour, planner, flds[i], eta[i], goal, options)
            if found is not None:
                wide[i] = (route_path(found[0], n_pts, sigma, spacing), decided[i][1])
        for cand, mode in ((wide, "resume"), (wide, "resume-speed"), (decided, "resume-speed")):
            ids = [i for i in cand if i not in ok]
            if not ids:
                continue
            sc = rollout(ship, world, gains, params, x, m, rep, ids, cand, mode, known_c, known_p, has_p, options, seg, dt, ideal, axes,
                         block, mesh)
            for i in ids:
                if sc[i] >= need[i]:
                    ok.add(i)
                    decided[i] = cand[i]
                    if mode == "resume-speed":
                        fast.add(i)
        turn: dict = {}  # not safe to go from here: turn on the spot onto the route first, once per pause
        if options.turn_on_spot_deg is not None:
            for i, (pth, k) in decided.items():
                if i in ok or i in turned:
                    continue
                psi_r = route_course(np.asarray(pth.points)[: int(pth.n_valid)], 0.5 * float(ship.vessel.L))
                d_psi = float(wrap_angle(psi_r - float(eta[i, 2])))
                if abs(d_psi) > math.radians(options.turn_on_spot_deg):
                    turn[i] = np.array([hold[i, 0], hold[i, 1], float(hold[i, 2]) + d_psi])
            if turn:
                sc = rollout(ship, world, gains, params, x, m, rep, list(turn), {i: (None, decided[i][1]) for i in turn}, "turn", known_c,
                             known_p, has_p, options, seg, dt, ideal, axes, block, mesh, new_path=False, hold_at=turn)
                for i in list(turn):
                    turned.add(i)
                    if sc[i] >= need[i]:
                        hold[i] = turn[i]
                        turning[i] = (turn[i], done, False)
                    else:  # the turn itself would sweep the hull too close: wait where it is
                        del turn[i]
        if options.step_off_m is not None:  # held too close to something, and no safe way on: step off from it first, once per pause
            L = float(ship.vessel.L)
            lands, land_n = np.asarray(mh.land_d), np.asarray(mh.land_n)
            for i in decided:
                if i in ok or i in turn or i in stepped or not now[i] < options.safe_clearance:
                    continue
                kc = known_c[i] & c.mask[i]
                kp = (known_p[i] & p.mask[i]) if has_p else np.zeros(0, bool)
                u = away_from_nearest(eta[i], L, lands[i], land_n[i], np.where(kc, d_c[i], np.inf), c.centres[i],
                                      np.where(kp, np.asarray(mh.hull_d_p)[i], np.inf) if has_p else (), p_cen[i] if has_p else ())
                turn[i] = np.array([hold[i, 0] + options.step_off_m * u[0], hold[i, 1] + options.step_off_m * u[1], hold[i, 2]])
            steps = [i for i in turn if i not in turning]
            if steps:
                sc = rollout(ship, world, gains, params, x, m, rep, steps, {i: (None, decided[i][1]) for i in steps}, "turn", known_c,
                             known_p, has_p, options, seg, dt, ideal, axes, block, mesh, new_path=False, hold_at={i: turn[i] for i in steps})
                for i in steps:
                    stepped.add(i)
                    if sc[i] >= need[i]:
                        hold[i] = turn[i]
                        turning[i] = (turn[i], done, True)
                    else:  # the move itself would come closer still: wait where it is
                        del turn[i]
        for i, (pth, k) in decided.items():
            if i in turn:
                continue
            if i in ok:
                turned.discard(i)
                stepped.discard(i)
                paths[i] = pth
                routes[i] = np.asarray(pth.points)[: int(pth.n_valid)]
                stop[i], reason[i], obst[i], dp_on[i] = False, M.STOP_NONE, -1, False
                idx[i], e_int[i], integ[i], dwell[i] = 0, 0.0, 0.0, 0.0
                planned_c[i] = known_c[i] & c.mask[i]
                if has_p:
                    planned_p[i] = known_p[i] & p.mask[i]
                if i in fast:
                    u_cap[i] = np.inf
                else:
                    u_cap[i] = options.slow_speed
                    slowed[i] = k
                replans[i] += 1
                del paused[i]
            elif (done - paused[i][1]) * dt >= options.wait_s:
                reason[i] = M.STOP_UNSAFE if k >= 0 else M.STOP_TRAFFIC
                reasons[i] = stop_reason_text(reason[i], k, K)
                del paused[i]
    return m.replace(stop=jnp.asarray(stop), stop_reason=jnp.asarray(reason, jnp.int32), stop_obstacle=jnp.asarray(obst, jnp.int32),
                     dp_on=jnp.asarray(dp_on), hold=jnp.asarray(hold, m.hold.dtype), idx=jnp.asarray(idx, jnp.int32),
                     e_int=jnp.asarray(e_int, m.e_int.dtype),
                     integ=jnp.asarray(integ, m.integ.dtype), dwell=jnp.asarray(dwell, m.dwell.dtype), planned_c=jnp.asarray(planned_c),
                     planned_p=jnp.asarray(planned_p), u_cap=jnp.asarray(u_cap, m.u_cap.dtype))


def lift_caps(ship, world, gains, params, x, m, rep, slowed, last_lift, eta, c, p, K, p_cen, known_c, known_p, has_p, options, seg, dt,
              ideal, axes, block, mesh, done, eligible=None):
    """The speed cap of a ship slowed for obstacle k (``slowed`` {mission: k}, updated here) goes once
    k is more than half a hull length astern and the predictive check flies the rest of its route
    from here at speed clear (``"lift"``; the route was checked slowed only, and another obstacle
    may lie ahead) — tried at most once per ``options.lift_every_s`` (``last_lift``, steps done at
    each mission's last try, updated here), for the missions ``eligible`` (a boolean array; None:
    all).  Returns (the mission state with those caps lifted, the missions lifted)."""
    L2 = 0.5 * float(ship.vessel.L)
    lift = [i for i, k in slowed.items() if (eligible is None or eligible[i])
            and is_astern(eta[i], obstacle_centre(k, c, p, i, K, p_cen), L2) and (done - last_lift[i]) * dt >= options.lift_every_s]
    if not lift:
        return m, []
    last_lift[lift] = done
    sc = rollout(ship, world, gains, params, x, m, rep, lift, {i: (None, -1) for i in lift}, "lift", known_c, known_p, has_p, options,
                 seg, dt, ideal, axes, block, mesh, new_path=False)
    lift = [i for i in lift if sc[i] >= 0.0]
    if lift:
        cap = np.array(host(m.u_cap))
        for i in lift:
            cap[i] = np.inf
            del slowed[i]
        m = m.replace(u_cap=jnp.asarray(cap, m.u_cap.dtype))
    return m, lift
