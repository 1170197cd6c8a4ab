"""The distributions of a Monte-Carlo study: the ``[montecarlo]`` table of a scenario file.

Plain Python (no JAX), so that reading a scenario file does not load the study machinery;
:mod:`berthjax.montecarlo` draws the samples.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from .bounds import BoundError
from .bounds import check as check_bound
from .errors import ScenarioError

__all__ = ["MonteCarloSpec"]

_RANGE_KEYS = ("current_speed", "current_towards_deg", "wind_speed", "wind_from_deg", "gust_std")
_REL_KEYS = ("mass", "added_mass", "damping", "thrust")
MAX_RANDOM_OBSTACLES = 8
_STD_KEYS = ("start_position_std", "start_heading_std_deg", "start_speed_std", "obstacle_jitter_std")


@dataclass(frozen=True)
class MonteCarloSpec:
    """Distributions of a Monte-Carlo study (the ``[montecarlo]`` table; every key optional).

    Ranges ``[lo, hi]`` are uniform (a single number = fixed): ``current_speed`` (m/s),
    ``current_towards_deg``, ``wind_speed`` (m/s, 10 m height), ``wind_from_deg``, ``gust_std``
    (m/s; gust phases are uniform on [0°, 360°)).  Relative half-widths are uniform on
    [1 − x, 1 + x] (``mass``, ``added_mass``, ``damping``, ``thrust``).  Standard deviations of
    normal jitter: ``start_position_std`` (m, per axis), ``start_heading_std_deg``,
    ``start_speed_std`` (m/s, transit starts only), ``obstacle_jitter_std`` (m, per axis, per
    obstacle).  ``random_obstacles`` = N > 0 adds to every sample a random field of 1…N unforeseen
    obstacles (radius 20–80 m within ±120 m of the planned route,
    :func:`berthjax.obstacle_fields.draw_field`), drawn from the sample's own generator, and judges
    each sample passable or not (``berthjax montecarlo --random-obstacles N``); of them the fraction
    ``random_polygons`` (0–1, default 0: circles only) are convex polygons of 3–6 vertices
    (``--random-polygons F``).  A scenario whose table asks for random polygons has polygon slots in
    its world even where a sample drew none, so every sample — and every worst case written out,
    which keeps the key — runs the same program."""

    current_speed: tuple = (0.0, 0.3)
    current_towards_deg: tuple = (0.0, 360.0)
    wind_speed: tuple = (0.0, 10.0)
    wind_from_deg: tuple = (0.0, 360.0)
    gust_std: tuple = (0.0, 1.5)
    mass: float = 0.05
    added_mass: float = 0.10
    damping: float = 0.20
    thrust: float = 0.10
    start_position_std: float = 10.0
    start_heading_std_deg: float = 2.0
    start_speed_std: float = 0.1
    obstacle_jitter_std: float = 25.0
    random_obstacles: int = 0
    random_polygons: float = 0.0

    @staticmethod
    def keys() -> set[str]:
        return {f.name for f in fields(MonteCarloSpec)}

    @staticmethod
    def validate_table(where: str, t: dict) -> dict:
        """Check a ``[montecarlo]`` table (keys already checked); returns plain values."""
        out = {}
        for k, v in t.items():
            if k == "random_obstacles":
                if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_RANDOM_OBSTACLES:
                    raise ScenarioError(f"{where}: 'montecarlo.random_obstacles' must be an integer from 0 to {MAX_RANDOM_OBSTACLES}, got {v!r}")
                out[k] = int(v)
            elif k in _RANGE_KEYS:
                vs = v if isinstance(v, list) else [v, v]
                if len(vs) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in vs):
                    raise ScenarioError(f"{where}: 'montecarlo.{k}' must be a number or a [lo, hi] pair of finite numbers")
                lo, hi = float(vs[0]), float(vs[1])
                if hi < lo:
                    raise ScenarioError(f"{where}: 'montecarlo.{k}' has hi < lo ({lo}, {hi})")
                if (k.endswith("speed") or k == "gust_std") and lo < 0:
                    raise ScenarioError(f"{where}: 'montecarlo.{k}' must be >= 0")
                try:
                    lo, hi = (check_bound(f"montecarlo.{k}", x) for x in (lo, hi))
                except BoundError as e:
                    raise ScenarioError(f"{where}: {e}") from None
                out[k] = [lo, hi]
            else:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                    raise ScenarioError(f"{where}: 'montecarlo.{k}' must be a finite number >= 0, got {v!r}")
                try:
                    check_bound(f"montecarlo.{k}", v)
                except BoundError as e:
                    raise ScenarioError(f"{where}: {e}") from None
                if k == "random_polygons" and v > 1:
                    raise ScenarioError(f"{where}: 'montecarlo.random_polygons' is a fraction of the random obstacles, from 0 to 1, got {v!r}")
                if k in _REL_KEYS and v >= 1:
                    raise ScenarioError(f"{where}: 'montecarlo.{k}' is a relative half-width and must be < 1, got {v!r}")
                out[k] = float(v)
        return out

    @classmethod
    def from_table(cls, t: dict) -> "MonteCarloSpec":
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in t.items()})

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


SMALL_BLOCK, LARGE_BLOCK, LARGE_BLOCK_FROM = 32, 256, 4096


def default_block(samples: int) -> int:
    """``montecarlo``'s default block: 32 missions side by side, 256 for studies of 4,096 samples
    or more.  A block of 256 runs ~2× the vessel-steps per core of a block of 32 on XLA:CPU (each
    of the step's ~400 kernels then has 256 missions to work on; ``berthjax bench``), but a study
    pads to whole blocks per device and a worst case replays as a padded block, so small
    studies keep the small block.  Depends on the sample count only — never on the chunk or the
    device count, which must not change the results."""
    return LARGE_BLOCK if samples >= LARGE_BLOCK_FROM else SMALL_BLOCK
