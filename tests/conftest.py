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


@pytest.fixture(scope="session")
def ship():
    return bj.Ship.default()

