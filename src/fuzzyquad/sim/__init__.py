"""Simulation: the compiled closed loop, its verdict rules, scenarios and results.

Data flow: parameters -> model -> control -> **simulation** -> analyses and report.
"""

from .compilation import precompile
from .driver import run_scenario, simulate
from .result import SimulationResult, load_result
from .scenario import SCENARIOS, ForcePulse, MassChange, Scenario, SensorNoise, TorquePulse
from .status import EVENT_NAMES, FAILURE_STATUSES, STATUS_NAMES

__all__ = [
    "simulate",
    "run_scenario",
    "precompile",
    "SimulationResult",
    "load_result",
    "SCENARIOS",
    "Scenario",
    "MassChange",
    "TorquePulse",
    "ForcePulse",
    "SensorNoise",
    "STATUS_NAMES",
    "EVENT_NAMES",
    "FAILURE_STATUSES",
]
