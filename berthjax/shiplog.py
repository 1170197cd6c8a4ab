"""A ship's manoeuvring log: the CSV format :mod:`berthjax.identify` fits the model to.

One row per sample, one column per channel, a header line naming the channels; lines starting
with ``#`` are comments (the manoeuvre generators put their settings there).  A header cell is a
channel name, optionally followed by its unit in brackets (``thrust_port_cmd [kN]``); without a
unit the channel's SI unit below is assumed.  Units are converted on reading; a unit that does not
fit the channel (``north [deg]``) is an error.

==================  ======================================  ==================  ============
channel             meaning                                 default unit        also
==================  ======================================  ==================  ============
t                   time (strictly increasing)              s                   min
north, east         position of midships in NED             m                   km
heading             ψ, clockwise from north                 deg                 rad
u, v                surge / sway speed (speed log), {b}     m/s                 kn
r                   yaw rate (gyro)                         deg/s               rad/s
alpha_port_cmd,     azimuth angle set-points                deg                 rad
alpha_stbd_cmd
thrust_port_cmd,    thrust set-points (port, starboard      N                   kN, MN
thrust_stbd_cmd,    azimuth; tunnel: bollard thrust, +      
thrust_tunnel_cmd   to starboard)
alpha_port,         azimuth angle feedback                  deg                 rad
alpha_stbd
thrust_port, …      thrust feedback (…_stbd, …_tunnel)      N                   kN, MN
wind_speed          mean wind speed 10 m above the sea      m/s                 kn
wind_from           direction the wind blows from           deg                 rad
==================  ======================================  ==================  ============

Required: ``t``, ``north``, ``east``, ``heading`` and either the five set-point channels or the
five feedback channels (both may be present).  ``u``, ``v``, ``r`` and wind are optional.  An
empty cell in a measurement channel (η, ν) is a dropout: that sample of that channel is not used;
an empty time, set-point, feedback or wind cell is an error.  Samples may be irregular; an
interval longer than ``max_gap_s`` (default ten times the median interval) splits the record into
pieces that are fitted without continuity across the gap (the inputs during it are unknown).

Every error is one :class:`LogError` line naming the file, the line number and the column.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["LogError", "ManoeuvreLog", "CHANNELS", "read_log", "write_log", "pieces"]


class LogError(ValueError):
    """A malformed manoeuvring log (one line: file, line number, column, what is wrong)."""


_LENGTH = {"m": 1.0, "km": 1000.0}
_ANGLE = {"deg": math.pi / 180.0, "rad": 1.0}
_RATE = {"deg/s": math.pi / 180.0, "rad/s": 1.0}
_SPEED = {"m/s": 1.0, "kn": 1852.0 / 3600.0}
_FORCE = {"N": 1.0, "kN": 1e3, "MN": 1e6}
_TIME = {"s": 1.0, "min": 60.0}

# channel: (units accepted with their factor to SI, default unit, |bound| in SI after conversion)
CHANNELS: dict[str, tuple[dict, str, float]] = {
    "t": (_TIME, "s", 1e8),
    "north": (_LENGTH, "m", 1e6), "east": (_LENGTH, "m", 1e6), "heading": (_ANGLE, "deg", 4 * math.pi),
    "u": (_SPEED, "m/s", 20.0), "v": (_SPEED, "m/s", 20.0), "r": (_RATE, "deg/s", math.radians(10.0)),
    "alpha_port_cmd": (_ANGLE, "deg", 4 * math.pi), "alpha_stbd_cmd": (_ANGLE, "deg", 4 * math.pi),
    "thrust_port_cmd": (_FORCE, "N", 1e8), "thrust_stbd_cmd": (_FORCE, "N", 1e8), "thrust_tunnel_cmd": (_FORCE, "N", 1e8),
    "alpha_port": (_ANGLE, "deg", 4 * math.pi), "alpha_stbd": (_ANGLE, "deg", 4 * math.pi),
    "thrust_port": (_FORCE, "N", 1e8), "thrust_stbd": (_FORCE, "N", 1e8), "thrust_tunnel": (_FORCE, "N", 1e8),
    "wind_speed": (_SPEED, "m/s", 60.0), "wind_from": (_ANGLE, "deg", 4 * math.pi),
}
_ETA = ("north", "east", "heading")
_NU = ("u", "v", "r")
_CMD = ("alpha_port_cmd", "alpha_stbd_cmd", "thrust_port_cmd", "thrust_stbd_cmd", "thrust_tunnel_cmd")
_FB = ("alpha_port", "alpha_stbd", "thrust_port", "thrust_stbd", "thrust_tunnel")
_DROPOUT_OK = set(_ETA) | set(_NU)
MIN_ROWS = 10
MAX_BYTES = 512 * 2**20  # a log file is read whole; larger ones are refused before reading
MAX_ROWS = 2_000_000  # 23 days at 1 Hz; a larger file is refused before it is parsed


@dataclass(frozen=True)
class ManoeuvreLog:
    """A log in SI units (angles in rad), numpy arrays over the n samples.

    ``eta`` (n, 3) [N, E, ψ] and ``nu`` (n, 3) [u, v, r] hold NaN where a channel is absent or
    dropped out; ``cmd_alpha`` (n, 2), ``cmd_thrust`` (n, 3) the set-points and ``fb_alpha``,
    ``fb_thrust`` the feedback (None when not logged); ``wind_speed`` (m/s) and ``wind_towards``
    (rad, = from + π) None without wind.  ``meta``: the ``key = value`` comment lines."""

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    cmd_alpha: np.ndarray | None = None
    cmd_thrust: np.ndarray | None = None
    fb_alpha: np.ndarray | None = None
    fb_thrust: np.ndarray | None = None
    wind_speed: np.ndarray | None = None
    wind_towards: np.ndarray | None = None
    name: str = "log"
    meta: dict = field(default_factory=dict)

    @property
    def has_commands(self) -> bool:
        return self.cmd_alpha is not None

    @property
    def has_feedback(self) -> bool:
        return self.fb_alpha is not None

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _parse_header(where: str, cells: list[str]) -> list[tuple[str, float]]:
    out, seen = [], set()
    for cell in cells:
        text = cell.strip()
        unit = None
        if text.endswith("]") and "[" in text:
            text, unit = text[:-1].split("[", 1)
            text, unit = text.strip(), unit.strip()
        if text not in CHANNELS:
            raise LogError(f"{where}: line 1: unknown column {text!r} (known: {', '.join(CHANNELS)})")
        if text in seen:
            raise LogError(f"{where}: line 1: column {text!r} appears twice")
        seen.add(text)
        units, default, _ = CHANNELS[text]
        unit = default if unit is None else unit
        if unit not in units:
            raise LogError(f"{where}: line 1: column {text!r} has unit [{unit}]; it takes {', '.join(f'[{u}]' for u in units)}")
        out.append((text, units[unit]))
    names = {n for n, _ in out}
    for req in ("t",) + _ETA:
        if req not in names:
            raise LogError(f"{where}: line 1: the log needs a column {req!r}")
    for group, label in ((_CMD, "set-point"), (_FB, "feedback")):
        have = [c for c in group if c in names]
        if have and len(have) < len(group):
            missing = [c for c in group if c not in names]
            raise LogError(f"{where}: line 1: {label} columns are incomplete: {missing[0]!r} is missing")
    if not any(c in names for c in _CMD) and not any(c in names for c in _FB):
        raise LogError(f"{where}: line 1: the log needs the thruster set-points ({', '.join(_CMD)}) or their feedback")
    if ("wind_speed" in names) != ("wind_from" in names):
        raise LogError(f"{where}: line 1: wind needs both 'wind_speed' and 'wind_from'")
    return out


def read_log(source, name: str | None = None) -> ManoeuvreLog:
    """Read a log from a path (or a file-like object of text); see the module docstring."""
    if hasattr(source, "read"):
        where, text = name or "log", source.read()
    else:
        where = str(source)
        try:
            if os.path.getsize(source) > MAX_BYTES:
                raise LogError(f"{where}: larger than {MAX_BYTES // 2**20} MiB (split the log)")
            with open(source, encoding="utf-8") as f:
                text = f.read()
        except FileNotFoundError:
            raise LogError(f"{where}: no such file") from None
        except IsADirectoryError:
            raise LogError(f"{where}: is a directory, not a log file") from None
        except UnicodeDecodeError:
            raise LogError(f"{where}: not a text (UTF-8) CSV file") from None
        except OSError as e:
            raise LogError(f"{where}: cannot be read ({e.strerror})") from None
    meta, rows, header = {}, [], None
    for lineno, line in enumerate(io.StringIO(text), start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            if "=" in s:
                k, v = s[1:].split("=", 1)
                meta[k.strip()] = v.strip()
            continue
        cells = next(csv.reader([s]))
        if header is None:
            header = _parse_header(where, cells)
            continue
        if len(cells) != len(header):
            raise LogError(f"{where}: line {lineno}: {len(cells)} fields, the header has {len(header)}")
        rows.append((lineno, cells))
        if len(rows) > MAX_ROWS:
            raise LogError(f"{where}: more than {MAX_ROWS:,} data rows (split the log)")
    if header is None:
        raise LogError(f"{where}: empty (no header line)")
    if len(rows) < MIN_ROWS:
        raise LogError(f"{where}: {len(rows)} data rows; a fit needs at least {MIN_ROWS}")
    data = np.full((len(rows), len(header)), np.nan)
    for i, (lineno, cells) in enumerate(rows):
        for j, ((col, factor), cell) in enumerate(zip(header, cells)):
            c = cell.strip()
            if c == "":
                if col in _DROPOUT_OK:
                    continue
                raise LogError(f"{where}: line {lineno}: empty value in column {col!r}")
            try:
                x = float(c)
            except ValueError:
                raise LogError(f"{where}: line {lineno}: column {col!r}: {c!r} is not a number") from None
            x *= factor
            bound = CHANNELS[col][2]
            if not math.isfinite(x) or abs(x) > bound:
                raise LogError(f"{where}: line {lineno}: column {col!r}: {c} is outside ±{bound:g} (SI) or not finite")
            data[i, j] = x
    cols = {col: data[:, j] for j, (col, _) in enumerate(header)}
    t = cols["t"]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise LogError(f"{where}: line {rows[bad[0] + 1][0]}: time {t[bad[0] + 1]:g} s does not increase (previous row: {t[bad[0]]:g} s)")
    nan = np.full(len(rows), np.nan)

    def stack(names):
        return np.stack([cols.get(n, nan) for n in names], axis=1)

    eta = stack(_ETA)
    if not np.isfinite(eta[0]).all():
        raise LogError(f"{where}: line {rows[0][0]}: the first row needs north, east and heading (the fit starts there)")
    has_cmd, has_fb = "alpha_port_cmd" in cols, "alpha_port" in cols
    return ManoeuvreLog(
        t=t, eta=eta, nu=stack(_NU),
        cmd_alpha=stack(_CMD[:2]) if has_cmd else None, cmd_thrust=stack(_CMD[2:]) if has_cmd else None,
        fb_alpha=stack(_FB[:2]) if has_fb else None, fb_thrust=stack(_FB[2:]) if has_fb else None,
        wind_speed=cols["wind_speed"] if "wind_speed" in cols else None,
        wind_towards=(cols["wind_from"] + math.pi) if "wind_from" in cols else None,
        name=name or meta.get("manoeuvre", where), meta=meta,
    )


def write_log(path_or_file, log: ManoeuvreLog, comments: dict | None = None) -> None:
    """Write ``log`` in the documented format (SI except angles in degrees, rates in deg/s), with
    ``comments`` (and ``log.meta``) as ``# key = value`` lines.  NaN samples are written empty."""
    cols: list[tuple[str, np.ndarray, str]] = [("t [s]", log.t, "%.3f")]
    d = 180.0 / math.pi
    cols += [("north [m]", log.eta[:, 0], "%.3f"), ("east [m]", log.eta[:, 1], "%.3f"),
             ("heading [deg]", np.mod(log.eta[:, 2] * d, 360.0), "%.4f")]
    for k, name, fac, unit in ((0, "u", 1.0, "m/s"), (1, "v", 1.0, "m/s"), (2, "r", d, "deg/s")):
        if np.isfinite(log.nu[:, k]).any():
            cols.append((f"{name} [{unit}]", log.nu[:, k] * fac, "%.5f"))
    for prefix, alpha, thrust in (("_cmd", log.cmd_alpha, log.cmd_thrust), ("", log.fb_alpha, log.fb_thrust)):
        if alpha is not None:
            cols += [(f"alpha_port{prefix} [deg]", alpha[:, 0] * d, "%.4f"), (f"alpha_stbd{prefix} [deg]", alpha[:, 1] * d, "%.4f")]
            cols += [(f"thrust_{s}{prefix} [N]", thrust[:, i], "%.1f") for i, s in enumerate(("port", "stbd", "tunnel"))]
    if log.wind_speed is not None:
        cols += [("wind_speed [m/s]", log.wind_speed, "%.3f"), ("wind_from [deg]", np.mod((log.wind_towards - math.pi) * d, 360.0), "%.2f")]
    lines = [f"# {k} = {v}" for k, v in {**log.meta, **(comments or {})}.items()]
    lines.append(",".join(c[0] for c in cols))
    arrays = [np.asarray(c[1], dtype=float) for c in cols]
    for i in range(len(log.t)):
        lines.append(",".join("" if not math.isfinite(a[i]) else (fmt % a[i]) for (_, _, fmt), a in zip(cols, arrays)))
    text = "\n".join(lines) + "\n"
    if hasattr(path_or_file, "write"):
        path_or_file.write(text)
    else:
        with open(path_or_file, "w", encoding="utf-8") as f:
            f.write(text)


def pieces(log: ManoeuvreLog, max_gap_s: float | None = None) -> list[tuple[int, int]]:
    """Index ranges ``[(i0, i1), …]`` (rows i0 … i1 inclusive) of the log's gap-free pieces: an
    interval longer than ``max_gap_s`` (default ten times the median interval) ends a piece."""
    dt = np.diff(log.t)
    gap = 10.0 * float(np.median(dt)) if max_gap_s is None else float(max_gap_s)
    cuts = np.nonzero(dt > gap)[0]
    starts = np.concatenate([[0], cuts + 1])
    ends = np.concatenate([cuts, [len(log.t) - 1]])
    return [(int(a), int(b)) for a, b in zip(starts, ends) if b > a]
