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

from . import control, identify, sea_trials, shiplog
from .allocation import Allocation, allocate, max_yaw_moment, pseudo_inverse
from .compilation_cache import enable_compilation_cache
from .control import Controller, Observation
from .dp import DPGains
from .environment import Environment
from .simulate import PlantState, Ship, StepReport, astype, rollout, rollout_open_loop, step, to_numpy
from .shiplog import ManoeuvreLog, read_log, write_log
from .thrusters import ThrusterParams, ThrusterState
from .vessel import VesselParams

__version__ = "0.1.0"

__all__ = [
    "Allocation",
    "Controller",
    "DPGains",
    "Observation",
    "control",
    "identify",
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
