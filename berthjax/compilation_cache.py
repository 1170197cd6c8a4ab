"""JAX's persistent compilation cache for berthjax programs.

A mission program takes 10–20 s to compile on 2 CPU cores; with the cache on, a second process
(a second ``berthjax demo``, a test worker, a Python session) loads the compiled program instead.
"""

from __future__ import annotations

import os
import sys

__all__ = ["enable_compilation_cache", "default_cache_dir"]


def default_cache_dir() -> str | None:
    """``$BERTHJAX_CACHE_DIR`` if set (``none`` = no cache: returns None), else ``~/.cache/berthjax/jax``."""
    path = os.environ.get("BERTHJAX_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "berthjax", "jax"))
    return None if path.lower() == "none" else path


def enable_compilation_cache(path: str | None = None, min_compile_time_s: float = 1.0) -> str | None:
    """Persist XLA compilations of programs that took at least ``min_compile_time_s`` to compile in
    ``path`` (default :func:`default_cache_dir`).  Returns the directory used, or None when the cache
    is off (``BERTHJAX_CACHE_DIR=none``) or cannot be used (an unwritable directory): berthjax then
    runs without it, recompiling each process's programs."""
    path = default_cache_dir() if path is None else path
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
        if "jax" not in sys.modules:
            # JAX reads these when it is first imported: a command that never needs JAX (`berthjax
            # plan`) does not pay the second of importing it just to configure its cache
            os.environ["JAX_COMPILATION_CACHE_DIR"] = path
            os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = repr(float(min_compile_time_s))
        else:
            import jax

            jax.config.update("jax_compilation_cache_dir", path)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_time_s))
    except (OSError, AttributeError, ValueError):
        return None
    return path
