"""Stability: Poincare return maps (generic and the gait's stride map), fixed points and
eigenvalues (Sect. 5, eqs 43-54), ZMP, and robustness margins.

Data flow: parameters -> model -> control -> simulation -> **stability** -> report. The
generic tools (:func:`return_map`, :func:`analyze`) work on any hybrid system or map.
"""

from .margins import (
    Margin,
    Margins,
    PhaseMargin,
    PhasePoint,
    SeedMargin,
    SeedPoint,
    margin,
    margins,
    noise_margin_by_seed,
    push_margin_by_phase,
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
    "survives",
    "margin",
    "margins",
    "push_margin_by_phase",
    "PhaseMargin",
    "PhasePoint",
    "noise_margin_by_seed",
    "SeedMargin",
    "SeedPoint",
    "wilson_interval",
    "Margin",
    "Margins",
]
