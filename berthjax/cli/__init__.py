"""Command-line interface: a thin layer over the library, one module per command (``run``,
``demo``, ``plan``, ``tune``, ``montecarlo``, ``bench``, ``scenarios``, ``record``, ``identify``), each parsing its flags,
calling the library and writing its outputs.

Every user error (unknown scenario, unwritable output, bad flag) is one line on stderr and exit
status 2; outputs are written atomically (temp file + rename), so a failed run leaves no
half-written file.
"""

from __future__ import annotations

import argparse
import sys

from . import bench, demo, identify, map, montecarlo, plan, record, run, scenarios, tune
from .common import UserError

__all__ = ["main", "build_parser", "UserError"]

def one_line(message: str) -> str:
    """``message`` with its control characters escaped (a newline in a key, a file name or a value
    the user typed prints as ``\\n``): an error is always one line on the terminal."""
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in message)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's own convention too)
        raise UserError(message)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = _Parser(prog="berthjax", description="Differentiable simulator and auto-tuner for automated berthing.")
    p.add_argument("--version", action="version", version=f"berthjax {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for command in (run, demo, plan, tune, montecarlo, bench, scenarios, record, identify, map):
        command.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from ..compilation_cache import enable_compilation_cache

    # persist XLA compilations between runs (~/.cache/berthjax/jax, or $BERTHJAX_CACHE_DIR; "none"
    # disables it): a second `berthjax demo` then skips most of its compile time
    enable_compilation_cache()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            commands = ", ".join(parser._subparsers._group_actions[0].choices)  # noqa: SLF001 (argparse has no public accessor)
            print(parser.format_usage().strip(), file=sys.stderr)
            print(f"berthjax: error: a command is required ({commands}; 'berthjax COMMAND -h' for its flags)",
                  file=sys.stderr)
            return 2
        if getattr(args, "quiet", False):  # -q: no progress or summaries on stderr (errors still reach it, below)
            import contextlib
            import os

            with open(os.devnull, "w") as devnull, contextlib.redirect_stderr(devnull):
                return args.func(args)
        return args.func(args)
    except (UserError, ValueError) as e:  # the user's mistake, or invalid parameters found by the library
        print(f"berthjax: error: {one_line(str(e))}", file=sys.stderr)
        return 2
    except MemoryError:
        print("berthjax: error: out of memory (a smaller --batch, --chunk or --block needs less)", file=sys.stderr)
        return 2
    except RuntimeError as e:  # XLA's allocator failing is a RuntimeError (jax.errors.JaxRuntimeError), not a MemoryError
        if "RESOURCE_EXHAUSTED" not in str(e):
            raise
        print("berthjax: error: out of device memory (a smaller --batch, --chunk or --block needs less)", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `berthjax scenarios | head`: the reader left; say nothing more
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        print("berthjax: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
