"""A ship as a scenario file describes it: the ``[ship]`` table (particulars) and its
``[ship.thrusters]`` sub-table (layout, limits, dynamics), read into a :class:`ShipSpec` of plain
Python numbers and built into the plant's :class:`~berthjax.simulate.Ship` pytree.

File format (every key optional except the particulars; SI units, angles in degrees)::

    [ship]
    name = "ferry"
    length = 120.0                 # L between perpendiculars (m)
    beam = 20.0                    # B (m)
    draught = 5.0                  # T (m)
    block_coefficient = 0.6        # Cb; or `mass` (kg) — exactly one of the two
    frontal_windage_area = 900.0   # A_F (m²; default 45 m × B)
    lateral_windage_area = 2400.0  # A_L (m²; default 35 m × L)
    [ship.thrusters]
    azimuth_x = -55.0              # both stern azimuths' x in {b} (m; default −0.459 L)
    azimuth_y = 5.0                # their |y| (m; default B/4, port at −y)
    azimuth_ahead_thrust = 4e5     # each (N)
    azimuth_astern_thrust = 2.4e5  # each (N)
    azimuth_lag = 5.0              # propeller time constant (s)
    azimuth_slew_deg_s = 7.8       # azimuth turning rate (°/s)
    tunnel_x = 51.0                # bow tunnel x (m; default 0.425 L)
    tunnel_thrust = 2e5            # either way (N)
    tunnel_lag = 2.0               # (s)
    tunnel_half_speed = 1.3        # forward speed at which the tunnel keeps half its side force (m/s)
    [ship.hull]                    # optional: figures measured or identified (`berthjax identify`)
    surge_added_mass = 2.1e6       # A11 = −X_u̇ (kg)
    sway_added_mass = 3.0e7        # A22 = −Y_v̇ (kg)
    yaw_added_mass = 1.6e11        # A66 = −N_ṙ (kg·m²)
    surge_damping = 4.0e4          # D11, low-speed linear (N·s/m)
    sway_damping = 8.0e5           # D22 (N·s/m)
    yaw_damping = 1.4e11           # D66 (N·m·s/rad)
    cross_flow_drag_coefficient = 0.6   # Cd2d (-)
    sway_velocity_derivative = -1.1e6   # Yv per unit speed (N·s/m per m/s; ≤ 0)
    yaw_rate_derivative = -5.0e10       # Nr per unit speed (N·m·s per m/s; ≤ 0)

Hull figures not given come from the particulars (:meth:`VesselParams.from_particulars`: Söding,
Clarke et al. 1983, Hoerner); a given one replaces the regression's value, and the hull is
validated again (mass matrix positive definite, damping dissipative).

Thrusters not given are scaled from the seed's ship (294 m, 44,000 t: 2 × 2.0 MN azimuths,
1.0 MN tunnel) by :meth:`berthjax.thrusters.ThrusterParams.scaled`: forces with the displacement
(the same accelerations), times with √(L/294 m) and speeds with √(L/294 m) (Froude scaling).
Without a ``[ship]`` table a scenario sails the seed's ship (:meth:`Ship.default`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from .errors import ScenarioError

__all__ = ["ShipSpec", "parse_ship_table", "ship_table", "HULL_FIELDS", "load_ship_file", "water_current"]

_PARTICULARS = {"name", "length", "beam", "draught", "block_coefficient", "mass", "frontal_windage_area",
                "lateral_windage_area", "thrusters", "hull"}
_THRUSTERS = {"azimuth_x", "azimuth_y", "azimuth_ahead_thrust", "azimuth_astern_thrust", "azimuth_lag", "azimuth_slew_deg_s",
              "tunnel_x", "tunnel_thrust", "tunnel_lag", "tunnel_half_speed"}
# [ship.hull] keys and the VesselParams field each one sets
HULL_FIELDS = {"surge_added_mass": "A11", "sway_added_mass": "A22", "yaw_added_mass": "A66", "surge_damping": "D11",
               "sway_damping": "D22", "yaw_damping": "D66", "cross_flow_drag_coefficient": "Cd2d",
               "sway_velocity_derivative": "Yv", "yaw_rate_derivative": "Nr"}
_HULL = set(HULL_FIELDS)
# physical bounds, checked before anything is built (a ship of 1 mm or 100 km is a typing error)
_BOUNDS = {"length": (5.0, 500.0), "beam": (1.0, 100.0), "draught": (0.3, 30.0), "block_coefficient": (0.3, 1.0),
           "mass": (1e4, 6e8), "frontal_windage_area": (0.0, 1e5), "lateral_windage_area": (0.0, 1e6),
           "azimuth_x": (-500.0, 500.0), "azimuth_y": (0.0, 50.0), "azimuth_ahead_thrust": (1e2, 1e8),
           "azimuth_astern_thrust": (0.0, 1e8), "azimuth_lag": (0.01, 300.0), "azimuth_slew_deg_s": (0.01, 360.0),
           "tunnel_x": (-500.0, 500.0), "tunnel_thrust": (0.0, 1e8), "tunnel_lag": (0.01, 300.0),
           "tunnel_half_speed": (0.05, 50.0),
           "surge_added_mass": (0.0, 1e10), "sway_added_mass": (0.0, 1e10), "yaw_added_mass": (0.0, 1e16),
           "surge_damping": (0.0, 1e10), "sway_damping": (0.0, 1e10), "yaw_damping": (0.0, 1e16),
           "cross_flow_drag_coefficient": (0.01, 5.0), "sway_velocity_derivative": (-1e10, 0.0),
           "yaw_rate_derivative": (-1e16, 0.0)}


@dataclass(frozen=True)
class ShipSpec:
    """The particulars and (optional) thruster figures of a ship, as plain numbers (SI)."""

    length: float
    beam: float
    draught: float
    block_coefficient: float | None = None
    mass: float | None = None
    name: str = "ship"
    frontal_windage_area: float | None = None
    lateral_windage_area: float | None = None
    thrusters: dict = field(default_factory=dict)
    hull: dict = field(default_factory=dict)

    def build(self, where: str = "ship"):
        """The :class:`~berthjax.simulate.Ship` pytree (hull from the particulars, thrusters as given
        or scaled from the seed's).  Raises :class:`ScenarioError` (naming ``where``, e.g. the file)
        for a ship the model rejects."""
        from .simulate import Ship
        from .thrusters import ThrusterParams
        from .vessel import VesselParams

        try:
            hull = VesselParams.from_particulars(self.length, self.beam, self.draught, Cb=self.block_coefficient, m=self.mass,
                                                 A_F=self.frontal_windage_area, A_L=self.lateral_windage_area)
            if self.hull:
                import jax.numpy as jnp

                hull = hull.replace(**{HULL_FIELDS[k]: jnp.asarray(v, jnp.float32) for k, v in self.hull.items()}).validate()
            thr = ThrusterParams.scaled(self.length, self.beam, float(hull.m), **self.thrusters)
        except ValueError as e:
            raise ScenarioError(f"{where}: [ship] '{self.name}': {e}") from None
        return Ship(hull, thr)


def _number(where: str, key: str, v, table: str = "ship") -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ScenarioError(f"{where}: '{table}.{key}' must be a finite number, got {v!r}")
    lo, hi = _BOUNDS[key]
    x = float(v)
    if not lo <= x <= hi:
        raise ScenarioError(f"{where}: '{table}.{key}' = {x:g} is outside [{lo:g}, {hi:g}]")
    return x


def _sub_table(where: str, raw: dict, name: str, allowed: set) -> dict:
    """``[ship.NAME]``: a table of known keys, each a number within its bounds."""
    t = raw.get(name, {})
    if not isinstance(t, dict):
        raise ScenarioError(f"{where}: [ship.{name}] must be a table")
    unknown = sorted(set(t) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key 'ship.{name}.{unknown[0]}' (allowed: {', '.join(sorted(allowed))})")
    return {k: _number(where, k, v, f"ship.{name}") for k, v in t.items()}


def parse_ship_table(where: str, raw) -> ShipSpec:
    """Check a ``[ship]`` table (unknown keys, types, bounds, exactly one of Cb and mass) and return
    its :class:`ShipSpec`; every error is one :class:`ScenarioError` line naming the file and key."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: [ship] must be a table")
    unknown = sorted(set(raw) - _PARTICULARS)
    if unknown:
        raise ScenarioError(f"{where}: unknown key 'ship.{unknown[0]}' (allowed: {', '.join(sorted(_PARTICULARS))})")
    for k in ("length", "beam", "draught"):
        if k not in raw:
            raise ScenarioError(f"{where}: [ship] needs '{k}'")
    if ("block_coefficient" in raw) == ("mass" in raw):
        raise ScenarioError(f"{where}: [ship] needs exactly one of 'block_coefficient' and 'mass'")
    name = raw.get("name", "ship")
    if not isinstance(name, str) or not name or "\n" in name:
        raise ScenarioError(f"{where}: 'ship.name' must be a one-line string, got {name!r}")
    vals = {k: _number(where, k, v) for k, v in raw.items() if k not in ("name", "thrusters", "hull")}
    thr_vals = _sub_table(where, raw, "thrusters", _THRUSTERS)
    hull_vals = _sub_table(where, raw, "hull", _HULL)
    spec = ShipSpec(name=name, thrusters=thr_vals, hull=hull_vals, **vals)
    spec.build(where)  # a ship the model rejects (Cb outside [0.3, 1], …) is an error here, naming the file
    return spec


def ship_table(spec: ShipSpec) -> str:
    """The ``[ship]`` table (with its ``[ship.thrusters]`` and ``[ship.hull]`` sub-tables) of ``spec``
    as TOML text that :func:`parse_ship_table` reads back to the same :class:`ShipSpec`."""
    def line(k, v):
        return f"{k} = {json.dumps(v) if isinstance(v, str) else repr(float(v))}"

    out = ["[ship]", line("name", spec.name)]
    for k in ("length", "beam", "draught", "block_coefficient", "mass", "frontal_windage_area", "lateral_windage_area"):
        if getattr(spec, k) is not None:
            out.append(line(k, getattr(spec, k)))
    for table, vals in (("ship.thrusters", spec.thrusters), ("ship.hull", spec.hull)):
        if vals:
            out += ["", f"[{table}]"] + [line(k, v) for k, v in sorted(vals.items())]
    return "\n".join(out) + "\n"


def load_ship_file(path: str) -> ShipSpec:
    """Read a ship file: a TOML file with a ``[ship]`` table (as ``berthjax identify`` writes) and
    optionally a ``[water]`` table (``current_north``, ``current_east`` in m/s, the sea-trial truth
    files' current), which is ignored here.  One :class:`ScenarioError` line on any fault."""
    import tomllib

    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"ship file not found: {path}") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a ship file") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot be read ({e})") from None
    from .bounds import BoundError, check_integers

    try:
        check_integers(raw)
    except BoundError as e:
        raise ScenarioError(f"{path}: {e}") from None
    unknown = sorted(set(raw) - {"ship", "water"})
    if unknown:
        raise ScenarioError(f"{path}: unknown key {unknown[0]!r} (a ship file holds [ship] and optionally [water])")
    if "ship" not in raw:
        raise ScenarioError(f"{path}: no [ship] table")
    return parse_ship_table(path, raw["ship"])


def water_current(path: str) -> tuple[float, float]:
    """The ``[water]`` current (V_N, V_E) in m/s of a ship file (0, 0 without one)."""
    import tomllib

    with open(path, "rb") as f:
        raw = tomllib.load(f).get("water", {})
    if not isinstance(raw, dict) or set(raw) - {"current_north", "current_east"}:
        raise ScenarioError(f"{path}: [water] holds only 'current_north' and 'current_east'")
    vals = []
    for k in ("current_north", "current_east"):
        v = raw.get(k, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > 5.0:
            raise ScenarioError(f"{path}: 'water.{k}' must be a number within ±5 m/s, got {v!r}")
        vals.append(float(v))
    return vals[0], vals[1]
