"""One process of the two-process Monte-Carlo study in tests/test_distributed.py (not a test itself):
``python tests/distributed_worker.py N_PROCESSES PROCESS_ID PORT SCENARIO OUT.json``.  Each process
owns two CPU devices; the processes meet through ``jax.distributed`` and XLA:CPU's gloo collectives."""

import json
import os
import sys

n_proc, pid, port, scenario, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_cpu_collectives_implementation", "gloo")
jax.distributed.initialize(f"localhost:{port}", num_processes=n_proc, process_id=pid)

from berthjax.montecarlo import MonteCarloSpec, device_mesh, run_montecarlo  # noqa: E402
from berthjax.runner import prepare  # noqa: E402
from berthjax.scenario_file import load_scenario  # noqa: E402

spec = load_scenario(scenario)
prep = prepare(spec)
res = run_montecarlo(prep, MonteCarloSpec.from_table(spec.montecarlo), 8, seed=3, chunk=8, block=2, mesh=device_mesh())
if jax.process_index() == 0:
    with open(out, "w") as f:
        json.dump({"devices": jax.device_count(), "processes": jax.process_count(), "status": res.status.tolist(),
                   "steps": res.steps.tolist(), "metrics": {k: [repr(float(x)) for x in v] for k, v in res.metrics.items()}}, f)
jax.distributed.shutdown()
