"""Perturbations of a run, as data, and the paper's named scenarios (Sect. 6).

* :class:`MassChange`: a link's mass (and, as for a uniform rod, its inertia) multiplied
  by a factor from a time on, in the plant only; the controller keeps the nominal model.
* :class:`TorquePulse`: a torque on the body (link 9), counter-clockwise positive, for a
  time window.
* :class:`ForcePulse`: a horizontal force at the rear hip, positive in the walking
  direction (+x), for a time window: a shove rather than a twist. The rear hip is the
  origin of ``q`` (:mod:`fuzzyquad.model.layout`), so its generalized force is the force
  itself on ``x_h`` and nothing on the angles.
* :class:`SensorNoise`: white Gaussian noise on the measured angles and rates.

**Noise level (the paper's "SNR").** For ``level = p`` the noise added at every control
sample to each measured angle is Gaussian with standard deviation

    sigma_th  = p * sqrt(mean_i var_t(th_d,i))
    sigma_thd = p * sqrt(mean_i var_t(th_d_dot,i))

where ``var_t`` is the variance over one cycle of the nominal planned gait
(``fuzzyquad.control.GaitPlan``) and the mean runs over the nine angles. So ``noise-8`` is a
noise whose RMS is 8% of the RMS of the *motion* it corrupts, the same for every angle.
The signal is taken about its mean because the paper's absolute angles have arbitrary
zeros (a leg angle of 0.5 rad is an offset, not information about the motion); a level
defined on the raw RMS would change with the angle convention. Samples are independent
(white at the sample rate) and drawn from the run's seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

__all__ = [
    "MassChange",
    "TorquePulse",
    "ForcePulse",
    "SensorNoise",
    "Scenario",
    "SCENARIOS",
    "scenario",
]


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
        object.__setattr__(
            self, "duration", _finite("TorquePulse.duration", self.duration, positive=True)
        )
        object.__setattr__(self, "torque", _finite("TorquePulse.torque", self.torque))


@dataclass(frozen=True)
class ForcePulse:
    """A horizontal force ``force`` (N) at the rear hip, positive in the walking direction
    (+x), from ``start`` for ``duration`` seconds."""

    start: float
    duration: float
    force: float

    def __post_init__(self):
        object.__setattr__(self, "start", _finite("ForcePulse.start", self.start, nonneg=True))
        object.__setattr__(
            self, "duration", _finite("ForcePulse.duration", self.duration, positive=True)
        )
        object.__setattr__(self, "force", _finite("ForcePulse.force", self.force))


#: The perturbations that act over a time window, on the plant's generalized forces.
PULSES = (TorquePulse, ForcePulse)


@dataclass(frozen=True)
class SensorNoise:
    """Noise on the measurements at ``level`` (see the module docstring): white on every
    angle and rate by default; which channels and how is the configuration's
    ``sensing.noise_reading`` (:class:`~fuzzyquad.config.Sensing`)."""

    level: float

    def __post_init__(self):
        object.__setattr__(self, "level", _finite("SensorNoise.level", self.level, nonneg=True))

    @classmethod
    def from_snr_db(cls, snr_db: float) -> SensorNoise:
        """The noise whose signal-to-noise ratio is ``snr_db`` decibels (amplitudes:
        ``level = 10 ** (-snr_db / 20)``)."""
        return cls(10.0 ** (-_finite("SensorNoise snr_db", snr_db) / 20.0))

    @property
    def snr_db(self) -> float:
        """The signal-to-noise ratio in decibels, ``-20 log10(level)`` (inf without noise)."""
        return math.inf if self.level == 0 else -20.0 * math.log10(self.level)


@dataclass(frozen=True)
class Scenario:
    """One of the paper's experiments (Sect. 6).

    ``controller`` is the controller the paper ran it with, ``paper_outcome`` what the
    paper reports for that controller: ``"walks"`` or ``"fails"``.
    """

    name: str
    perturbations: tuple
    controller: str
    figure: str
    paper_outcome: str
    description: str


#: The paper's experiments (Sect. 6), by name.
SCENARIOS = {
    s.name: s
    for s in (
        Scenario("nominal", (), "fuzzy", "Figs 6-12", "walks", "20 s walk, no perturbation"),
        Scenario(
            "mass-40",
            (MassChange(3.0, 1.40),),
            "fuzzy",
            "Fig 13",
            "walks",
            "body mass x1.40 from t = 3 s",
        ),
        Scenario(
            "mass-42",
            (MassChange(3.0, 1.42),),
            "fuzzy",
            "Fig 14",
            "fails",
            "body mass x1.42 from t = 3 s",
        ),
        Scenario(
            "push-200",
            (TorquePulse(3.0, 0.15, 200.0),),
            "fuzzy",
            "Fig 15",
            "walks",
            "200 N m on the body for 0.15 s from t = 3 s",
        ),
        Scenario(
            "push-210",
            (TorquePulse(3.0, 0.15, 210.0),),
            "fuzzy",
            "Fig 16",
            "fails",
            "210 N m on the body for 0.15 s from t = 3 s",
        ),
        Scenario(
            "noise-8",
            (SensorNoise(0.08),),
            "fuzzy",
            "Fig 18",
            "walks",
            "8% white noise on the measurements",
        ),
        Scenario(
            "baseline-mass-10",
            (MassChange(3.0, 1.10),),
            "backstepping",
            "Fig 19a",
            "fails",
            "fixed gains, body mass x1.10 from t = 3 s",
        ),
        Scenario(
            "baseline-push-50",
            (TorquePulse(2.0, 0.15, 50.0),),
            "backstepping",
            "Fig 19b",
            "fails",
            "fixed gains, 50 N m for 0.15 s from t = 2 s",
        ),
        Scenario(
            "baseline-noise-8",
            (SensorNoise(0.08),),
            "backstepping",
            "Fig 19c",
            "fails",
            "fixed gains, 8% white noise on the measurements",
        ),
    )
}


def scenario(name: str) -> Scenario:
    """The named :class:`Scenario`; an unknown name raises :class:`~fuzzyquad.errors.InputError`."""
    if name not in SCENARIOS:
        raise InputError(f"scenario: unknown {name!r}; known: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]
