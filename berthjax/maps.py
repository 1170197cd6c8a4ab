"""Harbour maps: a TOML file beside a PNG image (numpy/OpenCV preprocessing).

File format (keys are a contract; unknown keys are an error)::

    image = "rijeka.png"      # 8-bit grey or colour PNG, relative to this file
    resolution = 1.5          # metres per pixel
    water = "black"           # navigable water is "black" or "white" (grey > 127 is white)
    origin = [0.0, 0.0]       # [north, east] (m) of the image's lower-left corner
    name = "Rijeka"           # optional, for titles
    [start]                   # optional default start pose
    north = 15.0
    east = 30.0
    heading_deg = 45.0        # clockwise from north
    speed = 4.0
    [berth]                   # optional default final berthing pose P_b^f
    north = 700.0
    east = 330.0
    heading_deg = 0.0
    [planner]                 # optional planner defaults (see berthjax.planner.PlannerOptions)
    safety_margin = 20.0

Image up is north, right is east.  Pixel (row r from the top, column c) has
its centre at north = origin[0] + (H − r − 0.5)·resolution,
east = origin[1] + (c + 0.5)·resolution.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from . import shipped as _shipped
from .bounds import MAX_IMAGE_PIXELS, BoundError, check_integers
from .bounds import check as check_bound

__all__ = ["MapError", "Pose", "HarbourMap", "load_map", "shipped_map_path"]


class MapError(ValueError):
    """A map file, or a pose on it, is unusable; the message names the file and key."""


@dataclass(frozen=True)
class Pose:
    """A pose in NED: north, east (m), heading (deg, clockwise from north), speed (m/s)."""

    north: float
    east: float
    heading_deg: float = 0.0
    speed: float = 0.0


@dataclass(frozen=True)
class HarbourMap:
    """A rasterised harbour.

    Attributes:
        free: (H, W) bool, True where the water is navigable (row 0 is the top = north edge).
        resolution: metres per pixel.
        origin: (north, east) in m of the image's lower-left corner.
        start, berth: default poses, or None.
        planner: extra planner options from the file's [planner] table.
        name, path: for messages and titles.
    """

    free: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    start: Pose | None = None
    berth: Pose | None = None
    planner: dict = field(default_factory=dict)
    name: str = "map"
    path: str = "<memory>"

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(east_min, east_max, north_min, north_max) in m, for imshow."""
        H, W = self.shape
        n0, e0 = self.origin
        return (e0, e0 + W * self.resolution, n0, n0 + H * self.resolution)

    def to_cell(self, north, east):
        """(row, col) of the pixel containing (north, east); may lie outside the image."""
        H, _ = self.shape
        col = np.floor((np.asarray(east) - self.origin[1]) / self.resolution).astype(int)
        row = H - 1 - np.floor((np.asarray(north) - self.origin[0]) / self.resolution).astype(int)
        return row, col

    def to_world(self, row, col):
        """(north, east) of a pixel's centre (m)."""
        H, _ = self.shape
        north = self.origin[0] + (H - np.asarray(row, float) - 0.5) * self.resolution
        east = self.origin[1] + (np.asarray(col, float) + 0.5) * self.resolution
        return north, east

    def inside(self, north: float, east: float) -> bool:
        e_lo, e_hi, n_lo, n_hi = self.extent_m
        if not (math.isfinite(north) and math.isfinite(east) and n_lo <= north <= n_hi and e_lo <= east <= e_hi):
            return False  # decided in metres first: a position 1e300 m away is never cast to a cell index
        r, c = self.to_cell(north, east)
        H, W = self.shape
        return bool(0 <= r < H and 0 <= c < W)

    def is_free(self, north: float, east: float, free: np.ndarray | None = None) -> bool:
        """Whether (north, east) is inside the map and on water (of ``free``, default the raw map)."""
        if not self.inside(north, east):
            return False
        r, c = self.to_cell(north, east)
        return bool((self.free if free is None else free)[r, c])

    def mirrored(self) -> "HarbourMap":
        """The map mirrored east–west (for symmetry tests): east → W·res − east + 2·origin_e."""
        W = self.shape[1]

        def m(p: Pose | None):
            if p is None:
                return None
            east = 2 * self.origin[1] + W * self.resolution - p.east
            return Pose(p.north, east, -p.heading_deg, p.speed)

        return HarbourMap(self.free[:, ::-1].copy(), self.resolution, self.origin, m(self.start), m(self.berth),
                          dict(self.planner), self.name + " (mirrored)", self.path)


_TOP_KEYS = {"image", "resolution", "water", "origin", "start", "berth", "name", "planner"}
_POSE_KEYS = {"start": {"north", "east", "heading_deg", "speed"}, "berth": {"north", "east", "heading_deg"}}
_PLANNER_KEYS = {"safety_margin", "connect", "proximity", "turn_penalty", "heading_aware", "min_turn_radius",
                 "prox_a", "prox_b", "prox_n", "prox_p", "approach_distance"}


def shipped_map_path(name: str) -> str | None:
    """The TOML file of the shipped map ``name`` (package data, :mod:`berthjax.shipped`), or None."""
    return _shipped.map_path(name)


def _number(path: str, key: str, value, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"{path}: '{key}' must be a number, got {value!r}")
    v = float(value)
    if positive and v <= 0:
        raise MapError(f"{path}: '{key}' must be > 0, got {value!r}")
    try:  # finite in float32 and inside the key's physical bound (berthjax.bounds)
        check_bound(key, v)
    except BoundError as e:
        raise MapError(f"{path}: {e}") from None
    return v


def _pose(path: str, table: str, raw) -> Pose:
    if not isinstance(raw, dict):
        raise MapError(f"{path}: [{table}] must be a table")
    unknown = set(raw) - _POSE_KEYS[table]
    if unknown:
        raise MapError(f"{path}: unknown key '{table}.{sorted(unknown)[0]}'")
    for k in ("north", "east"):
        if k not in raw:
            raise MapError(f"{path}: [{table}] needs '{k}'")
    vals = {k: _number(path, f"{table}.{k}", v) for k, v in raw.items()}
    if vals.get("speed", 0.0) < 0:
        raise MapError(f"{path}: '{table}.speed' must be >= 0")
    return Pose(vals["north"], vals["east"], vals.get("heading_deg", 0.0), vals.get("speed", 0.0))


def _png_size(path: str) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR chunk without decoding it (None for another format:
    OpenCV then decodes it and its size is checked after)."""
    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError:
        return None
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def load_map(path_or_name: str) -> HarbourMap:
    """Load a map from a TOML file, or a shipped map by name ('rijeka', 'rijeka-x10', 'port').

    Raises :class:`MapError` with a one-line message naming the file and key for a
    missing or corrupt file, an unknown key, a wrong type, or a map with no water.
    """
    path = path_or_name
    if not os.path.exists(path) and not path.endswith(".toml"):
        shipped = shipped_map_path(path)
        if shipped is None:
            raise MapError(f"no map file '{path}' and no shipped map of that name "
                           f"(shipped: {', '.join(_shipped.map_names()) or 'none found: is berthjax installed?'})")
        path = shipped
    if os.path.isdir(path):
        raise MapError(f"{path} is a directory, not a map file")
    if not os.path.isfile(path):
        raise MapError(f"map file not found: {path}")
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise MapError(f"{path}: not valid TOML ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MapError(f"{path}: cannot be read ({e})") from None
    try:
        check_integers(raw)
    except BoundError as e:
        raise MapError(f"{path}: {e}") from None
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        raise MapError(f"{path}: unknown key {sorted(unknown)[0]!r}")
    for k in ("image", "resolution"):
        if k not in raw:
            raise MapError(f"{path}: missing key '{k}'")
    if not isinstance(raw["image"], str):
        raise MapError(f"{path}: 'image' must be a string")
    res = _number(path, "resolution", raw["resolution"], positive=True)
    water = raw.get("water", "black")
    if water not in ("black", "white"):
        raise MapError(f"{path}: 'water' must be \"black\" or \"white\", got {water!r}")
    origin = raw.get("origin", [0.0, 0.0])
    if not (isinstance(origin, list) and len(origin) == 2):
        raise MapError(f"{path}: 'origin' must be [north, east]")
    origin_t = (_number(path, "origin[0]", origin[0]), _number(path, "origin[1]", origin[1]))
    planner = raw.get("planner", {})
    if not isinstance(planner, dict):
        raise MapError(f"{path}: [planner] must be a table")
    unknown = set(planner) - _PLANNER_KEYS
    if unknown:
        raise MapError(f"{path}: unknown key 'planner.{sorted(unknown)[0]}'")
    name = raw.get("name", os.path.splitext(os.path.basename(path))[0])
    if not isinstance(name, str):
        raise MapError(f"{path}: 'name' must be a string")

    img_path = os.path.join(os.path.dirname(os.path.abspath(path)), raw["image"])
    if not os.path.isfile(img_path):
        raise MapError(f"{path}: image file not found: {img_path}")
    import cv2

    size = _png_size(img_path)
    if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
        raise MapError(f"{path}: image {img_path} is {size[1]} x {size[0]} pixels, more than "
                       f"{MAX_IMAGE_PIXELS:,} (crop it, or draw it at a coarser resolution)")
    img = cv2.imread(img_path, cv2.IMREAD_GRAYSCALE)
    if img is None or img.size == 0:
        raise MapError(f"{path}: image {img_path} is missing, corrupt or not an image")
    if img.size > MAX_IMAGE_PIXELS:
        raise MapError(f"{path}: image {img_path} is {img.shape[1]} x {img.shape[0]} pixels, more than {MAX_IMAGE_PIXELS:,}")
    white = img > 127
    free = white if water == "white" else ~white
    if not free.any():
        raise MapError(f"{path}: the map has no navigable water ({water} pixels)")
    start = _pose(path, "start", raw["start"]) if "start" in raw else None
    berth = _pose(path, "berth", raw["berth"]) if "berth" in raw else None
    return HarbourMap(free=np.ascontiguousarray(free), resolution=res, origin=origin_t, start=start, berth=berth,
                      planner=dict(planner), name=name, path=path)
