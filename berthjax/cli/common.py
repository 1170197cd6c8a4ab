"""What every command shares: the one-line user error, atomic and pre-checked outputs, progress lines, the
result.json schema's null-filling, scenario-name resolution."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from typing import Callable

from ..results import json_clean as _json_clean  # noqa: F401 (the commands import it from here)
from ..results import result_json as _result_json  # noqa: F401


class UserError(Exception):
    """An error in what the user asked for: reported in one line, exit status 2."""


def _atomic_write(path: str, writer: Callable[[str], None]) -> None:
    """Write one output atomically (a temporary file beside it, renamed into place)."""
    directory = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(directory):
        raise UserError(f"output directory does not exist: {directory}")
    _write_together([(path, writer)])


def _write_together(files: list[tuple[str, Callable[[str], None]]], dirs: list[tuple[str, list[tuple[str, str]]]] = (),
                    say: Callable[[str], None] | None = None) -> None:
    """Write several outputs together or not at all: every file (``(path, writer(tmp))``) and
    folder (``(path, [(name, text), …])``) is first written in full beside its destination under a
    temporary name; only when all are written are they renamed into place.  A writer that fails
    (a figure that cannot be drawn, a full disk, Ctrl-C) leaves none of them behind."""
    import shutil

    staged: list[tuple[str, str, bool]] = []  # (temporary, destination, is a folder)
    try:
        for path, writer in files:
            if say is not None:
                say(f"  writing {path}")
            directory = os.path.dirname(os.path.abspath(path)) or "."
            fd, tmp = tempfile.mkstemp(dir=directory, prefix=".berthjax-", suffix=os.path.splitext(path)[1])
            os.close(fd)
            staged.append((tmp, path, False))
            writer(tmp)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file normal permissions
        for path, contents in dirs:
            tmp = tempfile.mkdtemp(dir=os.path.dirname(os.path.abspath(path)) or ".", prefix=".berthjax-")
            staged.append((tmp, path, True))
            for name, text in contents:
                with open(os.path.join(tmp, name), "w") as f:
                    f.write(text)
            os.chmod(tmp, 0o755)
    except BaseException:
        for tmp, _, is_dir in staged:
            shutil.rmtree(tmp, ignore_errors=True) if is_dir else (os.path.exists(tmp) and os.remove(tmp))
        raise
    for tmp, path, is_dir in staged:  # renames within one folder: nothing left to fail on
        if is_dir and os.path.isdir(path):
            shutil.rmtree(path)  # only ever a folder this command wrote before (checked before any work)
        os.replace(tmp, path)


OUTPUT_SUFFIXES = {"plot": (".png", ".pdf", ".svg"), "animate": (".gif",)}
"""The file types each figure flag writes (checked before any work)."""


def _check_output(path: str | None, opt: str) -> None:
    """Fail before any work if an output path cannot be written: empty, a directory (or ending in a
    separator), in a missing or read-only directory, or (for ``--plot``/``--animate``) of a type the
    figure cannot be written as."""
    if path is None:
        return
    if not path.strip():
        raise UserError(f"--{opt}: the path is empty")
    if os.path.isdir(path) or path.endswith((os.sep, "/")):
        raise UserError(f"--{opt} {path!r} is a directory, not a file")
    suffixes = OUTPUT_SUFFIXES.get(opt)
    if suffixes and not path.lower().endswith(suffixes):
        raise UserError(f"--{opt} {path!r}: write it as {' or '.join(suffixes)}")
    directory = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(directory):
        raise UserError(f"--{opt}: output directory does not exist: {directory}")
    if not os.access(directory, os.W_OK):
        raise UserError(f"--{opt}: output directory is not writable: {directory}")


def _check_outputs(args, opts: tuple[str, ...], inputs: tuple[str | None, ...] = ()) -> None:
    """:func:`_check_output` for each of the flags ``opts`` (argparse dests, ``truth_out`` for
    ``--truth-out``), and no two of them — nor an output and one of the ``inputs`` — naming the
    same file: the second write would replace the first, or the user's own input."""
    outputs = {}
    for opt in opts:
        flag = opt.replace("_", "-")
        _check_output(getattr(args, opt), flag)
        outputs[f"--{flag}"] = getattr(args, opt)
    _check_distinct(outputs, inputs)


def _check_distinct(outputs: dict[str, str | None], inputs: tuple[str | None, ...] = ()) -> None:
    """No two of the ``outputs`` (what → path) — nor an output and one of the ``inputs`` — naming the
    same file; else a one-line :class:`UserError`."""
    seen = {os.path.realpath(p): "the input" for p in inputs if p and os.path.isfile(p)}
    for what, path in outputs.items():
        if path is None:
            continue
        key = os.path.realpath(path)
        if key in seen:
            raise UserError(f"{what} {path!r} is also {seen[key]}: give each output its own file")
        seen[key] = what


def _check_count(flag: str, value: int, lo: int, hi: int, why: str = "") -> int:
    """``value`` if ``lo <= value <= hi``, else a one-line :class:`UserError` naming the flag, its
    value and the bound (checked before any work: these counts size allocations or run time)."""
    if not lo <= value <= hi:
        raise UserError(f"{flag} must be from {lo:,} to {hi:,}{f' ({why})' if why else ''}, got {value:,}")
    return value


def _resolve_scenario(name: str) -> tuple[str, str]:
    """('builtin', name) for a thesis scenario, ('mission', path) for a scenario file or a shipped one."""
    from ..scenario_file import shipped_scenarios
    from ..scenarios import SCENARIOS

    if name in SCENARIOS:
        return "builtin", name
    shipped = shipped_scenarios()
    if name in shipped:
        return "mission", shipped[name]
    if name.endswith(".toml") or os.path.exists(name):
        if os.path.isdir(name):
            raise UserError(f"{name} is a directory, not a scenario file")
        if not os.path.isfile(name):
            raise UserError(f"scenario file not found: {name}")
        return "mission", name
    known = sorted(SCENARIOS) + sorted(shipped)
    raise UserError(f"unknown scenario '{name}' (known: {', '.join(known)}; or a scenario .toml file)")


def _elapsed_eta(t0: float, frac: float) -> str:
    """'12 s elapsed, ETA 30 s' for a task started at perf_counter() t0 and ``frac`` done."""
    el = time.perf_counter() - t0
    eta = f"ETA {el / frac * (1 - frac):.0f} s" if 0.02 <= frac < 1.0 else ("done" if frac >= 1.0 else "ETA …")
    return f"{el:.0f} s elapsed, {eta}"


class _Progress:
    """A progress bar on stderr with elapsed time and ETA: redrawn in place on a terminal; off one
    (a log file, CI), one line per 10 % so the log stays short.  ``enabled=False`` draws nothing."""

    def __init__(self, label: str, enabled: bool | None = None, unit: str = "s"):
        self.label = label
        self.enabled = True if enabled is None else enabled
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.drawn = False
        self.next_decile = 0
        self.unit = unit

    def __call__(self, t: float, total: float, phase: str = "") -> None:
        if not self.enabled:
            return
        frac = min(1.0, t / total) if total > 0 else 1.0
        if not self.tty:
            if frac * 10 < self.next_decile and frac < 1.0:
                return
            self.next_decile = int(frac * 10) + 1
        el = time.perf_counter() - self.t0
        eta = f"ETA {el / frac * (1 - frac):4.0f} s" if 0.02 <= frac < 1.0 else ("done" if frac >= 1.0 else "ETA   …")
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        what = f"t = {t:5.0f}/{total:.0f} s" if self.unit == "s" else f"{int(t)}/{int(total)} {self.unit}"
        print(f"{self.label} [{bar}] {what}  {phase:9s} ({el:4.1f} s elapsed, {eta})", end="\r" if self.tty else "\n",
              file=sys.stderr, flush=True)
        self.drawn = True

    def close(self) -> None:
        if self.drawn and self.tty:
            print(file=sys.stderr)


def _json_writer(out: dict) -> Callable[[str], None]:
    """A writer of ``out`` as indented JSON (for :func:`_atomic_write` / :func:`_write_together`)."""
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(json.dumps(out, indent=2) + "\n")
    return write


def _text_writer(text: str) -> Callable[[str], None]:
    """A writer of ``text`` (for :func:`_atomic_write` / :func:`_write_together`)."""
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(text)
    return write


def _write_json(path: str, out: dict) -> None:
    _atomic_write(path, _json_writer(out))


def _summary(name: str, mode: str, out: dict) -> str:
    keys = ("turning_radius_m", "max_heading_deviation_deg", "berth_position_error_m", "berth_heading_error_deg",
            "time_to_berth_s", "cross_track_rms_m", "cross_track_steady_m", "min_clearance_m", "min_cpa_m")
    summary = ", ".join(f"{k} = {out[k]:.3g}" for k in keys if isinstance(out.get(k), (int, float)) and out.get(k) is not None)
    if isinstance(out.get("compliant"), bool):
        summary += f", COLREGS-compliant = {out['compliant']}"
    return f"{name} ({mode}): {out['status']}; {summary}"


def prep_label(path: str) -> str:
    return os.path.splitext(os.path.basename(path))[0]


def _parse_floats(text: str, n: tuple[int, ...], flag: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"{flag} expects comma-separated numbers, got '{text}'") from None
    if len(vals) not in n or not all(math.isfinite(v) for v in vals):
        raise UserError(f"{flag} expects {' or '.join(map(str, n))} finite numbers, got '{text}'")
    return vals


def _set_cpu_devices(n: int | None) -> None:
    """Split the host CPU into ``n`` JAX devices (default: one per core, at most 8) so that
    sharded batches use every core; must run before JAX starts its backend.  A user's own
    ``XLA_FLAGS=--xla_force_host_platform_device_count`` wins."""
    cores = os.cpu_count() or 1
    most = max(8, 4 * cores)  # XLA:CPU runs a thread per device: a thousand on two cores never meet at a collective
    if n is not None and not 1 <= n <= most:
        raise UserError(f"--devices must be from 1 to {most} on this machine (4 per core, at least 8), got {n}")
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    import jax

    n = min(8, cores) if n is None else n
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except (RuntimeError, AttributeError, ValueError):
        pass  # backend already up (library use) or an older jax: keep its devices


def _write_rows_csv(path: str, cols: dict) -> None:
    names = list(cols)
    with open(path, "w") as f:
        f.write("sample," + ",".join(names) + "\n")
        for i in range(len(cols[names[0]])):
            f.write(f"{i}," + ",".join(str(cols[k][i]) for k in names) + "\n")

