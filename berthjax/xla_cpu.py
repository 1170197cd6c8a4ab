"""How XLA:CPU generates code for berthjax's programs: its loop emitters, not the MLIR fusion emitters.

Recent jaxlib releases compile each fused kernel on the CPU through MLIR (the "fusion
emitters").  berthjax's programs are hundreds of small fused element-wise kernels over blocks of 8
to 256 missions (a mission step is ~700 fusions), and for them the older loop emitters, still
selectable with XLA's ``--xla_cpu_use_fusion_emitters=false``, compile markedly faster and run
about as fast.  Measured on this project's 2-core x86_64 machine, jax/jaxlib 0.10.2, float32,
both code generators in one process, alternating (``experiments/bench_codegen.py``; four runs):

* compiling a mission segment (the demo with 16 obstacles, XLA's part after lowering): ×0.55–0.82
  of the fusion emitters' time, in every case and run;
* running it: one mission (a block of 8) ×1.00–1.10 as fast; 1,024 missions in blocks of 32
  ×1.01–1.05; 4,096 in blocks of 256 ×0.91–1.01, with the guidance at 1 Hz ×0.89–1.00 — a large
  Monte-Carlo study runs up to ~10 % slower, and ``BERTHJAX_XLA_CPU=fusion`` gives that back.

The test suite, compile-bound, is where it shows most (README, *Set-up*).  The two emitters order
some floating-point operations differently, so trajectories agree to float32 rounding, not bit
for bit: of the 960 numbers of ``experiments/fingerprint.py`` 892 are equal, 59 equal to float32
rounding and 9 differ by more (the most: pf-planned's largest cross-track error 346.2 → 348.3 m,
a path following that rounding moves), with every status the same.

:func:`use_loop_emitters` adds the flag to ``XLA_FLAGS`` for this process.  ``import berthjax``
calls it, so the library, the CLI and the tests fly the same code; it leaves ``XLA_FLAGS`` alone
where that already names the option (your choice stands), where ``BERTHJAX_XLA_CPU=fusion``
asks for the fusion emitters, where JAX's backends are already running (XLA reads its flags
once, when the first backend starts: import berthjax before computing anything with JAX), and
where the installed jaxlib does not know the flag (an XLA without the loop emitters aborts on an
unknown flag; there the fusion emitters are all there is).  GPU and TPU code is not affected.
"""

from __future__ import annotations

import glob
import importlib.util
import mmap
import os
import sys

__all__ = ["FLAG", "use_loop_emitters", "in_effect", "jaxlib_knows"]

FLAG = "--xla_cpu_use_fusion_emitters=false"
_NAME = FLAG[2:].split("=")[0]
OPT_OUT = "BERTHJAX_XLA_CPU"
"""Environment variable: ``fusion`` keeps XLA's default (the MLIR fusion emitters); ``loop`` or
unset, the loop emitters.  Any other value is warned about (one line) and read as ``loop``."""


def jaxlib_knows(name: str = _NAME) -> bool:
    """Whether the installed jaxlib's shared libraries contain the XLA option ``name`` (found
    without importing JAX: a memory-mapped search, ~10 ms)."""
    spec = importlib.util.find_spec("jaxlib")
    if spec is None or not spec.submodule_search_locations:
        return False
    needle = name.encode()
    for where in spec.submodule_search_locations:
        for path in glob.glob(os.path.join(where, "*.so")) + glob.glob(os.path.join(where, "*.dylib")):
            try:
                with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
                    if m.find(needle) >= 0:
                        return True
            except (OSError, ValueError):
                continue
    return False


def _backends_started() -> bool:
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):
        return True  # cannot tell: assume XLA has read its flags


def use_loop_emitters(environ=None) -> bool:
    """Add :data:`FLAG` to ``XLA_FLAGS`` in ``environ`` (default ``os.environ``) unless the user
    chose otherwise or it cannot take effect (see the module's docstring).  Returns whether it
    was added now or was already there."""
    environ = os.environ if environ is None else environ
    flags = environ.get("XLA_FLAGS", "")
    if _NAME in flags:
        return FLAG in flags.split()
    choice = environ.get(OPT_OUT, "").strip().lower()
    if choice not in ("", "loop", "fusion"):
        print(f"berthjax: warning: {OPT_OUT}={environ[OPT_OUT]!r} is neither 'loop' nor 'fusion'; using the loop emitters",
              file=sys.stderr)
    if choice == "fusion" or _backends_started() or not jaxlib_knows():
        return False
    environ["XLA_FLAGS"] = (flags + " " + FLAG).strip()
    return True


def in_effect(environ=None) -> bool:
    """Whether this process's ``XLA_FLAGS`` selects the loop emitters."""
    environ = os.environ if environ is None else environ
    return FLAG in environ.get("XLA_FLAGS", "").split()
