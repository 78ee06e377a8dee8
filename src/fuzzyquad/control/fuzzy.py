"""The fuzzy gain scheduler: 18 Mamdani systems (eq 42, Tables 2-4), evaluated at once.

For each of the nine angles ``i`` two systems map the tracking error ``e_i = z1_i`` and
its rate ``edot_i`` to ``k1_i`` and ``k2_i``. Inputs: seven triangular sets
NB NM NS ZO PS PM PB with centres ``-e_max, -2 e_max/3, ..., e_max``, each falling to
zero at its neighbours' centres, the outer two held at 1 beyond ``+-e_max``: a partition
of unity, so at most four rules fire and the denominator of (42) is 1. Product
inference, singleton fuzzifier, centre-average defuzzifier, outputs S and B with
centres ``y_small < y_big``; the result is multiplied by the maxima of Table 4.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import njit
from .._records import as_record
from ..errors import InputError
from ..model.layout import N_LINKS

__all__ = ["FuzzyBank", "RULES_K1", "RULES_K2", "SET_NAMES"]

SET_NAMES = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
_S, _B = 0, 1
# Table 2 (k1): rows e = NB..PB, columns edot = NB..PB; 1 = B, 0 = S
RULES_K1 = np.array(
    [
        [1, 1, 1, 1, 1, 1, 1],
        [0, 1, 1, 1, 1, 1, 0],
        [0, 0, 1, 1, 1, 0, 0],
        [0, 0, 0, 1, 0, 0, 0],
        [0, 0, 1, 1, 1, 0, 0],
        [0, 1, 1, 1, 1, 1, 0],
        [1, 1, 1, 1, 1, 1, 1],
    ],
    dtype=np.int64,
)
# Table 3 (k2), same layout
RULES_K2 = np.array(
    [
        [0, 0, 0, 0, 0, 0, 0],
        [1, 0, 0, 0, 0, 0, 1],
        [1, 1, 0, 0, 0, 1, 1],
        [1, 1, 1, 0, 1, 1, 1],
        [1, 1, 0, 0, 0, 1, 1],
        [1, 0, 0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0, 0, 0],
    ],
    dtype=np.int64,
)
for _a in (RULES_K1, RULES_K2):
    _a.setflags(write=False)


class FuzzyArrays(NamedTuple):
    e_max: np.ndarray  # (9,)
    edot_max: np.ndarray  # (9,)
    y: np.ndarray  # (2,) centres of S and B
    k1_max: np.ndarray  # (9,)
    k2_max: np.ndarray  # (9,)
    rules1: np.ndarray  # (7, 7)
    rules2: np.ndarray  # (7, 7)


@njit(inline="always", error_model="numpy")
def _locate(x, xmax):
    """Index of the left active set and the membership of the right one."""
    u = (x + xmax) / (xmax / 3.0)
    if not u > 0.0:  # also NaN: never an index out of the rule table
        return 0, 0.0
    if u >= 6.0:
        return 5, 1.0
    i = min(int(np.floor(u)), 5)
    return i, u - i


@njit(error_model="numpy")
def fuzzy_gains_k(F, e, edot, k1, k2):
    """k1, k2 (9,) from e, edot (9,), eq (42) times Table 4."""
    for n in range(N_LINKS):
        i, fe = _locate(e[n], F.e_max[n])
        j, fd = _locate(edot[n], F.edot_max[n])
        s1 = 0.0
        s2 = 0.0
        for a in range(2):
            mu_a = fe if a == 1 else 1.0 - fe
            if mu_a == 0.0:
                continue
            for b in range(2):
                mu_b = fd if b == 1 else 1.0 - fd
                w = mu_a * mu_b
                s1 += w * F.y[F.rules1[i + a, j + b]]
                s2 += w * F.y[F.rules2[i + a, j + b]]
        k1[n] = F.k1_max[n] * s1
        k2[n] = F.k2_max[n] * s2


class FuzzyBank:
    """The 18 fuzzy systems of a :class:`~fuzzyquad.config.Fuzzy` parameter set.

    Attributes ``e_max``, ``edot_max``, ``k1_max``, ``k2_max`` (9,) and ``y_small``,
    ``y_big`` mirror the parameters; :meth:`gains` evaluates all 18 systems at once.
    """

    def __init__(self, params):
        self.params = params
        self.e_max = np.array(params.e_max)
        self.edot_max = np.array(params.edot_max)
        self.y_small = float(params.y_small)
        self.y_big = float(params.y_big)
        self.k1_max = np.array(params.k1_max)
        self.k2_max = np.array(params.k2_max)
        self.arrays = as_record(
            FuzzyArrays(
                self.e_max,
                self.edot_max,
                np.array([self.y_small, self.y_big]),
                self.k1_max,
                self.k2_max,
                RULES_K1,
                RULES_K2,
            ),
            readonly=True,
        )

    def gains(self, e, edot) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate the bank: ``e``, ``edot`` (9,) -> ``k1``, ``k2`` (9,)."""
        e = _nine(e, "e")
        edot = _nine(edot, "edot")
        k1 = np.empty(N_LINKS)
        k2 = np.empty(N_LINKS)
        fuzzy_gains_k(self.arrays, e, edot, k1, k2)
        return k1, k2

    def gains_at_zero(self) -> tuple[np.ndarray, np.ndarray]:
        """The gains at e = edot = 0 (only rule ZO/ZO fires): ``y_big k1_max``, ``y_small k2_max``."""
        return self.gains(np.zeros(N_LINKS), np.zeros(N_LINKS))

    def memberships(self, x, xmax) -> np.ndarray:
        """Membership of ``x`` in the seven sets NB..PB on ``[-xmax, xmax]`` (for plots and tests)."""
        i, f = _locate(float(x), float(xmax))
        mu = np.zeros(7)
        mu[i] += 1.0 - f
        mu[i + 1] += f
        return mu


def _nine(x, name):
    arr = np.asarray(x, dtype=float)
    if arr.shape != (N_LINKS,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected 9 finite numbers (one per angle), got {x!r}")
    return np.ascontiguousarray(arr)
