"""Across hosts, for real on one machine: two processes, two CPU devices each, meeting through
``jax.distributed`` and the gloo collectives, run a Monte-Carlo study whose per-sample results equal
the same study run here in one process on one device, bit for bit (the README's multi-host example)."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SCENARIO = """map = "port"
duration = 20.0
start_phase = "berth"
[start]
north = 3640.0
east = 3300.0
heading_deg = 90.0
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_processes_give_the_single_process_study(tmp_path):
    from berthjax.montecarlo import MonteCarloSpec, run_montecarlo
    from berthjax.runner import prepare
    from berthjax.scenario_file import load_scenario

    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "two.json"
    port = str(_free_port())
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    procs = [subprocess.Popen([sys.executable, os.path.join(HERE, "distributed_worker.py"), "2", str(i), port, str(path), str(out)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT) for i in range(2)]
    try:
        logs = [p.communicate(timeout=400)[0].decode(errors="replace") for p in procs]
    finally:
        for p in procs:
            p.kill()
    assert all(p.returncode == 0 for p in procs), "\n".join(log[-3000:] for log in logs)
    two = json.loads(out.read_text())
    assert two["processes"] == 2 and two["devices"] == 4

    spec = load_scenario(str(path))
    one = run_montecarlo(prepare(spec), MonteCarloSpec.from_table(spec.montecarlo), 8, seed=3, chunk=8, block=2, mesh=None)
    assert two["status"] == one.status.tolist() and two["steps"] == one.steps.tolist()
    for k, v in one.metrics.items():
        np.testing.assert_array_equal(np.array([float(x) for x in two["metrics"][k]]), v, err_msg=k)
