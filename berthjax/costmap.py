"""Cost maps for the planner (OpenCV): obstacle dilation, distance transform, proximity weights.

* Dilation by a safety margin in metres (default: half the beam plus a safety
  distance), with an elliptical structuring element of that radius.
* Euclidean distance (m) from every free cell to the nearest obstacle of the
  dilated map (``cv2.distanceTransform``, precise L2 mask).
* Proximity weights w ≥ 1, multiplying edge lengths:
  ``inverse`` — thesis eq. 4.1, w = 1 + n / (p + d);
  ``exp``     — thesis eq. 4.2 with the base 1 made explicit, w = 1 + a·e^(−b·d);
  ``none``    — w = 1.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["CostMap", "dilate", "distance_to_obstacles", "proximity_weight", "build_costmap"]


def dilate(free: np.ndarray, margin_m: float, resolution: float) -> np.ndarray:
    """Free space after growing every obstacle by ``margin_m`` metres (bool)."""
    rad = int(np.ceil(margin_m / resolution))
    if rad <= 0:
        return free.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rad + 1, 2 * rad + 1))
    occ = (~free).astype(np.uint8)
    # outside the image is not land: the search itself never leaves the map
    grown = cv2.dilate(occ, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return grown == 0


def distance_to_obstacles(free: np.ndarray, resolution: float) -> np.ndarray:
    """Distance (m) from each cell centre to the nearest occupied cell (0 on obstacles)."""
    src = free.astype(np.uint8)
    d = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return d.astype(np.float64) * resolution


def proximity_weight(dist_m: np.ndarray, kind: str, a: float = 4.0, b: float = 0.05, n: float = 30.0, p: float = 5.0) -> np.ndarray:
    """w(d) ≥ 1 for distance d (m) to the nearest obstacle (eqs. 4.1 / 4.2)."""
    if kind == "none":
        return np.ones_like(dist_m)
    if kind == "inverse":
        return 1.0 + n / (p + dist_m)
    if kind == "exp":
        return 1.0 + a * np.exp(-b * dist_m)
    raise ValueError(f"unknown proximity weighting '{kind}' (none, inverse, exp)")


@dataclass
class CostMap:
    """What the search runs on: dilated free space, distances (m) and weights."""

    free: np.ndarray
    dist_m: np.ndarray
    weight: np.ndarray
    seconds: float


def build_costmap(raw_free: np.ndarray, resolution: float, margin_m: float, kind: str, **weights) -> CostMap:
    """Dilate, measure distances and weight, timing the whole (the thesis's 'cost map' step)."""
    t0 = time.perf_counter()
    free = dilate(raw_free, margin_m, resolution)
    dist = distance_to_obstacles(free, resolution)
    w = proximity_weight(dist, kind, **weights)
    return CostMap(free, dist, w, time.perf_counter() - t0)
