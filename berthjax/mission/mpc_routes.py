"""The gradient MPC's hand-overs to checked A* routes (:class:`~berthjax.mission.mpc.MPCOptions`'s
``replan_after_s``, ``check_handback`` and ``plan_first``; all off by default), the host's side of
:func:`berthjax.mission.mpc.run_batch` between two decisions.

The MPC's decision is local: a 30 s schedule that knows neither the chart nor the closed loop
ahead.  The re-planner (:mod:`berthjax.replan`) knows both: A* on the harbour map with every
obstacle sensed so far burnt in (:func:`berthjax.reroute.replan_route`), each route flown ahead in
the mission's closed loop (:func:`berthjax.lookahead.rollout`: the LOS flying it, on the nominal
model against what was sensed).  :class:`Routes` hands the MPC's three kinds of moment to it.

**Re-planning a pause** (``replan_after_s``).  Paused, the MPC waits for a way its schedule can
see, and a pause of ``PAUSE_S`` ends the mission ``stopped`` on fields where a way round exists.
With the option, a pause that has lasted ``replan_after_s``, held by DP, goes to the re-planner's
stop-and-go (:func:`berthjax.stop_and_go.resume`, the function :mod:`berthjax.replan` flies): A*
from the hold, the route checked ahead slowed, then one planned farther off the land, then at speed;
the first that keeps the hull ``safe_clearance`` off everything becomes that mission's path (the
batch's path is a per-mission leaf while routes are on), the projection and the integral LOS
restart on it, the MPC's warm start goes back to the nominal schedule, and the mission goes on.
No safe route: tried again every decision until the pause's ``PAUSE_S``; no route at all: the
mission's stop at once.

**A checked hand-back** (``check_handback``).  The MPC hands back when its obstacles fall
``RELEASE`` clear, and the LOS then turns the ship back to its path — across whatever the planned
path did not know about, the hull's swing included (a stern swinging into a pier's end).  With
the option, every hand-back is flown ahead first, the LOS on the present path (``"keep"``);
predicted to touch anything (a hull clearance below 0 — not below ``safe_clearance``: the check
does not fly the MPC, which takes up an obstacle again as it nears it; measured, the stricter test
also re-routes ships that pass), :meth:`Routes.route_round` plans a route round what was sensed
from where the ship is, flown ahead at speed, then slowed; the first that keeps the hull
``safe_clearance`` off everything is taken (else the LOS as before).

**A route first** (``plan_first``).  When the MPC engages for a sensed obstacle (not for traffic,
not as the last resort), :meth:`Routes.route_round` is tried first (with the re-planner's lead-in
on the present heading and speed); the first route that flies clear becomes the path and the MPC
stands down.  No route that flies clear: the MPC flies as it decided.  The MPC then takes what a
checked route cannot: obstacles met too late for one, traffic, and the last resort.

**Routes the MPC leaves alone.**  An obstacle a re-planned route goes round (any of the three ways)
was checked with the LOS flying that route, so it engages the MPC only as the last resort — within
``MissionParams.vpm_planned_clearance`` of the hull, as it engages the VPM
(:mod:`berthjax.mission.guidance`; the rule is in :func:`berthjax.mission.mpc.decide`);
:meth:`Routes.mark` sets the masks.  A slowed route's speed cap goes once its obstacle is astern and
the rest flies clear at speed (:meth:`Routes.lift`, :func:`berthjax.stop_and_go.lift_caps`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..lookahead import rollout
from ..reroute import replan_route, route_path, route_shape, sensed_field, stack_paths
from ..stop_and_go import lift_caps, resume as stop_and_go
from .batch import BLOCK, WORLD_AXES
from .types import STOP_BLOCKED, STOP_NONE, STOP_PAUSE, STOP_REASONS, _has_polygons

__all__ = ["Stops", "Pauses", "Routes", "sensed_distances"]


@dataclass
class Stops:
    """The host's copy (numpy) of a batch's stop fields of :class:`~berthjax.mission.types.MissionState`,
    edited between two decisions and written back with :meth:`into`: ``stop``, ``reason``
    (``stop_reason``), ``obst`` (``stop_obstacle``), ``hold`` (the DP hold pose), ``dp_on``,
    ``integ`` and ``dwell`` (the DP integral and the berth dwell)."""

    stop: np.ndarray
    reason: np.ndarray
    obst: np.ndarray
    hold: np.ndarray
    dp_on: np.ndarray
    integ: np.ndarray
    dwell: np.ndarray

    @classmethod
    def of(cls, mh) -> "Stops":
        """Copies of the host-side mission state ``mh``'s stop fields."""
        return cls(np.asarray(mh.stop, bool).copy(), np.asarray(mh.stop_reason).copy(), np.asarray(mh.stop_obstacle).copy(),
                   np.asarray(mh.hold).copy(), np.asarray(mh.dp_on, bool).copy(), np.asarray(mh.integ).copy(),
                   np.asarray(mh.dwell).copy())

    def into(self, m):
        """The mission state ``m`` with these fields."""
        return m.replace(stop=jnp.asarray(self.stop), stop_reason=jnp.asarray(self.reason), stop_obstacle=jnp.asarray(self.obst),
                         hold=jnp.asarray(self.hold, m.hold.dtype), dp_on=jnp.asarray(self.dp_on),
                         integ=jnp.asarray(self.integ, m.integ.dtype), dwell=jnp.asarray(self.dwell, m.dwell.dtype))


def sensed_distances(c, known_c, i: int, eta) -> np.ndarray:
    """(K,) the distance (m) from ship ``i``'s position (``eta`` (N, 3)) to the edge of each circle of
    the host-side circles ``c`` that it has sensed (``known_c`` (N, K)); inf for the others."""
    return np.where(known_c[i] & np.asarray(c.mask[i]), np.hypot(*(np.asarray(c.centres[i]) - eta[i, :2]).T) - np.asarray(c.radii[i]),
                    np.inf)


@dataclass
class Pauses:
    """A batch's pauses under the MPC (:mod:`berthjax.mission.mpc`, "Pause and stop"): ``began``
    {mission: steps done when its pause began}, and the :class:`~berthjax.mission.mpc.MPCLog` the
    resumes and stops are counted in."""

    log: object
    began: dict = dataclasses.field(default_factory=dict)

    def begin(self, st: Stops, i: int, known_c, c, eta, done: int) -> None:
        """Mission ``i`` pauses: DP holds it where it is (``eta[i]``), its stop's obstacle the nearest
        sensed one (−1: none)."""
        d = sensed_distances(c, known_c, i, eta)
        st.stop[i], st.reason[i], st.obst[i], st.hold[i] = True, STOP_PAUSE, int(np.argmin(d)) if np.isfinite(d).any() else -1, eta[i]
        self.began[i] = done
        self.log.stops[i] += 1

    def resume(self, st: Stops, i: int) -> None:
        """Mission ``i`` goes on from its pause: path following again, DP off."""
        st.stop[i], st.reason[i], st.obst[i], st.dp_on[i], st.integ[i], st.dwell[i] = False, STOP_NONE, -1, False, 0.0, 0.0
        self.log.resumes[i] += 1
        del self.began[i]

    def end(self, st: Stops, i: int) -> None:
        """Mission ``i``'s pause is the mission's stop: "passage blocked by obstacle k" (its nearest sensed one)."""
        st.reason[i] = STOP_BLOCKED
        self.log.reasons[i] = STOP_REASONS[STOP_BLOCKED].format(k=int(st.obst[i]))
        del self.began[i]


class Routes:
    """The A* routes a batch flown by the gradient MPC is handed to (module docstring), and the
    host's state they need between decisions: each mission's path (``paths``), the missions flying
    a slowed route and the obstacle it was slowed for (``slowed``), the steps done at each
    mission's last try to lift that cap (``last_lift``).

    ``replan``: (harbour map, goal (north, east) m, planner options); ``options`` the
    :class:`~berthjax.mission.mpc.MPCOptions`; ``world`` the batch's world (its one shared path is
    the first of every mission's); ``seg`` the decision period (steps), ``dt`` (s); ``ideal``,
    ``block``, ``mesh`` as :func:`berthjax.mission.simulate_batch`."""

    def __init__(self, ship, gains, params, replan, options, world, n: int, seg: int, dt: float, ideal: bool, block, mesh):
        from ..replan import ReplanOptions

        self.ship, self.gains, self.params, self.options = ship, gains, params, options
        self.harbour, self.goal, self.planner = replan
        self.n_pts, self.sigma, self.spacing = route_shape(world.path, self.harbour)
        self.paths = [world.path] * n
        # the re-planner's check, as it flies it; a pause is the MPC's (PAUSE_S), not its wait
        self.ropts = dataclasses.replace(options.route_check or ReplanOptions(), wait_s=np.inf, step_off_m=None, turn_on_spot_deg=None)
        self.slowed: dict = {}
        self.last_lift = np.full(n, -10**9)
        self.seg, self.dt, self.ideal, self.mesh = seg, dt, ideal, mesh
        self.block = BLOCK if block is None else block
        self.axes = (None, WORLD_AXES.replace(path=0), None, None)
        self.has_p = _has_polygons(world)
        self.K = world.circles.mask.shape[-1]
        self.c = jax.device_get(world.circles)
        self.pg = jax.device_get(world.polygons) if self.has_p else None

    def world(self, world):
        """``world`` with every mission's present path (a per-mission leaf)."""
        return world.replace(path=stack_paths(self.paths))

    def _tail(self, known_c, known_p):
        return (known_c, known_p, self.has_p, self.ropts, self.seg, self.dt, self.ideal, self.axes, self.block, self.mesh)

    def route_round(self, chk, ids, x, m, known_c, known_p, eta):
        """A* from where each ship of ``ids`` is (with the re-planner's lead-in on its heading and
        speed) round what it has sensed, flown ahead at speed, then slowed; the first that keeps
        the hull ``safe_clearance`` off everything becomes its path (a slowed one caps its speed
        and is remembered in ``slowed``).  ``chk``: (ship, world, gains, params, x, m, rep) the
        check flies from.  Returns (``m`` with the speed caps, the missions given a route (int array))."""
        c, pg, has_p = self.c, self.pg, self.has_p
        decided: dict = {}
        u = np.asarray(jax.device_get(x.nu))[:, 0]
        for i in ids:
            fld = sensed_field(np.asarray(c.centres[i]), np.asarray(c.radii[i]), known_c[i] & np.asarray(c.mask[i]),
                               np.asarray(pg.vertices[i]) if has_p else [], np.asarray(pg.vmask[i]) if has_p else [],
                               known_p[i] & np.asarray(pg.mask[i]) if has_p else [])
            route = replan_route(self.harbour, self.planner, fld, eta[i], float(u[i]), self.goal, self.ropts)
            if route is not None:
                decided[i] = (route_path(route, self.n_pts, self.sigma, self.spacing), int(np.argmin(sensed_distances(c, known_c, i, eta))))
        pending, taken = list(decided), []
        u_cap = np.array(jax.device_get(m.u_cap))
        for mode in ("route", "slow"):
            if not pending:
                break
            sc = rollout(*chk, pending, decided, mode, *self._tail(known_c, known_p))
            for i in [i for i in pending if sc[i] >= 0.0]:
                self.paths[i] = decided[i][0]
                taken.append(i)
                if mode == "slow":
                    u_cap[i] = self.ropts.slow_speed
                    self.slowed[i] = decided[i][1]
            pending = [i for i in pending if i not in taken]
        return m.replace(u_cap=jnp.asarray(u_cap, m.u_cap.dtype)), np.asarray(taken, int)

    def hand_over(self, x, m, rep, world, cmd, st: Stops, pauses: Pauses, due, back, first, known_c, known_p, eta, done: int):
        """One decision's hand-overs (module docstring): the pauses ``due`` (lasted ``replan_after_s``)
        that DP holds go to the re-planner's stop-and-go; the hand-backs ``back`` are flown ahead,
        and those predicted to touch get a route round what was sensed; the engagements ``first``
        get one first, where one flies clear.  ``cmd`` the decision's :class:`MPCCommand` (host),
        ``st`` its stop fields (edited here: a pause with a route resumes, one with no route at all
        ends), ``eta`` (N, 3) the ships' poses.  Returns (``m`` with the new routes' speed caps and,
        for resumed pauses, projection and integral LOS, the missions given a route (list), and
        per kind those missions: {"replans", "handbacks", "planned_first"}) and the hand-backs
        checked (count)."""
        n = len(st.stop)
        speed = np.hypot(*np.asarray(jax.device_get(x.nu))[:, :2].T)
        held = [i for i in due if st.dp_on[i] and speed[i] < self.ropts.resume_speed]
        kinds = {"replans": [], "handbacks": np.zeros(0, int), "planned_first": np.zeros(0, int)}
        rerouted: list = []
        if not (held or back or first):
            return m, rerouted, kinds, 0
        cmd_in = cmd.replace(active=np.where(np.isin(np.arange(n), held + first), False, np.asarray(cmd.active)))
        mm = st.into(m.replace(mpc=jax.tree_util.tree_map(jnp.asarray, cmd_in)))
        chk = (self.ship, world, self.gains, self.params, x, mm, rep)
        if held:  # a pause handed to the re-planner: plan from the hold, checked ahead
            from ..replan import stop_reason_text

            rp = {i: (int(st.obst[i]), pauses.began[i]) for i in held}
            reasons_r, replans_r = [""] * n, np.zeros(n, int)
            mm = stop_and_go(*chk, held, rp, self.slowed, self.paths, [None] * n, replans_r, reasons_r, known_c, known_p, self.c, self.pg,
                             self.has_p, self.K, self.harbour, self.planner, self.goal, eta, self.ropts, self.seg, self.dt, self.ideal,
                             self.axes, self.block, self.mesh, self.n_pts, self.sigma, self.spacing, done, stop_reason_text=stop_reason_text)
            for i in held:
                if replans_r[i]:  # a route that flies clear: on along it from the hold
                    rerouted.append(i)
                    kinds["replans"].append(i)
                    pauses.resume(st, i)
                elif i not in rp:  # no route at all on the sensed map: the mission's stop
                    pauses.end(st, i)
            m = m.replace(idx=mm.idx, e_int=mm.e_int, u_cap=mm.u_cap)
            chk = (self.ship, self.world(world), self.gains, self.params, x, st.into(mm), rep)
        checks = 0
        if back:  # the MPC hands back: the LOS's way back flown ahead; predicted to touch, a route round what was sensed
            sc = rollout(*chk, back, {i: (None, -1) for i in back}, "keep", *self._tail(known_c, known_p), new_path=False)
            bad = [i for i in back if sc[i] < -self.ropts.safe_clearance]  # predicted to touch
            checks = len(back)
            m, kinds["handbacks"] = self.route_round(chk, bad, x, m, known_c, known_p, eta)
            rerouted.extend(kinds["handbacks"].tolist())
        if first:  # the MPC engages for an obstacle: a route round what was sensed first, where one flies clear
            m, kinds["planned_first"] = self.route_round(chk, first, x, m, known_c, known_p, eta)
            rerouted.extend(kinds["planned_first"].tolist())
        return m, rerouted, kinds, checks

    def mark(self, m, warm, cmd, rerouted, known_c, known_p, nominal):
        """The missions ``rerouted`` fly their new routes: projection and integral LOS restart, what
        the route was planned round is marked (it engages the MPC only as the last resort), the
        MPC's warm start goes back to the nominal schedule ``nominal`` and it stands down.
        Returns (m, warm, cmd)."""
        n = len(known_c)
        idx_, e_int = np.array(jax.device_get(m.idx)), np.array(jax.device_get(m.e_int))
        idx_[rerouted], e_int[rerouted] = 0, 0.0
        pc, pp = np.array(jax.device_get(m.planned_c)), np.array(jax.device_get(m.planned_p))
        pc[rerouted] = known_c[rerouted] & np.asarray(self.c.mask)[rerouted]
        if self.has_p:
            pp[rerouted] = known_p[rerouted] & np.asarray(self.pg.mask)[rerouted]
        m = m.replace(idx=jnp.asarray(idx_, m.idx.dtype), e_int=jnp.asarray(e_int, m.e_int.dtype), planned_c=jnp.asarray(pc),
                      planned_p=jnp.asarray(pp))
        warm = warm.at[np.asarray(rerouted)].set(nominal)
        cmd = cmd.replace(active=np.where(np.isin(np.arange(n), rerouted), False, np.asarray(cmd.active)))
        return m, warm, cmd

    def lift(self, x, m, rep, world, cmd, stop, known_c, known_p, eta, done: int):
        """A slowed route's cap goes once its obstacle is astern and the rest flies clear at speed
        (:func:`berthjax.stop_and_go.lift_caps`), for ships the MPC is not in command of and not
        stopped.  Returns ``m``."""
        if not self.slowed:
            return m
        mm = m.replace(mpc=jax.tree_util.tree_map(jnp.asarray, cmd))
        m, _ = lift_caps(self.ship, world, self.gains, self.params, x, mm, rep, self.slowed, self.last_lift, eta, self.c, self.pg, self.K,
                         None, known_c, known_p, self.has_p, self.ropts, self.seg, self.dt, self.ideal, self.axes, self.block, self.mesh,
                         done, eligible=~np.asarray(cmd.active) & ~stop)
        return m
