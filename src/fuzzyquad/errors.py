"""The exception and warning hierarchy of fuzzyquad.

Every error raised on purpose by the package derives from :class:`FuzzyquadError`
and from the built-in type that describes it best, so that ``except ValueError``
keeps working for callers who do not know the package.
"""

from __future__ import annotations

__all__ = [
    "FuzzyquadError",
    "ConfigError",
    "InputError",
    "ReachError",
    "SingularContactError",
    "SingularContactWarning",
    "SimulationFailed",
    "AnalysisError",
]


class FuzzyquadError(Exception):
    """Base class of all errors raised by fuzzyquad."""


class ConfigError(FuzzyquadError, ValueError):
    """A parameter file or parameter object is malformed.

    The message names the file (when there is one) and the field, e.g.
    ``paper.toml: motor.R_a: must be > 0, got -5.3``.
    """


class InputError(FuzzyquadError, ValueError):
    """An argument of a public function is malformed (shape, NaN, unknown name)."""


class ReachError(FuzzyquadError, ValueError):
    """An inverse-kinematics target lies outside a leg's workspace."""


class SingularContactError(FuzzyquadError, ArithmeticError):
    """The contact constraints lose rank (e.g. a straight leg) and the caller asked to raise."""


class SingularContactWarning(RuntimeWarning):
    """The contact constraints lost rank; the pseudo-inverse (minimum-norm forces) was used."""


class SimulationFailed(FuzzyquadError, RuntimeError):
    """A run ended with a failure status and the caller asked for an exception.

    ``exc.result`` holds the :class:`~fuzzyquad.sim.result.SimulationResult` up to the failure.
    """

    def __init__(self, message, result):
        super().__init__(message)
        self.result = result


class AnalysisError(FuzzyquadError, RuntimeError):
    """An analysis could not be carried out: a map that cannot be evaluated (it raised,
    returned a non-finite value, or its run failed) or a fixed point that was not found."""
