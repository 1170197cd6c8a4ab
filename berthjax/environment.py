"""Environmental disturbances: ocean current and wind.

Directions follow the NED convention, measured clockwise from north.  Inside
the model both are stored as the direction the flow goes *towards*; the
constructors also accept the meteorological "wind from" convention.

Current is irrotational and constant in NED (Fossen 2021, §10.3), so it
enters the hydrodynamics through the relative velocity ν_r = ν − ν_c with

    ν_c = [V_c cos(β_c − ψ),  V_c sin(β_c − ψ),  0]ᵀ.

Wind enters through Blendermann's (1994) coefficients, see
:func:`berthjax.vessel.wind_force`.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ._xp import xp_of
from .pytree import pytree_dataclass

__all__ = ["Environment", "current_body"]


@pytree_dataclass
class Environment:
    """Constant current and mean wind (a pytree; every field can be batched).

    Attributes:
        current_speed: V_c, m/s.
        current_towards: β_c, rad, direction the current flows towards.
        wind_speed: V_w, m/s (10 m above the sea).
        wind_towards: β_w, rad, direction the wind blows towards
            (= wind-from direction + π).
    """

    current_speed: jnp.ndarray
    current_towards: jnp.ndarray
    wind_speed: jnp.ndarray
    wind_towards: jnp.ndarray

    @classmethod
    def calm(cls) -> "Environment":
        """No current and no wind."""
        z = jnp.asarray(0.0)
        return cls(z, z, z, z)

    @classmethod
    def from_degrees(
        cls,
        current_speed: float = 0.0,
        current_towards_deg: float = 0.0,
        wind_speed: float = 0.0,
        wind_from_deg: float = 0.0,
    ) -> "Environment":
        """Build from the scenario-file convention (current *towards*, wind *from*)."""
        for name, val in (
            ("current_speed", current_speed),
            ("current_towards_deg", current_towards_deg),
            ("wind_speed", wind_speed),
            ("wind_from_deg", wind_from_deg),
        ):
            if not math.isfinite(float(val)):
                raise ValueError(f"environment: {name} must be finite, got {val!r}")
        if current_speed < 0:
            raise ValueError(f"environment: current_speed must be >= 0, got {current_speed}")
        if wind_speed < 0:
            raise ValueError(f"environment: wind_speed must be >= 0, got {wind_speed}")
        return cls(
            jnp.asarray(float(current_speed)),
            jnp.asarray(math.radians(current_towards_deg)),
            jnp.asarray(float(wind_speed)),
            jnp.asarray(math.radians(wind_from_deg) + math.pi),
        )


def current_body(env: Environment, psi):
    """Current velocity in {b}: (u_c, v_c) in m/s for heading ψ (rad)."""
    xp = xp_of(psi, env.current_speed)
    rel = env.current_towards - psi
    return env.current_speed * xp.cos(rel), env.current_speed * xp.sin(rel)
