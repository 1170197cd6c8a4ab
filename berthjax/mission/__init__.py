"""The whole berthing mission — follow, avoid, approach, berth — as one ``lax.scan``.

Pure JAX: the mission is a law (:func:`mission_law`: guidance, low-level loops, DP) and a
supervisor (:func:`mission_supervisor`: phases, collision check, termination, metrics) of the one
closed loop of berthjax, :func:`berthjax.simulate.closed_loop` — functions of the ship, the world
(path, obstacles, land, berth poses, weather), the gains and the mission parameters, all explicit
pytrees; :func:`mission_step` is one step of it and :func:`simulate_mission` runs it.  One mission or a ``vmap`` batch of ten thousand run the same code, and
``jax.grad`` flows through it.  Planning (A*) happens once before, in numpy
(:mod:`berthjax.runner`).

Phases and their transitions (``phase`` is recorded each step):

``TRANSIT``
    Path following (thesis §5: LOS guidance, eq. 5.1–5.3, yaw-rate control
    3.7, surge PI 3.9) at the cruise speed.  Whenever the VPM's local space
    (§6.5–6.6) holds an unforeseen obstacle the VPM's yaw-rate command
    (6.22–6.28) replaces the LOS one.  The speed set-point comes from
    :func:`speed_setpoint`.
``APPROACH``
    Entered when the stopping profile towards the path's end falls below the
    cruise speed, i.e. ``s_rem < handover_distance + (U² − u_h²)/(2·decel)``:
    the speed is brought down along the last part of the path.  When the
    remaining path is shorter than ``handover_distance`` (and the VPM is not
    active) the DP controller takes over (``dp_on``): the reference model
    (7.1) starts from the ship's current pose and velocity and is driven to
    the initial berthing point P_b^i with the berth heading — the heading
    turns parallel to the quay while the ship slows to a stop.
``BERTH``
    Entered once the ship is within ``align_position`` m, ``align_heading``
    and ``align_speed`` of P_b^i: the reference model is re-targeted at the
    final pose P_b^f (the thesis's sideways step, §8.4) and the nonlinear
    PID (7.5) follows it.
``DONE``
    Berthed: within ``berth_position`` m, ``berth_heading``, ``berth_speed``
    m/s and ``berth_yaw_rate`` of P_b^f continuously for ``berth_dwell`` s.

Rates: by default every part runs every step (dt = 0.1 s, the thesis's single-rate loop).  With
``MissionParams.guidance_every`` = G > 1 the guidance layer (:func:`_guidance`: projection, LOS, VPM,
speed profile, SB-MPC) runs once per G steps and its set-points are held in between — a scan of
guidance ticks over a scan of G steps — while the low-level loops, DP, plant, collision check and
phase logic run every step.  A mission in DP from the start needs no guidance at all
(``guidance=False``, :func:`needs_guidance`).

Termination (``status``): ``BERTHED``; ``COLLIDED`` when the hull rectangle
touches land (signed-distance field, :mod:`berthjax.land`) or an obstacle;
``DIVERGED`` when the state turns non-finite; ``STOPPED`` when a stop was asked for
(``MissionState.stop``, set between segments by :mod:`berthjax.replan` when no safe passage is
left) and the ship has braked and held its position with DP.  A terminated mission is frozen
(the plant state stops changing), so the result does not depend on how many
steps are scanned after it ended — which is also what lets the host run the
scan in segments and stop early.  Still running at the end = timeout.

The package, one concept a module: :mod:`~berthjax.mission.types` (parameters, gains, world, state,
record), :mod:`~berthjax.mission.speed` (the speed profile), :mod:`~berthjax.mission.harbour_avoidance`
(the VPM's harbour add-ons), :mod:`~berthjax.mission.traffic` (the SB-MPC inside the mission),
:mod:`~berthjax.mission.guidance` (the guidance layer), :mod:`~berthjax.mission.transit` (the same layer as a
controller of the :mod:`berthjax.control` protocol), :mod:`~berthjax.mission.step` (law, supervisor, one step),
:mod:`~berthjax.mission.scan` (the closed loop), :mod:`~berthjax.mission.batch` (blocked, sharded batches),
:mod:`~berthjax.mission.mpc` (the gradient MPC's decisions between segments) and
:mod:`~berthjax.mission.mpc_routes` (its hand-overs to checked A* routes).
"""

from __future__ import annotations

from ..capability import REFERENCE_TURN_RADII as TURN_RADII  # the default ship's R(u) (berthjax.capability)
from ..capability import TURN_SPEEDS
from .types import OUTCOMES, outcome, APPROACH, BERTH, BERTHED, COLLIDED, DIVERGED, STOPPED, STOP_NONE, STOP_BLOCKED, STOP_UNSAFE, STOP_PAUSE, STOP_TRAFFIC, STOP_REASONS, DONE, Guidance, MissionGains, MissionParams, MissionRecord, MissionState, MissionWorld, MPCCommand, PHASES, RUNNING, STATUSES, TRANSIT, TrafficState
from .speed import curve_speed, speed_setpoint, yaw_rate_capability
from .harbour_avoidance import blocking_obstacles, land_aware_rotor
from .step import Command, clearance, clearance_parts, mission_init, mission_law, mission_step, mission_supervisor, mission_weather, path_following_loops, true_plant
from .transit import TransitState, transit_guidance
from .traffic import traffic_clearance
from .scan import simulate_mission
from .batch import BLOCK, WORLD_AXES, after_segment, init_batch, needs_guidance, simulate_batch

__all__ = ["OUTCOMES", "outcome", "TRANSIT", "APPROACH", "BERTH", "DONE", "PHASES", "RUNNING", "BERTHED", "COLLIDED", "DIVERGED", "STOPPED", "STOP_NONE", "STOP_BLOCKED", "STOP_UNSAFE", "STOP_PAUSE", "STOP_TRAFFIC", "STOP_REASONS", "STATUSES", "MissionParams", "MissionGains", "MissionWorld", "MissionState", "MissionRecord", "MPCCommand", "TrafficState", "speed_setpoint", "mission_init", "mission_step", "mission_law", "mission_supervisor", "mission_weather", "Command", "simulate_mission", "true_plant", "clearance", "clearance_parts", "traffic_clearance", "yaw_rate_capability", "curve_speed", "land_aware_rotor", "blocking_obstacles", "TURN_SPEEDS", "TURN_RADII", "simulate_batch", "after_segment", "init_batch", "needs_guidance", "Guidance", "BLOCK", "WORLD_AXES",
           "transit_guidance", "TransitState", "path_following_loops"]
