"""berthjax.xla_cpu: importing berthjax selects XLA:CPU's loop emitters, unless the user chose
otherwise, and the two code generators fly the same ship to float32 rounding."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from berthjax import xla_cpu

pytestmark = pytest.mark.skipif(not xla_cpu.jaxlib_knows(), reason="this jaxlib has no loop emitters to select")

_PROBE = "import os, berthjax; print(os.environ.get('XLA_FLAGS', ''))"


def _python(code, stderr=None, **env_changes):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", xla_cpu.OPT_OUT)}
    env.update(env_changes)
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    if stderr is not None:
        stderr.append(p.stderr)
    return p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""


def test_this_suite_runs_the_code_generator_that_ships():
    assert xla_cpu.in_effect()


def test_import_adds_the_flag_and_respects_the_users_choice():
    assert _python(_PROBE).split() == [xla_cpu.FLAG]
    assert _python(_PROBE, XLA_FLAGS="--xla_force_host_platform_device_count=2").split() == [
        "--xla_force_host_platform_device_count=2", xla_cpu.FLAG]
    assert _python(_PROBE, XLA_FLAGS="--xla_cpu_use_fusion_emitters=true") == "--xla_cpu_use_fusion_emitters=true"
    assert _python(_PROBE, **{xla_cpu.OPT_OUT: "fusion"}) == ""
    err = []
    assert _python(_PROBE, stderr=err, **{xla_cpu.OPT_OUT: "fast"}).split() == [xla_cpu.FLAG]  # a typo: warned, the default kept
    assert "BERTHJAX_XLA_CPU='fast' is neither 'loop' nor 'fusion'" in err[0]
    # JAX already computing: XLA has read its flags, so berthjax leaves them as they are
    assert _python("import jax.numpy as jnp; jnp.ones(2).block_until_ready(); " + _PROBE) == ""


def test_both_code_generators_fly_the_same_ship_to_float32_rounding():
    code = """
import json
from berthjax.xla_cpu import in_effect
from berthjax.scenarios import dp_step
res = dp_step(duration=300.0)  # the thesis's DP sway step through thrust allocation: 3,000 steps
print(json.dumps({"loop": in_effect(), "x": res["trajectory"]["eta"][-1].tolist()}))
"""
    loop = json.loads(_python(code))
    fusion = json.loads(_python(code, **{xla_cpu.OPT_OUT: "fusion"}))
    assert loop["loop"] and not fusion["loop"]
    np.testing.assert_allclose(loop["x"], fusion["x"], rtol=1e-4, atol=1e-3)
