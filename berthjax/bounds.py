"""The documented physical bounds of every number a user can hand berthjax.

Scenario files, map files, gains files and Monte-Carlo tables all pass their numbers through
:func:`check` before any work: a number must be finite, representable in float32 (the simulator
computes in float32) and inside the bound of its key below.  The bounds are physical — what a
harbour, a ship, the weather or a controller can be — with room to spare, and they keep every
derived allocation bounded (map rasters, path samples, step counts are bounded where they are
made: :mod:`berthjax.planner`, :mod:`berthjax.scenario_file`).

A key is matched by its last component (``start.north`` → ``north``) unless the full dotted key
(``environment.current_speed``) has a bound of its own.  An error names the file, the key, the
value and the bound, in one line.

========================  =================  ===================================================
key                       bound              why
========================  =================  ===================================================
north, east, points       \\|x\\| ≤ 1,000 km    float32 resolves 6 cm there; a harbour is smaller
heading_deg, course_deg,  \\|x\\| ≤ 3,600°      ten turns: any heading, written any way
…_deg (directions)
radius                    ≤ 10 km            an unforeseen obstacle, not a coastline
current_speed             ≤ 5 m/s            the strongest tidal streams (~10 kn)
wind_speed                ≤ 60 m/s           beyond hurricane force (Beaufort 12 is ≥ 32.7 m/s)
gust_std                  ≤ 20 m/s
model.* (scale factors)   0.1 … 10           the true plant against the nominal model
start.speed               ≤ 15 m/s           ~30 kn, above any merchant ship's service speed
start_offset.north/east   \\|x\\| ≤ 10 km
start_offset.speed        \\|x\\| ≤ 15 m/s
traffic speed             ≤ 30 m/s           a fast ferry
traffic length / beam     1 … 500 m / 100 m  the largest ships afloat are ~400 m × 62 m
montecarlo …_std          10 km, 180°,       one standard deviation of a start or an obstacle
                          15 m/s
mission.* (distances,     ≤ 10⁶              m, s or m/s: a harbour mission's scales
times, speeds)
gains (dp, ref, los, …)   ≤ 10¹⁵             SI gains; the stiffest shipped one is 4.6·10¹¹
                                             (DP yaw Kd, N·m·s/rad)
los.delta                 1 m … 100 km       Fossen's look-ahead distance Δ (thesis: 600 m)
ref.omega / ref.zeta      10⁻⁴ … 10 rad/s /  the reference model's ω_n, ζ (thesis: 1/60, 1)
                          0.05 … 20
vpm.horizon               0.01 … 3,600 s     the VPM's prediction horizon T
vpm.sensor_range / fov    10 m … 100 km /    the sensor (thesis: 1500 m, ±45°)
                          1 … 180°
map resolution            0.1 … 1,000 m/px   a berth drawn at 10 cm to an approach at 1 km
map image                 ≤ 40 Mpx           a 6,300 px square: 30 km at 5 m/px
========================  =================  ===================================================
"""

from __future__ import annotations

import math

__all__ = ["BoundError", "FLOAT32_MAX", "INT64_MAX", "huge_integer", "check_integers", "POSITION_MAX", "MAX_IMAGE_PIXELS", "RESOLUTION_RANGE", "check", "bound_of"]

FLOAT32_MAX = 3.4028234663852886e38
INT64_MAX = 2**63 - 1
"""TOML integers are 64-bit (TOML 1.0, "Integer"); Python's reader accepts any size, so a longer one
is refused here before a ``float()`` of it overflows."""
POSITION_MAX = 1.0e6
"""Positions (north, east, m) at most this far from the origin."""
MAX_IMAGE_PIXELS = 40_000_000
"""Pixels of a map image at most (the planner holds several float rasters of it)."""
RESOLUTION_RANGE = (0.1, 1000.0)
"""A map's metres per pixel."""

_ANGLE = (-3600.0, 3600.0)
_BY_KEY: dict[str, tuple[float, float]] = {
    "north": (-POSITION_MAX, POSITION_MAX),
    "east": (-POSITION_MAX, POSITION_MAX),
    "points": (-POSITION_MAX, POSITION_MAX),
    "origin[0]": (-POSITION_MAX, POSITION_MAX),
    "origin[1]": (-POSITION_MAX, POSITION_MAX),
    "heading_deg": _ANGLE,
    "course_deg": _ANGLE,
    "current_towards_deg": _ANGLE,
    "wind_from_deg": _ANGLE,
    "gust_phases_deg": _ANGLE,
    "radius": (0.0, 1.0e4),
    "current_speed": (0.0, 5.0),
    "wind_speed": (0.0, 60.0),
    "gust_std": (0.0, 20.0),
    "resolution": RESOLUTION_RANGE,
}
_BY_TABLE: dict[str, tuple[float, float]] = {
    "model": (0.1, 10.0),
    "mission": (0.0, 1.0e6),
    "dp": (0.0, 1.0e15),
    "ref": (0.0, 1.0e15),
    "los": (0.0, 1.0e15),
    "low_level": (0.0, 1.0e15),
    "vpm": (0.0, 1.0e15),
    "wind_ff": (0.0, 1.0e15),
}
_BY_FULL: dict[str, tuple[float, float]] = {
    "los.delta": (1.0, 1.0e5),
    "ref.omega": (1.0e-4, 10.0),
    "ref.zeta": (0.05, 20.0),
    "vpm.horizon": (0.01, 3600.0),
    "vpm.sensor_range": (10.0, 1.0e5),
    "vpm.fov_deg": (1.0, 180.0),
    "start.speed": (0.0, 15.0),
    "start_offset.north": (-1.0e4, 1.0e4),
    "start_offset.east": (-1.0e4, 1.0e4),
    "start_offset.speed": (-15.0, 15.0),
    "traffic.speed": (0.0, 30.0),
    "traffic.length": (1.0, 500.0),
    "traffic.beam": (1.0, 100.0),
    "montecarlo.start_position_std": (0.0, 1.0e4),
    "montecarlo.start_heading_std_deg": (0.0, 180.0),
    "montecarlo.start_speed_std": (0.0, 15.0),
    "montecarlo.obstacle_jitter_std": (0.0, 1.0e4),
}


class BoundError(ValueError):
    """A number outside its documented bound (the callers re-raise it as their own error type)."""


def _normal(key: str) -> tuple[str, str, str]:
    """(table, last component, table.last) of a dotted key, list indices dropped:
    ``traffic[2].speed`` → ('traffic', 'speed', 'traffic.speed')."""
    parts = [p.split("[")[0] if not p.startswith("origin[") else p for p in key.split(".")]
    table = parts[0] if len(parts) > 1 else ""
    last = parts[-1]
    return table, last, f"{table}.{last}" if table else last


def bound_of(key: str) -> tuple[float, float] | None:
    """The (lo, hi) bound of a (dotted) key, or None where only finiteness in float32 applies."""
    table, last, full = _normal(key)
    if full in _BY_FULL:
        return _BY_FULL[full]
    if last in _BY_KEY:
        return _BY_KEY[last]
    if table in _BY_TABLE:
        return _BY_TABLE[table]
    if last in _BY_TABLE:
        return _BY_TABLE[last]
    return None


def check(key: str, value: float) -> float:
    """``value`` as a float if finite, within float32 and within the bound of ``key``; otherwise a
    :class:`BoundError` whose message names the key, the value and the bound."""
    try:
        x = float(value)
    except OverflowError:
        raise BoundError(f"'{key}' is an integer of {len(str(abs(int(value))))} digits, beyond float32") from None
    if not math.isfinite(x):
        raise BoundError(f"'{key}' must be finite, got {value!r}")
    if abs(x) > FLOAT32_MAX:
        raise BoundError(f"'{key}' = {x:g} is beyond float32 (|x| ≤ 3.4e38)")
    b = bound_of(key)
    if b is not None and not b[0] <= x <= b[1]:
        lo, hi = b
        rng = f"|x| ≤ {hi:g}" if lo == -hi else f"{lo:g} … {hi:g}"
        raise BoundError(f"'{key}' = {x:g} is outside its bound ({rng}; see berthjax.bounds)")
    return x


def huge_integer(raw, path: str = "") -> tuple[str, int] | None:
    """(dotted key, value) of the first integer beyond 64 bits anywhere in a parsed TOML tree, or None."""
    if isinstance(raw, bool):
        return None
    if isinstance(raw, int):
        return (path or "value", raw) if abs(raw) > INT64_MAX else None
    if isinstance(raw, dict):
        items = raw.items()
    elif isinstance(raw, (list, tuple)):
        items = ((f"[{i}]", v) for i, v in enumerate(raw))
    else:
        return None
    for k, v in items:
        key = f"{path}{k}" if str(k).startswith("[") else (f"{path}.{k}" if path else str(k))
        hit = huge_integer(v, key)
        if hit is not None:
            return hit
    return None


def check_integers(raw) -> None:
    """A :class:`BoundError` naming the first integer beyond TOML's 64 bits in a parsed TOML tree."""
    hit = huge_integer(raw)
    if hit is not None:
        raise BoundError(f"'{hit[0]}' is an integer of {len(str(abs(hit[1])))} digits, beyond TOML's 64 bits")
