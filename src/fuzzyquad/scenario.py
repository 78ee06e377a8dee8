"""Perturbations of a run, as data, and the paper's named scenarios (DESIGN.md 7).

* :class:`MassChange`: a link's mass (and, as for a uniform rod, its inertia) multiplied
  by a factor from a time on, in the plant only; the controller keeps the nominal model.
* :class:`TorquePulse`: a torque on the body (link 9), counter-clockwise positive, for a
  time window.
* :class:`SensorNoise`: white Gaussian noise on the measured angles and rates.

**Noise level (the paper's "SNR").** For ``level = p`` the noise added at every control
sample to each measured angle is Gaussian with standard deviation

    sigma_th  = p * sqrt(mean_i var_t(th_d,i))
    sigma_thd = p * sqrt(mean_i var_t(th_d_dot,i))

where ``var_t`` is the variance over one cycle of the nominal planned gait
(``fuzzyquad.gait.GaitPlan``) and the mean runs over the nine angles. So ``noise-8`` is a
noise whose RMS is 8% of the RMS of the *motion* it corrupts, the same for every angle.
The signal is taken about its mean because the paper's absolute angles have arbitrary
zeros (a leg angle of 0.5 rad is an offset, not information about the motion); a level
defined on the raw RMS would change with the angle convention. Samples are independent
(white at the sample rate) and drawn from the run's seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError

__all__ = ["MassChange", "TorquePulse", "SensorNoise", "SCENARIOS", "scenario"]


def _finite(name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name}: must be finite, got {value!r}")
    if positive and not x > 0:
        raise InputError(f"{name}: must be > 0, got {x:g}")
    if nonneg and x < 0:
        raise InputError(f"{name}: must be >= 0, got {x:g}")
    return x


@dataclass(frozen=True)
class MassChange:
    """Multiply the plant's mass (and inertia) of ``link`` (1..9, 9 = body) by ``factor`` from ``time``."""

    time: float
    factor: float
    link: int = 9

    def __post_init__(self):
        object.__setattr__(self, "time", _finite("MassChange.time", self.time, nonneg=True))
        object.__setattr__(self, "factor", _finite("MassChange.factor", self.factor, positive=True))
        if isinstance(self.link, bool) or not isinstance(self.link, int) or not 1 <= self.link <= 9:
            raise InputError(f"MassChange.link: expected 1..9, got {self.link!r}")

    def apply(self, robot):
        """The changed plant."""
        i = self.link - 1
        mass = list(robot.links.mass)
        inertia = list(robot.links.inertia)
        mass[i] *= self.factor
        inertia[i] *= self.factor
        return robot.with_overrides({"links.mass": mass, "links.inertia": inertia})


@dataclass(frozen=True)
class TorquePulse:
    """A torque ``torque`` (N m) on the body from ``start`` for ``duration`` seconds."""

    start: float
    duration: float
    torque: float

    def __post_init__(self):
        object.__setattr__(self, "start", _finite("TorquePulse.start", self.start, nonneg=True))
        object.__setattr__(self, "duration", _finite("TorquePulse.duration", self.duration, positive=True))
        object.__setattr__(self, "torque", _finite("TorquePulse.torque", self.torque))


@dataclass(frozen=True)
class SensorNoise:
    """White noise on the measured angles and rates at ``level`` (see the module docstring)."""

    level: float

    def __post_init__(self):
        object.__setattr__(self, "level", _finite("SensorNoise.level", self.level, nonneg=True))


#: The paper's experiments (Sect. 6): name -> (controller default, perturbations, paper figure).
SCENARIOS = {
    "nominal": ((), "Figs 6-12"),
    "mass-40": ((MassChange(3.0, 1.40),), "Fig 13"),
    "mass-42": ((MassChange(3.0, 1.42),), "Fig 14"),
    "push-200": ((TorquePulse(3.0, 0.15, 200.0),), "Fig 15"),
    "push-210": ((TorquePulse(3.0, 0.15, 210.0),), "Fig 16"),
    "noise-8": ((SensorNoise(0.08),), "Fig 18"),
    "baseline-mass-10": ((MassChange(3.0, 1.10),), "Fig 19a"),
    "baseline-push-50": ((TorquePulse(2.0, 0.15, 50.0),), "Fig 19b"),
    "baseline-noise-8": ((SensorNoise(0.08),), "Fig 19c"),
}


def scenario(name: str) -> tuple:
    """The perturbations of a named scenario."""
    if name not in SCENARIOS:
        raise InputError(f"scenario: unknown {name!r}; known: {', '.join(SCENARIOS)}")
    return SCENARIOS[name][0]
