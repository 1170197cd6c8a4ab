"""berthjax — a differentiable JAX simulator and auto-tuner for the automated
berthing of a large, fully actuated ship.

The plant (hull, thrusters, allocation) lives in small modules:
:mod:`berthjax.vessel`, :mod:`berthjax.thrusters`, :mod:`berthjax.allocation`,
:mod:`berthjax.environment`, and :mod:`berthjax.simulate` ties them into a
pure, jittable, differentiable step and ``lax.scan`` rollout.  Controllers follow one protocol,
:mod:`berthjax.control` (``init``/``step`` over pytrees), and close the loop through
:func:`berthjax.control.run`.  System identification — fitting the ship to logged manoeuvres —
is :mod:`berthjax.identify` (logs: :mod:`berthjax.shiplog`; sea trials that record them:
:mod:`berthjax.sea_trials`).
"""

import importlib

from . import xla_cpu as _xla_cpu

__version__ = "0.1.0"

# XLA:CPU's loop emitters for every program of this process (they compile a mission 20-45 % faster
# than the MLIR fusion emitters and run it about as fast; berthjax.xla_cpu has the measurements,
# says when it cannot apply, and how to keep XLA's default).  Only sets XLA_FLAGS: JAX is not imported here.
_xla_cpu.use_loop_emitters()

# Names are imported on first use (PEP 562): `import berthjax` — and so every `berthjax` command —
# does not import JAX until something needs it; `berthjax plan` (numpy, OpenCV, numba) never does.
_SUBMODULES = ("control", "identify", "sea_trials", "shiplog", "mission", "montecarlo", "runner", "scenario_file", "charts",
               "path_following", "avoidance", "dp", "reference_model", "vessel", "thrusters", "allocation", "simulate")
_NAMES = {
    "Allocation": "allocation", "allocate": "allocation", "max_yaw_moment": "allocation", "pseudo_inverse": "allocation",
    "enable_compilation_cache": "compilation_cache", "Controller": "control", "Observation": "control", "DPGains": "dp",
    "Environment": "environment", "PlantState": "simulate", "Ship": "simulate", "StepReport": "simulate", "astype": "simulate",
    "rollout": "simulate", "rollout_open_loop": "simulate", "step": "simulate", "to_numpy": "simulate",
    "ManoeuvreLog": "shiplog", "read_log": "shiplog", "write_log": "shiplog",
    "ThrusterParams": "thrusters", "ThrusterState": "thrusters", "VesselParams": "vessel",
}


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _NAMES:
        value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'berthjax' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))



__all__ = [
    "Allocation",
    "Controller",
    "DPGains",
    "Observation",
    "control",
    "identify",
    "mission",
    "montecarlo",
    "runner",
    "scenario_file",
    "charts",
    "sea_trials",
    "shiplog",
    "ManoeuvreLog",
    "read_log",
    "write_log",
    "Environment",
    "PlantState",
    "Ship",
    "StepReport",
    "ThrusterParams",
    "ThrusterState",
    "VesselParams",
    "allocate",
    "astype",
    "enable_compilation_cache",
    "max_yaw_moment",
    "pseudo_inverse",
    "rollout",
    "rollout_open_loop",
    "step",
    "to_numpy",
]
