"""The typed tables of a scenario: ``[start]``, ``[berth]``, ``[start_offset]``, ``[[traffic]]``,
``[environment]``, ``[model]``, ``[mission]``, ``[planner]`` and ``[montecarlo]``.

Each table is a frozen value that remembers which keys were given (a key not given takes the
library's default when the mission is prepared) and is validated once, here, however it is made:
read from a scenario file (:func:`berthjax.scenario_file.load_scenario`), or set from Python — a
:class:`~berthjax.scenario_file.MissionSpec` turns a plain dict assigned to one of these fields
into its table, with the same checks and the same one-line :class:`ScenarioError` naming the key.
They are read-only mappings of the given keys (``dict(spec.environment)``, ``spec.model.get("mass",
1.0)``, ``**spec.planner`` work), and the environment and model tables have typed attributes
(``spec.environment.wind_speed`` in m/s, None when not given).

* :class:`EnvironmentTable` — current (m/s, direction it sets towards in degrees), wind (m/s at
  10 m, direction it blows from in degrees), gust standard deviation (m/s) and the 8 gust phases
  (degrees; :mod:`berthjax.uncertainty`);
* :class:`ModelTable` — the true plant's scale factors against the controllers' nominal model
  (mass, added mass, damping, thrust; :class:`berthjax.uncertainty.ModelError`), each > 0;
* :class:`MissionTable` — overrides of :class:`berthjax.mission.MissionParams` fields (SI units as
  there; ``guidance_every`` a whole number of steps), applied by :meth:`MissionTable.apply`;
* :class:`StartTable`, :class:`BerthTable`, :class:`StartOffsetTable` — poses (north, east in m,
  heading in degrees, speed in m/s); :class:`TrafficShip` (in a :class:`TrafficList`) — another
  ship's position, course, speed and hull; :class:`MonteCarloTable` — a study's distributions;
* :class:`PlannerTable` — overrides of :class:`berthjax.planner.PlannerOptions` over the map's own
  ``[planner]`` table, turned into options by :meth:`PlannerTable.options` (validated there against
  the map's extent).

The number and table checks every scenario table shares (:func:`number`, :func:`table`) live here too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from .bounds import BoundError
from .bounds import check as check_bound
from .errors import ScenarioError

__all__ = ["EnvironmentTable", "ModelTable", "MissionTable", "PlannerTable", "StartTable", "BerthTable", "StartOffsetTable",
           "TrafficShip", "TrafficList", "MonteCarloTable", "MAX_TRAFFIC", "TABLES", "OPTIONAL_TABLES", "number", "table", "check_guidance_every",
           "GUIDANCE_SEGMENT"]


GUIDANCE_SEGMENT = 1000
"""Steps per scanned segment of run / montecarlo (100 s at dt = 0.1 s): ``mission.guidance_every``
must divide it."""


def check_guidance_every(where: str, v, name: str = "'mission.guidance_every'") -> int:
    """``guidance_every`` (the scenario's ``[mission]`` key or ``--guidance-every``): a whole number
    of steps ≥ 1 that divides the scanned segment; else a :class:`ScenarioError` naming ``where``."""
    if isinstance(v, bool) or not isinstance(v, int) or v < 1 or GUIDANCE_SEGMENT % v:
        raise ScenarioError(f"{where}: {name} must be a whole number of steps >= 1 that divides "
                            f"{GUIDANCE_SEGMENT}, got {v!r}")
    return int(v)


def number(where: str, key: str, v, positive: bool = False, nonneg: bool = False) -> float:
    """``v`` as a float if it is a finite number (not a bool) within ``key``'s physical bound
    (:mod:`berthjax.bounds`), > 0 with ``positive``, ≥ 0 with ``nonneg``; else a one-line
    :class:`ScenarioError` naming ``where`` and ``key``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{where}: '{key}' must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(f"{where}: '{key}' must be finite, got {v!r}")
    if positive and x <= 0:
        raise ScenarioError(f"{where}: '{key}' must be > 0, got {v!r}")
    if nonneg and x < 0:
        raise ScenarioError(f"{where}: '{key}' must be >= 0, got {v!r}")
    try:  # finite in float32 (the simulator computes in float32) and inside the key's physical bound
        check_bound(key, x)
    except BoundError as e:
        raise ScenarioError(f"{where}: {e}") from None
    return x


def table(where: str, key: str, raw, allowed: set[str], required: tuple[str, ...] = ()) -> dict:
    """``raw`` if it is a table (a mapping) of ``allowed`` keys holding every ``required`` one."""
    if not isinstance(raw, Mapping):
        raise ScenarioError(f"{where}: [{key}] must be a table")
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key '{key}.{unknown[0]}' (allowed: {', '.join(sorted(allowed))})")
    for r in required:
        if r not in raw:
            raise ScenarioError(f"{where}: [{key}] needs '{r}'")
    return dict(raw)


class _GivenFields(Mapping):
    """A frozen dataclass of optional fields as the mapping of the fields that were given (not None)."""

    def __getitem__(self, k):
        v = getattr(self, k, None) if k in self._names() else None
        if v is None:
            raise KeyError(k)
        return v

    def __iter__(self):
        return (k for k in self._names() if getattr(self, k) is not None)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    @classmethod
    def _names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def __eq__(self, other) -> bool:  # as a mapping: equal to any mapping (a dict) of the same given keys and values
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __hash__(self) -> int:
        return hash(tuple(self.items()))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.items())})"


@dataclass(frozen=True, eq=False, repr=False)
class EnvironmentTable(_GivenFields):
    """``[environment]``: current_speed (m/s), current_towards_deg, wind_speed (m/s), wind_from_deg,
    gust_std (m/s), gust_phases_deg (8 numbers); None = not given (calm, no gusts, the default phases)."""

    current_speed: float | None = None
    current_towards_deg: float | None = None
    wind_speed: float | None = None
    wind_from_deg: float | None = None
    gust_std: float | None = None
    gust_phases_deg: tuple[float, ...] | None = None

    @classmethod
    def parse(cls, where: str, raw) -> "EnvironmentTable":
        from .uncertainty import N_GUST

        t = table(where, "environment", raw, set(cls._names()))
        kw = {}
        for k, v in t.items():
            if k == "gust_phases_deg":
                if not isinstance(v, (list, tuple)) or len(v) != N_GUST:
                    raise ScenarioError(f"{where}: 'environment.gust_phases_deg' must be a list of {N_GUST} numbers")
                kw[k] = tuple(number(where, "environment.gust_phases_deg", x) for x in v)
            else:
                kw[k] = number(where, f"environment.{k}", v, nonneg=k.endswith("speed") or k == "gust_std")
        return cls(**kw)


@dataclass(frozen=True, eq=False, repr=False)
class ModelTable(_GivenFields):
    """``[model]``: the true plant's scale factors mass, added_mass, damping, thrust (> 0; None = 1)."""

    mass: float | None = None
    added_mass: float | None = None
    damping: float | None = None
    thrust: float | None = None

    @classmethod
    def parse(cls, where: str, raw) -> "ModelTable":
        t = table(where, "model", raw, set(cls._names()))
        return cls(**{k: number(where, f"model.{k}", v, positive=True) for k, v in t.items()})

    def factors(self) -> tuple[float, float, float, float]:
        """(mass, added_mass, damping, thrust), 1 where not given."""
        return tuple(float(self.get(k, 1.0)) for k in self._names())


class _Overrides(Mapping):
    """A frozen, validated mapping of overrides of a dataclass's fields (the order given)."""

    __slots__ = ("_items",)

    def __init__(self, items=()):
        object.__setattr__(self, "_items", tuple(items))

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is frozen")

    def __getitem__(self, k):
        for key, v in self._items:
            if key == k:
                return v
        raise KeyError(k)

    def __iter__(self):
        return (k for k, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other) -> bool:  # as a mapping: equal to any mapping (a dict) of the same keys and values
        return isinstance(other, Mapping) and dict(self._items) == dict(other)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._items)))

    def __reduce__(self):
        return type(self), (self._items,)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({dict(self._items)!r})"


class MissionTable(_Overrides):
    """``[mission]``: overrides of :class:`berthjax.mission.MissionParams` (every field but
    ``look_ahead``; positive numbers in the field's SI unit, ``guidance_every`` a whole number of
    steps that divides the scanned segment, :func:`check_guidance_every`)."""

    __slots__ = ()

    @classmethod
    def parse(cls, where: str, raw) -> "MissionTable":
        from .mission import MissionParams

        allowed = {f.name for f in fields(MissionParams) if f.name != "look_ahead"}
        t = table(where, "mission", raw, allowed)
        return cls((k, check_guidance_every(where, v) if k == "guidance_every" else number(where, f"mission.{k}", v, positive=True))
                   for k, v in t.items())

    def apply(self, params):
        """``params`` (a :class:`~berthjax.mission.MissionParams`) with these overrides."""
        import jax.numpy as jnp

        if not self:
            return params
        return params.replace(**{k: (int(v) if k == "guidance_every" else jnp.asarray(v, jnp.float32)) for k, v in self.items()})


class PlannerTable(_Overrides):
    """``[planner]``: overrides of :class:`berthjax.planner.PlannerOptions` over the map's table
    (checked against the options' rules and the map's extent by :meth:`options`)."""

    __slots__ = ()

    @classmethod
    def parse(cls, where: str, raw) -> "PlannerTable":
        from .planner import PlannerOptions

        t = table(where, "planner", raw, {f.name for f in fields(PlannerOptions)})
        return cls(t.items())

    def options(self, harbour, ship_beam: float | None = None):
        """The planner options of a mission on ``harbour``: the defaults (the dilation from
        ``ship_beam``, m), the map's ``[planner]`` table, then these."""
        from .planner import PlannerOptions

        return PlannerOptions.for_map(harbour, ship_beam=ship_beam, **self)


@dataclass(frozen=True, eq=False, repr=False)
class StartTable(_GivenFields):
    """``[start]``: where the mission starts — north, east (m; both required), heading_deg, speed
    (m/s, ≥ 0); what is not given comes from the map's start (heading, speed 0 without one)."""

    north: float | None = None
    east: float | None = None
    heading_deg: float | None = None
    speed: float | None = None

    KEY = "start"

    @classmethod
    def parse(cls, where: str, raw):
        t = table(where, cls.KEY, raw, set(cls._names()), ("north", "east"))
        return cls(**{k: number(where, f"{cls.KEY}.{k}", v, nonneg=(k == "speed")) for k, v in t.items()})


@dataclass(frozen=True, eq=False, repr=False)
class BerthTable(_GivenFields):
    """``[berth]``: the final berthing pose P_b^f — north, east (m; both required), heading_deg
    (the quay's heading; the map's when not given)."""

    north: float | None = None
    east: float | None = None
    heading_deg: float | None = None

    @classmethod
    def parse(cls, where: str, raw) -> "BerthTable":
        t = table(where, "berth", raw, set(cls._names()), ("north", "east"))
        return cls(**{k: number(where, f"berth.{k}", v) for k, v in t.items()})


@dataclass(frozen=True, eq=False, repr=False)
class StartOffsetTable(_GivenFields):
    """``[start_offset]``: how far the ship really starts from ``[start]`` (the plan is made from
    ``[start]``) — north, east (m), heading_deg, speed (m/s); each optional, signed."""

    north: float | None = None
    east: float | None = None
    heading_deg: float | None = None
    speed: float | None = None

    @classmethod
    def parse(cls, where: str, raw) -> "StartOffsetTable":
        t = table(where, "start_offset", raw, set(cls._names()))
        return cls(**{k: number(where, f"start_offset.{k}", v) for k, v in t.items()})


@dataclass(frozen=True, eq=False, repr=False)
class TrafficShip(_GivenFields):
    """One ``[[traffic]]`` ship, sailing at constant course and speed: north, east (m), course_deg,
    speed (m/s, ≥ 0) — all four required — and its hull's length and beam (m, > 0; 200 and 30 m
    when not given, so both are always set)."""

    north: float | None = None
    east: float | None = None
    course_deg: float | None = None
    speed: float | None = None
    length: float | None = None
    beam: float | None = None

    @classmethod
    def parse(cls, where: str, raw, key: str = "traffic") -> "TrafficShip":
        t = table(where, key, raw, set(cls._names()), ("north", "east", "course_deg", "speed"))
        return cls(north=number(where, f"{key}.north", t["north"]), east=number(where, f"{key}.east", t["east"]),
                   course_deg=number(where, f"{key}.course_deg", t["course_deg"]),
                   speed=number(where, f"{key}.speed", t["speed"], nonneg=True),
                   length=number(where, f"{key}.length", t.get("length", 200.0), positive=True),
                   beam=number(where, f"{key}.beam", t.get("beam", 30.0), positive=True))


class TrafficList(tuple):
    """``[[traffic]]``: the other ships, a tuple of :class:`TrafficShip` (at most
    :data:`MAX_TRAFFIC`); a list of dicts assigned to a MissionSpec is validated into one."""

    def __eq__(self, other) -> bool:  # equal to any list or tuple of the same ships (dicts or tables)
        return isinstance(other, (list, tuple)) and len(self) == len(other) and all(a == b for a, b in zip(self, other))

    def __ne__(self, other) -> bool:
        return not self == other

    __hash__ = tuple.__hash__

    @classmethod
    def parse(cls, where: str, raw) -> "TrafficList":
        if not isinstance(raw, (list, tuple)):
            raise ScenarioError(f"{where}: 'traffic' must be an array of tables ([[traffic]])")
        if len(raw) > MAX_TRAFFIC:
            raise ScenarioError(f"{where}: at most {MAX_TRAFFIC} [[traffic]] ships, got {len(raw):,}")
        return cls(o if isinstance(o, TrafficShip) else TrafficShip.parse(where, o, f"traffic[{i}]") for i, o in enumerate(raw))


MAX_TRAFFIC = 16
"""Other ships in one scenario at most (the SB-MPC evaluates every candidate manoeuvre against each)."""


class MonteCarloTable(_Overrides):
    """``[montecarlo]``: the distributions of ``berthjax montecarlo`` (the fields of
    :class:`berthjax.montecarlo_spec.MonteCarloSpec`; ranges as [lo, hi] pairs, a number for a
    fixed value), checked by :meth:`MonteCarloSpec.validate_table`."""

    __slots__ = ()

    @classmethod
    def parse(cls, where: str, raw) -> "MonteCarloTable":
        from .montecarlo_spec import MonteCarloSpec

        return cls(MonteCarloSpec.validate_table(where, table(where, "montecarlo", raw, MonteCarloSpec.keys())).items())


TABLES = {"environment": EnvironmentTable, "model": ModelTable, "mission": MissionTable, "planner": PlannerTable,
          "start": StartTable, "berth": BerthTable, "start_offset": StartOffsetTable, "traffic": TrafficList,
          "montecarlo": MonteCarloTable}
"""The MissionSpec fields that hold a typed table, and its type."""

OPTIONAL_TABLES = ("start", "berth")
"""Tables whose absence (None) means something: the map's start / berth."""
