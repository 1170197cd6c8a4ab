"""The errors berthjax reports to its users: each carries a one-line message naming the file, key or
flag at fault (the CLI prints it and exits with status 2)."""

from __future__ import annotations

__all__ = ["ScenarioError"]


class ScenarioError(ValueError):
    """A scenario or gains file is missing, corrupt or inconsistent (one-line message)."""
