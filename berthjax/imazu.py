"""The 22 Imazu encounter situations, scaled to this ship and harbour speeds.

Imazu (1987) proposed 22 standard situations for testing collision avoidance: one (cases 1–4),
two (5–11) or three (12–22) target ships on courses that, if no one manoeuvres, bring every
ship to the same point at the same time.  The original paper (in Japanese) is hard to obtain
and later transcriptions disagree in places; berthjax follows the version used by Sawada,
Sato & Majima (2021), "Automatic ship collision avoidance using deep reinforcement learning with
LSTM in continuous action spaces", J. Mar. Sci. Technol. 26, with the target courses as
transcribed from that paper in the open-source TUD_RL environments (github.com/MarWaltz/TUD_RL;
facts only, no code taken) in the transcription's later form, ``tud_rl/envs/_envs/MMG_Imazu.py``
(revision 92a34ba), which supersedes the earlier ``Imazu.py`` in one case: **case 12 has three
targets, on courses 180°, 315° and 350°** (the earlier form listed two, 315° and 350°), so that
cases 1–4 have one target, 5–11 two and 12–22 three:

* the own ship heads north (000°); every target's course (deg, clockwise from north) is listed
  below; targets marked *slow* are overtaken (same course as, or close to, the own ship's, at
  half its speed), the others sail at the own ship's speed;
* all ships would meet at one collision point after ``t_meet`` s.

Choices made here (documented because versions disagree):

* speeds: own ship and targets 4 m/s (the thesis's transit speed), overtaken targets 2 m/s;
  ``t_meet`` = 1200 s, so the own ship starts 4.8 km from the collision point — inside the
  6 km COLREGS assessment range, beyond the 3 km local space of the traffic VPM;
* targets are ships of the own ship's size (294 m × 37.9 m), as all ships are equal in Sawada
  et al.;
* in that transcription cases 5 and 8 list the same two courses (180°, 270°), as do cases 15
  and 22 (000° slow, 315°, 270°); they are kept as listed (they are then the same encounter),
  rather than invented.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["IMAZU", "imazu_case", "IMAZU_T_MEET_S"]

IMAZU_T_MEET_S = 1200.0

# case → tuple of (course_deg, slow) per target (Sawada et al. 2021; see the module docstring)
IMAZU: dict[int, tuple[tuple[float, bool], ...]] = {
    1: ((180.0, False),),
    2: ((270.0, False),),
    3: ((0.0, True),),
    4: ((45.0, False),),
    5: ((180.0, False), (270.0, False)),
    6: ((350.0, False), (315.0, False)),
    7: ((0.0, True), (315.0, False)),
    8: ((180.0, False), (270.0, False)),
    9: ((330.0, False), (270.0, False)),
    10: ((270.0, False), (15.0, False)),
    11: ((90.0, False), (330.0, False)),
    12: ((180.0, False), (315.0, False), (350.0, False)),  # the later transcription (module docstring)
    13: ((180.0, False), (10.0, False), (45.0, False)),
    14: ((350.0, False), (315.0, False), (270.0, False)),
    15: ((0.0, True), (315.0, False), (270.0, False)),
    16: ((45.0, False), (90.0, False), (270.0, False)),
    17: ((0.0, True), (10.0, False), (315.0, False)),
    18: ((225.0, False), (345.0, False), (330.0, False)),
    19: ((15.0, False), (345.0, False), (225.0, False)),
    20: ((0.0, True), (345.0, False), (270.0, False)),
    21: ((345.0, False), (15.0, False), (270.0, False)),
    22: ((0.0, True), (315.0, False), (270.0, False)),
}


def imazu_case(case: int, own_speed: float = 4.0, t_meet: float = IMAZU_T_MEET_S, speed: float | None = None,
               slow_speed: float | None = None, length: float = 294.0, beam: float = 37.9) -> list[dict]:
    """Target dicts (north, east (m), course_deg, speed (m/s), length, beam (m)) of Imazu case
    ``case`` (1–22) for an own ship starting at the origin heading north at ``own_speed`` m/s:
    each target starts where it reaches the collision point (own_speed · t_meet, 0) at t_meet s."""
    if case not in IMAZU:
        raise ValueError(f"Imazu case must be 1..22, got {case}")
    speed = own_speed if speed is None else speed
    slow_speed = 0.5 * own_speed if slow_speed is None else slow_speed
    meet = np.array([own_speed * t_meet, 0.0])
    out = []
    for course, slow in IMAZU[case]:
        u = slow_speed if slow else speed
        c = math.radians(course)
        start = meet - u * t_meet * np.array([math.cos(c), math.sin(c)])
        out.append(dict(north=float(start[0]), east=float(start[1]), course_deg=course, speed=u, length=length, beam=beam))
    return out
