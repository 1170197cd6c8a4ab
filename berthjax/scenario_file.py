"""Mission scenario files (TOML) and gains files: the contract other tools rely on.

A scenario file (every key optional except where a pose is needed)::

    name = "..."                 # for titles; default: the file's stem
    map = "harbour.toml"         # a map file (relative to this file) or a shipped map's name; absent = open water
    duration = 5400.0            # simulated seconds at most
    dt = 0.1
    thrust_allocation = true     # false = ideal actuators
    allocation = "scale"         # beyond the thrusters' capacity: "scale" the whole τ (default) or
                                 # "redistribute" what a saturated thruster cannot give (berthjax.allocation)
    avoidance = "harbour"        # the mission's VPM (default), "thesis": the thesis's VPM as it stands
                                 # (berthjax.mission.MissionGains.avoidance; the baseline of the harbour method),
                                 # or "gmpc": the gradient MPC (berthjax.gradient_mpc; no re-planning)
    start_phase = "transit"      # or "berth": DP from [start] straight to [berth]
    block = 8                    # missions are computed in blocks of this many (bit-identical runs need the same block;
                                 # `berthjax montecarlo` writes the block it used into the worst cases it saves)
    [start]                      # overrides the map's: north, east, heading_deg, speed
    [berth]                      # final pose P_b^f, overrides the map's: north, east, heading_deg
    [[obstacles]]                # unforeseen by the planner
    shape = "circle"             # north, east, radius; or "polygon" with points = [[north, east], ...]
    [start_offset]               # the ship really starts this far from [start] (the plan is made from [start]):
                                 # north, east (m), heading_deg, speed (m/s) — initial-state uncertainty
    [environment]                # current_speed, current_towards_deg, wind_speed, wind_from_deg,
                                 # gust_std (m/s), gust_phases_deg (8 numbers; see berthjax.uncertainty)
    [model]                      # true plant / nominal model (berthjax.uncertainty.ModelError):
                                 # mass, added_mass, damping, thrust (scale factors, default 1)
    [montecarlo]                 # distributions for `berthjax montecarlo` (berthjax.montecarlo.MonteCarloSpec)
    [planner]                    # planner options (berthjax.planner.PlannerOptions), over the map's
    [mission]                    # mission parameters (berthjax.mission.MissionParams fields)
    [[traffic]]                  # another ship: north, east (m), course_deg, speed (m/s), length, beam (m; default
                                 # 200, 30) — constant course and speed.  A file with traffic and no map is an
                                 # open-water encounter (berthjax.encounter): the own ship sails from [start]
                                 # (default the origin, heading north, 4 m/s) along its heading for `duration`;
                                 # with a map, the mission's transit and approach give way to it (SB-MPC)
    [ship]                       # the own ship (berthjax.ship_spec: particulars, [ship.thrusters], [ship.hull]);
                                 # or `ship = "fitted.toml"`: a ship file, e.g. from `berthjax identify`

Every error — missing or unreadable file, bad TOML, unknown key, wrong type,
non-finite number — raises :class:`ScenarioError` with one line naming the
file and the key.  Poses on land are caught when the mission is prepared
(:mod:`berthjax.runner`), with the same kind of message.

The ``[environment]``, ``[model]``, ``[mission]`` and ``[planner]`` tables are typed
(:mod:`berthjax.scenario_tables`, which also holds the number and table checks): a
:class:`MissionSpec` validates a plain dict assigned to one of them from Python with the file
reader's checks.

Why one file: scenario and gains files are read and written by the same small TOML
helpers (reading with one-line errors, the exact writer) — the contract is one module so that
both file kinds refuse bad input the same way; the typed tables, the ship table and the
Monte-Carlo table, which stand alone, are their own modules.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from . import shipped
from .bounds import BoundError, check_integers
from .errors import ScenarioError
from .scenario_tables import (GUIDANCE_SEGMENT, MAX_TRAFFIC, OPTIONAL_TABLES, TABLES, BerthTable, EnvironmentTable, MissionTable,  # noqa: F401
                              ModelTable, MonteCarloTable, PlannerTable, StartOffsetTable, StartTable, TrafficList, TrafficShip,
                              check_guidance_every)
from .scenario_tables import number as _num
from .scenario_tables import table as _table
from .ship_spec import ShipSpec, load_ship_file, parse_ship_table, ship_table

__all__ = ["ScenarioError", "MissionSpec", "load_scenario", "spec_to_toml", "load_gains", "gains_to_toml",
           "shipped_scenarios", "check_duration", "check_guidance_every", "resolve_gains", "check_seed", "MAX_STEPS", "SEED_MAX",
           "MAX_CIRCLES", "MAX_POLYGONS", "MAX_POLYGON_VERTICES", "MAX_TRAFFIC"]



@dataclass
class MissionSpec:
    """A mission as read from a scenario file (plain Python values; units: m, s, deg, m/s)."""

    name: str = "mission"
    path: str = "<memory>"
    map: str | None = None
    duration: float = 5400.0
    dt: float = 0.1
    thrust_allocation: bool = True
    allocation: str = "scale"  # Ship.allocation (berthjax.allocation.MODES)
    avoidance: str = "harbour"  # MissionGains.avoidance (berthjax.mission.AVOIDANCE_MODES)
    start_phase: str = "transit"
    start: StartTable | None = None  # None: the map's start
    berth: BerthTable | None = None  # None: the map's berth
    circles: list = field(default_factory=list)   # (north, east, radius)
    polygons: list = field(default_factory=list)  # [[north, east], ...]
    environment: EnvironmentTable = field(default_factory=EnvironmentTable)  # typed tables (berthjax.scenario_tables):
    planner: PlannerTable = field(default_factory=PlannerTable)              # a dict assigned to one is validated
    mission: MissionTable = field(default_factory=MissionTable)              # into it, with the file reader's checks
    start_offset: StartOffsetTable = field(default_factory=StartOffsetTable)
    model: ModelTable = field(default_factory=ModelTable)
    montecarlo: MonteCarloTable = field(default_factory=MonteCarloTable)
    description: str = ""
    block: int = 8
    traffic: TrafficList = field(default_factory=TrafficList)  # TrafficShip tables
    ship: ShipSpec | None = None  # the [ship] table (berthjax.ship_spec); None = the seed's ship

    def __setattr__(self, name, value):
        kind = TABLES.get(name)
        if kind is not None and not isinstance(value, kind) and not (value is None and name in OPTIONAL_TABLES):
            # a plain dict or list (or None): validated into its table
            empty = [] if kind is TrafficList else {}
            value = kind.parse(self.__dict__.get("path", "<memory>"), empty if value is None else value)
        object.__setattr__(self, name, value)

    def build_ship(self):
        """The plant this scenario sails: its ``[ship]`` table's ship, or the seed's (:meth:`Ship.default`)."""
        from .simulate import Ship

        ship = self.ship.build() if self.ship is not None else Ship.default()
        return ship if self.allocation == "scale" else ship.replace(allocation=self.allocation)


_TOP = {"name", "description", "map", "duration", "dt", "thrust_allocation", "allocation", "avoidance", "start_phase", "start", "berth", "obstacles",
        "environment", "planner", "mission", "start_offset", "model", "montecarlo", "block", "traffic", "ship"}
_CIRCLE = {"shape", "north", "east", "radius"}
_POLY = {"shape", "points"}


def _self_crossing(pts: list) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges (i, j) of the closed polygon ``pts`` that properly
    cross, or None (O(n²) orientation tests; n ≤ MAX_POLYGON_VERTICES)."""
    n = len(pts)

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # the closing edge shares vertex 0 with edge 0
            c, d = pts[j], pts[(j + 1) % n]
            if orient(a, b, c) * orient(a, b, d) < 0 and orient(c, d, a) * orient(c, d, b) < 0:
                return i, j
    return None


SEED_MAX = 2**32 - 1
"""Seeds are 0 … 2³² − 1 (what numpy's and JAX's generators take without wrapping)."""


def check_seed(where: str, seed) -> int:
    """A PRNG seed as an int in 0 … :data:`SEED_MAX`; else a :class:`ScenarioError` naming ``where``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ScenarioError(f"{where} must be a whole number in 0 … {SEED_MAX}, got {seed!r}")
    return int(seed)


def _no_huge_integer(where: str, raw) -> None:
    try:
        check_integers(raw)
    except BoundError as e:
        raise ScenarioError(f"{where}: {e}") from None


def _read_toml(path: str, what: str) -> dict:
    if os.path.isdir(path):
        raise ScenarioError(f"{path} is a directory, not a {what}")
    if not os.path.isfile(path):
        raise ScenarioError(f"{what} not found: {path}")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot be read ({e})") from None



MAX_CIRCLES = 16
"""Circular unforeseen obstacles a scenario may hold (the mission's fixed obstacle slots)."""
MAX_POLYGONS = 4
"""Polygon obstacles a scenario may hold."""
MAX_POLYGON_VERTICES = 64
"""Vertices of one polygon obstacle at most (every mission step measures the distance to each edge)."""

MAX_STEPS = 2_000_000
"""The most time steps a mission may have (duration / dt): 55 simulated hours at dt = 0.1 s."""


def check_duration(where: str, name: str, duration: float, dt: float) -> float:
    """``duration`` (s) as a float if it is finite and gives 1 … :data:`MAX_STEPS` steps of ``dt``;
    otherwise a :class:`ScenarioError` naming ``where``, ``name``, the value and the bound."""
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not math.isfinite(duration) or duration <= 0:
        raise ScenarioError(f"{where}: '{name}' must be a positive number of seconds, got {duration!r}")
    if duration < dt:
        raise ScenarioError(f"{where}: '{name}' = {duration} s is shorter than one time step (dt = {dt} s)")
    if duration / dt > MAX_STEPS:
        raise ScenarioError(f"{where}: '{name}' = {duration} s is more than {MAX_STEPS:,} steps of dt = {dt} s")
    return float(duration)


def shipped_scenarios() -> dict[str, str]:
    """Shipped mission scenario files, name → path (package data: :func:`berthjax.shipped.scenario_paths`)."""
    return shipped.scenario_paths()


def _scenario_source(source) -> tuple[dict, str, bool]:
    """(parsed TOML, where, is a file) of a path, a TOML string or a dict."""
    if isinstance(source, dict):
        return source, "<dict>", False
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source and "=" not in source):
        path = os.fspath(source)
        return _read_toml(path, "scenario file"), path, True
    if isinstance(source, str):
        try:
            return tomllib.loads(source), "<toml string>", False
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"<toml string>: not valid TOML ({e})") from None
    raise ScenarioError(f"a scenario is a file path, a TOML string or a dict, got {type(source).__name__}")


def load_scenario(source) -> MissionSpec:
    """Read and validate a scenario (see the module docstring for its keys) from a file path, a
    TOML string (anything with a newline or an ``=``) or an already-parsed dict; a relative ``map``
    is relative to the file, or to the working directory for a string or a dict.  What
    :func:`spec_to_toml` writes reads back into the same spec, which runs bit for bit the same."""
    raw, path, is_file = _scenario_source(source)
    w = path
    _no_huge_integer(w, raw)
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        raise ScenarioError(f"{w}: unknown key {sorted(unknown)[0]!r}")
    spec = MissionSpec(path=path, name=os.path.splitext(os.path.basename(path))[0] if is_file else "mission")
    if "name" in raw:
        if not isinstance(raw["name"], str) or not raw["name"].isprintable() or len(raw["name"]) > 200:
            raise ScenarioError(f"{w}: 'name' must be one line of printable text (at most 200 characters), got {raw['name']!r:.80}")
        spec.name = raw["name"]
    if "description" in raw:
        d = raw["description"]
        if not isinstance(d, str) or not all(c.isprintable() or c in "\n\t" for c in d) or len(d) > 10_000:
            raise ScenarioError(f"{w}: 'description' must be printable text (at most 10,000 characters)")
        spec.description = d
    if "map" in raw:
        if not isinstance(raw["map"], str) or not raw["map"]:
            raise ScenarioError(f"{w}: 'map' must be a file name or a shipped map's name")
        m = raw["map"]
        rel = os.path.join(os.path.dirname(os.path.abspath(path)), m)
        spec.map = rel if (m.endswith(".toml") or os.path.exists(rel)) else m
    spec.duration = _num(w, "duration", raw.get("duration", spec.duration), positive=True)
    spec.dt = _num(w, "dt", raw.get("dt", spec.dt), positive=True)
    if spec.dt > 1.0:
        raise ScenarioError(f"{w}: 'dt' must be <= 1 s for the integrator to be accurate, got {spec.dt}")
    check_duration(w, "duration", spec.duration, spec.dt)
    ta = raw.get("thrust_allocation", True)
    if not isinstance(ta, bool):
        raise ScenarioError(f"{w}: 'thrust_allocation' must be true or false, got {ta!r}")
    spec.thrust_allocation = ta
    from .allocation import MODES

    al = raw.get("allocation", "scale")
    if al not in MODES:
        raise ScenarioError(f"{w}: 'allocation' must be one of {', '.join(map(repr, MODES))}, got {al!r}")
    spec.allocation = al
    from .mission.types import AVOIDANCE_MODES

    av = raw.get("avoidance", "harbour")
    if av not in AVOIDANCE_MODES:
        raise ScenarioError(f"{w}: 'avoidance' must be one of {', '.join(map(repr, AVOIDANCE_MODES))}, got {av!r}")
    spec.avoidance = av
    blk = raw.get("block", 8)
    if isinstance(blk, bool) or not isinstance(blk, int) or not 1 <= blk <= 4096:
        raise ScenarioError(f"{w}: 'block' must be an integer from 1 to 4096, got {blk!r}")
    spec.block = blk
    sp = raw.get("start_phase", "transit")
    if sp not in ("transit", "berth"):
        raise ScenarioError(f"{w}: 'start_phase' must be \"transit\" or \"berth\", got {sp!r}")
    spec.start_phase = sp
    if "start" in raw:
        spec.start = StartTable.parse(w, raw["start"])
    if "berth" in raw:
        spec.berth = BerthTable.parse(w, raw["berth"])
    obstacles = raw.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise ScenarioError(f"{w}: 'obstacles' must be an array of tables ([[obstacles]])")
    for i, o in enumerate(obstacles):
        key = f"obstacles[{i}]"
        if not isinstance(o, dict):
            raise ScenarioError(f"{w}: {key} must be a table")
        shape = o.get("shape", "circle")
        if shape == "circle":
            _table(w, key, o, _CIRCLE, ("north", "east", "radius"))
            spec.circles.append((_num(w, f"{key}.north", o["north"]), _num(w, f"{key}.east", o["east"]),
                                 _num(w, f"{key}.radius", o["radius"], positive=True)))
        elif shape == "polygon":
            _table(w, key, o, _POLY, ("points",))
            pts = o["points"]
            if not isinstance(pts, list) or len(pts) < 3 or not all(isinstance(p, list) and len(p) == 2 for p in pts):
                raise ScenarioError(f"{w}: '{key}.points' must be at least 3 [north, east] pairs")
            if len(pts) > MAX_POLYGON_VERTICES:
                raise ScenarioError(f"{w}: '{key}.points' has {len(pts):,} vertices, at most {MAX_POLYGON_VERTICES}")
            poly = [[_num(w, f"{key}.points", a), _num(w, f"{key}.points", b)] for a, b in pts]
            crossing = _self_crossing(poly)
            if crossing is not None:
                raise ScenarioError(f"{w}: '{key}.points': edges {crossing[0]} and {crossing[1]} cross (a polygon's outline must not "
                                    "cross itself: give its vertices in order round it)")
            area = 0.5 * abs(sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, poly[1:] + poly[:1])))
            if not area >= 1.0:
                raise ScenarioError(f"{w}: '{key}.points' enclose {area:.3g} m² (collinear or repeated vertices): an obstacle needs an area")
            spec.polygons.append(poly)
        else:
            raise ScenarioError(f"{w}: '{key}.shape' must be \"circle\" or \"polygon\", got {shape!r}")
    n_circ, n_poly = len(spec.circles), len(spec.polygons)
    if n_circ > MAX_CIRCLES or n_poly > MAX_POLYGONS:
        what, n, most = ("circular", n_circ, MAX_CIRCLES) if n_circ > MAX_CIRCLES else ("polygon", n_poly, MAX_POLYGONS)
        raise ScenarioError(f"{w}: at most {most} {what} obstacles, got {n:,}")
    if "traffic" in raw:
        spec.traffic = TrafficList.parse(w, raw["traffic"])
    if "start_offset" in raw:
        spec.start_offset = StartOffsetTable.parse(w, raw["start_offset"])
    if "environment" in raw:
        spec.environment = EnvironmentTable.parse(w, raw["environment"])
    if "model" in raw:
        spec.model = ModelTable.parse(w, raw["model"])
    if "ship" in raw:
        if isinstance(raw["ship"], str):  # a ship file (as `berthjax identify` writes), relative to this file
            ref = raw["ship"]
            if not ref.strip():
                raise ScenarioError(f"{w}: 'ship' must name a ship file (or be a [ship] table), got an empty string")
            full = os.path.join(os.path.dirname(os.path.abspath(path)), ref) if is_file else ref
            try:
                spec.ship = load_ship_file(full)
            except ScenarioError as e:
                raise ScenarioError(f"{w}: ship = {ref!r}: {e}") from None
        else:
            spec.ship = parse_ship_table(w, raw["ship"])
    if "montecarlo" in raw:
        spec.montecarlo = MonteCarloTable.parse(w, raw["montecarlo"])
    if "planner" in raw:
        spec.planner = PlannerTable.parse(w, raw["planner"])
    if "mission" in raw:
        spec.mission = MissionTable.parse(w, raw["mission"])
    return spec


# --------------------------------------------------------------------------------------------- gains
_GAIN_KEYS = {
    "dp": {"Kp": 3, "Kd": 3, "Ki": 3, "accel_ff": 0},
    "ref": {"omega": 3, "zeta": 3},
    "los": {"delta": 0, "K1": 0, "k_kappa": 0, "u_low": 0},
    "low_level": {"Kp_r": 0, "Kp_s": 0, "Ki_s": 0, "ff": 0},
    "vpm": {"A_o": 0, "A_r": 0, "A_w0": 0, "d_w0": 0, "sensor_range": 0, "fov_deg": 0, "omega_max": 0, "alpha_max": 0,
            "min_gap": 0, "horizon": 0, "pass_margin": 0},
}


def resolve_gains(path: str) -> str:
    """The gains file ``path`` names: a file, or a shipped one by name (``vpm_tuned``, …,
    :func:`berthjax.shipped.gains_names`); else a one-line :class:`ScenarioError`."""
    if not os.path.exists(path) and shipped.gains_path(path) is not None:
        return shipped.gains_path(path)
    if os.path.isdir(path):
        raise ScenarioError(f"--gains {path!r} is a directory, not a gains file")
    if not os.path.isfile(path):
        names = ", ".join(shipped.gains_names()) or "none"
        raise ScenarioError(f"gains file not found: {path} (or the name of a shipped one: {names})")
    return path


def load_gains(path: str, gains):
    """Apply a gains file (TOML tables dp, ref, los, low_level, vpm, gmpc and a top-level wind_ff; a path, or
    the name of a shipped one such as ``vpm_tuned``, :func:`berthjax.shipped.gains_names`) to a
    :class:`berthjax.mission.MissionGains`; returns the new gains.  Unknown tables/keys, wrong
    lengths and non-finite or negative values are errors naming the file and key."""
    import jax.numpy as jnp

    path = resolve_gains(path)
    raw = _read_toml(path, "gains file")
    _no_huge_integer(path, raw)
    unknown = sorted(set(raw) - set(_GAIN_KEYS) - {"wind_ff", "meta", "gmpc"})
    if unknown:
        raise ScenarioError(f"{path}: unknown key '{unknown[0]}' (tables: {', '.join(_GAIN_KEYS)}, gmpc, wind_ff)")
    out = gains
    for table, keys in _GAIN_KEYS.items():
        if table not in raw:
            continue
        t = _table(path, table, raw[table], set(keys))
        sub = getattr(out, table)
        changes = {}
        for k, n in keys.items():
            if k not in t:
                continue
            v = t[k]
            if n:
                if not isinstance(v, list) or len(v) != n:
                    raise ScenarioError(f"{path}: '{table}.{k}' must be a list of {n} numbers")
                arr = [_num(path, f"{table}.{k}", x, nonneg=True) for x in v]
            else:
                arr = _num(path, f"{table}.{k}", v, nonneg=True)
            if k == "fov_deg":
                changes["fov"] = jnp.asarray(math.radians(arr), jnp.float32)
            elif k == "horizon" and not arr >= 0.01:
                raise ScenarioError(f"{path}: 'vpm.horizon' must be at least 0.01 s (got {arr})")
            else:
                changes[k] = jnp.asarray(arr, jnp.float32)
        out = out.replace(**{table: sub.replace(**changes)})
    if "wind_ff" in raw:
        out = out.replace(wind_ff=jnp.asarray(_num(path, "wind_ff", raw["wind_ff"], nonneg=True), jnp.float32))
    if "gmpc" in raw:  # overrides of the gradient MPC's cost (berthjax.gradient_mpc.TUNABLE; MissionGains.gmpc)
        from .gradient_mpc import TUNABLE

        t = _table(path, "gmpc", raw["gmpc"], set(TUNABLE))
        ov = dict(out.gmpc or {})
        for k in TUNABLE:
            if k in t:
                v = _num(path, f"gmpc.{k}", t[k], nonneg=True)
                if k == "soft" and not v > 0:
                    raise ScenarioError(f"{path}: 'gmpc.{k}' must be > 0 (got {v})")
                ov[k] = jnp.asarray(v, jnp.float32)
        out = out.replace(gmpc=ov or None)
    return out


def gains_to_toml(gains, comment: str = "") -> str:
    """Serialise the tunable gains of a MissionGains in the format :func:`load_gains` reads."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines.append(f"wind_ff = {float(gains.wind_ff)!r}")
    for table, keys in _GAIN_KEYS.items():
        sub = getattr(gains, table)
        lines.append(f"\n[{table}]")
        for k, n in keys.items():
            v = np.asarray(getattr(sub, "fov" if k == "fov_deg" else k), float)
            if k == "fov_deg":
                v = np.degrees(v)
            lines.append(f"{k} = {[float(x) for x in v]!r}" if n else f"{k} = {float(v)!r}")
    if getattr(gains, "gmpc", None):
        lines.append("\n[gmpc]")
        lines += [f"{k} = {float(np.asarray(v))!r}" for k, v in gains.gmpc.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------ writing
def _comment_text(line: str) -> str:
    """A comment line TOML accepts: control characters (but tab) shown as their escapes."""
    return "".join(c if c == "\t" or (ord(c) >= 32 and ord(c) != 127) else repr(c)[1:-1] for c in line)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # shortest repr: reads back to the same float64
    if isinstance(v, str):  # a TOML basic string: JSON's escapes are TOML's, plus DEL, which TOML escapes too
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def spec_to_toml(spec: MissionSpec, comment: str = "") -> str:
    """A scenario file that :func:`load_scenario` reads back into the same spec (floats exact)."""
    out = [f"# {_comment_text(line)}" for line in comment.splitlines()] if comment else []
    out.append(f"name = {_toml_value(spec.name)}")
    if spec.description:
        out.append(f"description = {_toml_value(spec.description)}")
    if spec.map is not None:
        out.append(f"map = {_toml_value(spec.map)}")
    out += [f"duration = {_toml_value(float(spec.duration))}", f"dt = {_toml_value(float(spec.dt))}",
            f"thrust_allocation = {_toml_value(spec.thrust_allocation)}", f"start_phase = {_toml_value(spec.start_phase)}"]
    if spec.allocation != "scale":
        out.append(f"allocation = {_toml_value(spec.allocation)}")
    if spec.avoidance != "harbour":
        out.append(f"avoidance = {_toml_value(spec.avoidance)}")
    if spec.block != 8:
        out.append(f"block = {int(spec.block)}")
    for table in ("start", "berth", "start_offset", "environment", "model", "planner", "mission", "montecarlo"):
        d = getattr(spec, table)
        if d:
            out.append(f"\n[{table}]")
            out += [f"{k} = {_toml_value(v)}" for k, v in d.items()]
    for n, e, r in spec.circles:
        out += ["\n[[obstacles]]", 'shape = "circle"', f"north = {_toml_value(float(n))}", f"east = {_toml_value(float(e))}",
                f"radius = {_toml_value(float(r))}"]
    for pts in spec.polygons:
        out += ["\n[[obstacles]]", 'shape = "polygon"', f"points = {_toml_value([[float(a), float(b)] for a, b in pts])}"]
    if spec.ship is not None:
        out.append("\n" + ship_table(spec.ship).rstrip("\n"))
    for ship in spec.traffic:
        out.append("\n[[traffic]]")
        out += [f"{k} = {_toml_value(float(ship[k]))}" for k in ("north", "east", "course_deg", "speed", "length", "beam")]
    return "\n".join(out) + "\n"
