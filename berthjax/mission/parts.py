"""Names for the parts of the mission step: each function listed in :data:`PARTS` runs inside
``jax.named_scope("part:<name>")`` when the mission calls it, so every compiled kernel's op_name says
which part of the step it came from — what ``berthjax bench``'s profile (:mod:`berthjax.bench`)
attributes kernel time by.  Metadata only: the computation, and so every result, is unchanged."""

from __future__ import annotations

import functools

import jax

__all__ = ["PARTS", "named"]

PARTS = ("los_command", "land_aware_rotor", "blocking_obstacles", "course_relevance", "vpm_accel",
         "ray_to_land", "yaw_rate_command", "speed_setpoint", "_obstacle_brake", "dp_control", "ref_model_step",
         "step", "_clearance_parts", "_traffic_control", "yaw_rate_capability", "wind_force", "low_level_tau",
         "_where", "obstacle_accel", "sample_sdf")


def named(*fns):
    """Each of ``fns`` wrapped to run inside ``jax.named_scope("part:<its name>")`` (one function:
    the wrapper; several: a tuple of them)."""

    def wrap(fn):
        @functools.wraps(fn)
        def wrapped(*a, **k):
            with jax.named_scope(f"part:{fn.__name__}"):
                return fn(*a, **k)

        return wrapped

    out = tuple(wrap(f) for f in fns)
    return out[0] if len(out) == 1 else out
