import os

# Tests run on the CPU; keep XLA from grabbing every core's worth of threads per test.
os.environ.setdefault("JAX_PLATFORMS", "cpu")

from hypothesis import settings  # noqa: E402

# CI runs reproducibly (the same examples every run); local runs keep exploring.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import berthjax as bj  # noqa: E402
from berthjax.compilation_cache import enable_compilation_cache  # noqa: E402

# The suite is compile-bound: share the CLI's persistent XLA cache ($BERTHJAX_CACHE_DIR, "none" to
# disable) from the first test on, so a program compiled once — here, in a CLI subprocess, or in
# the other xdist worker — is not compiled again.
enable_compilation_cache()


@pytest.fixture(scope="session")
def ship():
    return bj.Ship.default()



@pytest.fixture
def cli():
    """``run(argv, cwd)``: the command line in this process, in directory ``cwd``, as the console
    script runs it — returns (exit status, stdout, stderr); argparse's own exits count as the
    status.  (A fresh interpreter per error case costs ~2.5 s of imports; one test in
    ``test_cli.py`` still runs the real ``python -m berthjax.cli`` entry point.)"""
    import contextlib
    import io

    from berthjax.cli import main

    def run(argv, cwd):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.chdir(cwd), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main([str(a) for a in argv])
            except SystemExit as e:
                rc = e.code
        return rc, out.getvalue(), err.getvalue()

    return run


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` (each compiles a mission-sized program or runs a long mission) run
    first: the two xdist workers then end on short tests instead of one waiting on the other's
    last long one.  ``pytest -m "not slow"`` leaves them out for a quick check.  Tests marked
    ``primes_cache`` go first of all: later tests of their xdist group load what they compiled
    from the persistent cache instead of compiling it again."""
    items.sort(key=lambda item: (item.get_closest_marker("slow") is None, item.get_closest_marker("primes_cache") is None))
