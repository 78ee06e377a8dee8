"""Stability: Poincare return maps (generic and the gait's stride map), fixed points and
eigenvalues (Sect. 5, eqs 43-54), ZMP, and robustness margins.

Data flow: parameters -> model -> control -> simulation -> **stability** -> report. The
generic tools (:func:`return_map`, :func:`analyze`) work on any hybrid system or map.
"""

from .margins import (
    PUSH_KINDS,
    QUANTITIES,
    Margin,
    MarginPoint,
    Margins,
    margin,
    margins,
    survives,
    wilson_interval,
)
from .poincare import (
    PoincareAnalysis,
    ReturnMap,
    analyze,
    central_jacobian,
    regression_jacobian,
    return_map,
)
from .sampled import JointLoop, joint_loop, stable_cutoffs
from .stride import COORDINATES, StrideMap

__all__ = [
    "return_map",
    "ReturnMap",
    "analyze",
    "PoincareAnalysis",
    "central_jacobian",
    "regression_jacobian",
    "StrideMap",
    "COORDINATES",
    "joint_loop",
    "JointLoop",
    "stable_cutoffs",
    "survives",
    "margin",
    "margins",
    "wilson_interval",
    "QUANTITIES",
    "PUSH_KINDS",
    "Margin",
    "MarginPoint",
    "Margins",
]
