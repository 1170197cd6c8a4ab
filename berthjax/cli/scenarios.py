"""``berthjax scenarios``: list the built-in and shipped scenarios."""

from __future__ import annotations

import argparse
import os


def cmd_scenarios(args: argparse.Namespace) -> int:
    from ..scenarios import SCENARIOS

    from ..scenario_file import shipped_scenarios

    for name, (desc, _) in SCENARIOS.items():
        print(f"{name:20s} {desc}")
    for name, path in shipped_scenarios().items():
        desc = "mission scenario file"
        try:
            import tomllib

            with open(path, "rb") as f:
                desc = tomllib.load(f).get("description", desc)
        except (OSError, ValueError):
            pass
        print(f"{name:20s} {desc} ({os.path.relpath(path)})")
    return 0


def register(sub) -> None:
    """Add ``berthjax scenarios`` and its flags to the subcommand parsers."""
    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.set_defaults(func=cmd_scenarios)
