"""What berthjax ships besides code — harbour maps, mission scenarios, encounter files and tuned
gains files — found through :mod:`importlib.resources`, so that an installed wheel and a source
checkout (``pip install -e .``) find the same files.

In the repository they live in ``maps/``, ``scenarios/``, ``scenarios/encounters/`` and
``scenarios/gains/``; ``pyproject.toml`` installs them as the packages ``berthjax.shipped.maps``,
``berthjax.shipped.scenarios``, ``berthjax.shipped.scenarios.encounters`` and
``berthjax.shipped.gains``.  Every function returns real file-system paths (a map's TOML names its
PNG relative to itself), so berthjax must be installed unpacked, as pip always does.
"""

from __future__ import annotations

import importlib.resources
import os

__all__ = ["map_names", "map_path", "scenario_paths", "encounter_paths", "gains_names", "gains_path"]

_MAPS = "berthjax.shipped.maps"
_SCENARIOS = "berthjax.shipped.scenarios"
_ENCOUNTERS = "berthjax.shipped.scenarios.encounters"
_GAINS = "berthjax.shipped.gains"


def _tomls(package: str) -> dict[str, str]:
    """name → path of the ``*.toml`` files of one data package (sorted by name; {} if absent)."""
    try:
        root = importlib.resources.files(package)
    except ModuleNotFoundError:
        return {}
    out = {}
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if entry.is_file() and entry.name.endswith(".toml"):
            path = os.fspath(entry)  # a pathlib.Path for an unpacked install; anything else is unsupported
            out[entry.name[: -len(".toml")]] = path
    return out


def map_names() -> tuple[str, ...]:
    """Names of the shipped harbour maps (``rijeka``, ``port``, …)."""
    return tuple(_tomls(_MAPS))


def map_path(name: str) -> str | None:
    """Path of the shipped map ``name``'s TOML file, or None if no shipped map has that name."""
    return _tomls(_MAPS).get(name)


def scenario_paths() -> dict[str, str]:
    """Shipped mission scenario files, name → path (``demo``, ``port-ferry``, …)."""
    return _tomls(_SCENARIOS)


def encounter_paths() -> dict[str, str]:
    """Shipped open-water encounter files, name → path."""
    return _tomls(_ENCOUNTERS)


def gains_names() -> tuple[str, ...]:
    """Names of the shipped tuned gains files (``vpm_tuned``, ``pathfollow_tuned``, …)."""
    return tuple(_tomls(_GAINS))


def gains_path(name: str) -> str | None:
    """Path of the shipped gains file ``name``, or None."""
    return _tomls(_GAINS).get(name)
