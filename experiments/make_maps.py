"""Draw the shipped harbour maps with OpenCV polygons (run from the repository root):

    python experiments/make_maps.py

* ``rijeka`` — a hand-drawn approximation of Rijeka harbour at the thesis's
  planning size (236 × 526 px, 1.5 m/px): the city front along the north,
  three piers with basins between them, a breakwater in front of the piers
  joined to the shore in the east, the entrance to the west.  Start in the open
  water south-east of the breakwater, berth on the east face of the middle pier
  (like the thesis's Fig. 8.1: the path has to round the breakwater).
* ``port`` — a port sized for the 294 m ship (5 km × 4.5 km at 5 m/px): coast
  to the north and east, a mole and a breakwater forming a basin with a 500 m
  entrance, an islet in the approach, and a 1.8 km quay along the basin's
  north side.  The default harbour of ``berthjax demo``.

Water is black, land white.
"""

from __future__ import annotations

import os

import cv2
import numpy as np

HERE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "maps")  # the repository's maps/


def _poly(img, pts):
    cv2.fillPoly(img, [np.array(pts, np.int32)], 255)


def rijeka() -> np.ndarray:
    H, W = 236, 526
    img = np.zeros((H, W), np.uint8)
    # city front: an irregular shoreline in the north (x = col, y = row)
    _poly(img, [(0, 0), (525, 0), (525, 70), (470, 62), (400, 58), (330, 60), (250, 55), (170, 58), (90, 52), (0, 48)])
    # piers running south from the shore
    for x0, x1, y1 in ((118, 134, 118), (248, 266, 128), (378, 394, 116)):
        _poly(img, [(x0, 50), (x1, 50), (x1, y1), (x0, y1)])
    # breakwater, attached to the shore in the east, open to the west
    _poly(img, [(70, 150), (470, 150), (470, 156), (70, 156)])
    _poly(img, [(470, 60), (525, 66), (525, 160), (470, 156)])
    # a small marina mole in the west
    _poly(img, [(20, 48), (30, 48), (30, 96), (20, 96)])
    return img


def port() -> np.ndarray:
    res = 5.0
    H, W = 900, 1000
    img = np.zeros((H, W), np.uint8)

    def px(north, east):  # world (m) → (col, row) pixel corner
        return int(round(east / res)), int(round(H - north / res))

    # north coast and east coast
    _poly(img, [px(4500, 0), px(4500, 5000), px(1400, 5000), px(1600, 4600), px(2700, 4300), px(3750, 4250),
                px(3750, 2300), px(3800, 1500), px(3700, 700), px(3850, 0)])
    # mole on the basin's west side
    _poly(img, [px(3760, 2000), px(3760, 2100), px(2800, 2100), px(2800, 2000)])
    # breakwater, from the east coast westwards, leaving a 500 m entrance next to the mole
    _poly(img, [px(2730, 2600), px(2730, 4300), px(2680, 4300), px(2680, 2600)])
    # an islet in the approach
    c, r = px(1800, 2000)
    cv2.circle(img, (c, r), int(150 / res), 255, -1)
    return img


RIJEKA_TOML = """# Rijeka harbour, hand-drawn approximation at the thesis's planning size (experiments/make_maps.py)
name = "Rijeka (approximation)"
image = "rijeka.png"
resolution = 1.5
water = "black"
origin = [0.0, 0.0]

[start]
north = 30.75
east = 720.75
heading_deg = 270.0
speed = 4.0

[berth]
north = 203.25
east = 423.75
heading_deg = 0.0

[planner]
safety_margin = 12.0
turn_penalty = 30.0
approach_distance = 60.0
"""

PORT_TOML = """# A port for the 294 m ship: basin, 500 m entrance, islet in the approach, 1.8 km quay (experiments/make_maps.py)
name = "Port"
image = "port.png"
resolution = 5.0
water = "black"
origin = [0.0, 0.0]

[start]
north = 500.0
east = 800.0
heading_deg = 45.0
speed = 4.0

[berth]
north = 3722.0
east = 3300.0
heading_deg = 90.0

[planner]
safety_margin = 60.0
turn_penalty = 400.0
min_turn_radius = 300.0
"""


def main():
    for name, img, toml in (("rijeka", rijeka(), RIJEKA_TOML), ("port", port(), PORT_TOML)):
        cv2.imwrite(os.path.join(HERE, f"{name}.png"), img)
        with open(os.path.join(HERE, f"{name}.toml"), "w") as f:
            f.write(toml)
        print(f"wrote maps/{name}.png ({img.shape[0]}x{img.shape[1]}) and maps/{name}.toml")


if __name__ == "__main__":
    main()
