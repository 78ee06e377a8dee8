"""fuzzyquad: fuzzy-backstepping control of a planar quadruped robot.

Implements and verifies Shakourzadeh & Farrokhi, "Fuzzy-backstepping control of
quadruped robots": a nine-link sagittal model with contacts, impacts and geared DC
motors, and the tools around it.

>>> import fuzzyquad as fq
>>> robot = fq.load_robot("paper")
>>> round(robot.total_mass, 6)
54.0
"""

from . import control, model, sim, stability
from ._validate import preset_names
from ._version import __version__
from .config import Config, load_config, load_robot
from .control import Backstepping, FuzzyBackstepping
from .errors import (
    AnalysisError,
    ConfigError,
    FuzzyquadError,
    InputError,
    ReachError,
    SimulationFailed,
    SingularContactError,
    SingularContactWarning,
)
from .params import Contact, Links, Motors, Robot, robot_from_dict
from .sim import (
    SCENARIOS,
    ForcePulse,
    MassChange,
    SensorNoise,
    SimulationResult,
    TorquePulse,
    load_result,
    precompile,
    run_scenario,
    simulate,
)

__all__ = [
    "model",
    "control",
    "sim",
    "stability",
    "load_robot",
    "preset_names",
    "robot_from_dict",
    "Robot",
    "Links",
    "Motors",
    "Contact",
    "FuzzyquadError",
    "ConfigError",
    "InputError",
    "ReachError",
    "SingularContactError",
    "SingularContactWarning",
    "SimulationFailed",
    "AnalysisError",
    "__version__",
    "Config",
    "load_config",
    "FuzzyBackstepping",
    "Backstepping",
    "simulate",
    "run_scenario",
    "precompile",
    "SimulationResult",
    "load_result",
    "SCENARIOS",
    "MassChange",
    "TorquePulse",
    "ForcePulse",
    "SensorNoise",
]
