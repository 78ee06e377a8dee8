"""Control: the gait planner (Sect. 3), the fuzzy gain scheduler (eq 42) and the
backstepping controllers with their internal-force QP (Sect. 4).

Data flow: parameters -> model -> **control** -> simulation. Nothing here imports the
simulation, the analyses or the report.
"""

from .backstepping import Backstepping, Controller, FuzzyBackstepping
from .fuzzy import FuzzyBank
from .gait import GaitPlan
from .qp import min_norm_qp

__all__ = [
    "Backstepping",
    "Controller",
    "FuzzyBackstepping",
    "FuzzyBank",
    "GaitPlan",
    "min_norm_qp",
]
