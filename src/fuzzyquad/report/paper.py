"""What the paper reports, as data, for figures and reports beside our numbers."""

from __future__ import annotations

import numpy as np

__all__ = ["PAPER_EIGENVALUES", "PAPER_MARGINS"]

#: Sect. 6, the 18 eigenvalues of the nominal fuzzy-backstepping gait as printed (Fig 12);
#: lambda_7 is printed as "j0.011" and is read as 0.011 j.
PAPER_EIGENVALUES = np.array(
    [
        -0.696,
        0.283 + 0.133j,
        0.283 - 0.133j,
        0.088,
        -0.020 + 0.020j,
        -0.020 - 0.020j,
        0.011j,
        0.013,
        0.002 + 0.002j,
        0.002 - 0.002j,
        0.001,
        0.500,
        0.500,
        0.500,
        0.500,
        0.500,
        0.500,
        0.500,
    ]
)

#: Sect. 6.1: (survived, failed) per controller and quantity; None where the paper gives
#: no number. Mass as a fractional increase of the body mass, push in N m, noise a level.
PAPER_MARGINS: dict[str, dict[str, tuple[float | None, float | None]]] = {
    "fuzzy": {"mass": (0.40, 0.42), "push": (200.0, 210.0), "noise": (0.08, None)},
    "backstepping": {"mass": (None, 0.10), "push": (None, 50.0), "noise": (None, 0.08)},
}
