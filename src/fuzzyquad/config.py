"""Walking configuration: gait (Sect. 3), fuzzy bank (Sect. 4.2), controller, simulation.

These tables sit in the same TOML file as the robot (``[gait]``, ``[fuzzy]``,
``[control]``, ``[simulation]``); every key is optional and has a documented default.
:func:`load_config` reads a whole file into a frozen :class:`Config`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._validate import build, check, merge, number, resolve, set_field, undot, vector
from .errors import ConfigError
from .params import N_LINKS, Robot, robot_from_dict

__all__ = [
    "load_robot",
    "load_config",
    "Config",
    "Gait",
    "Fuzzy",
    "Control",
    "Simulation",
    "Sensing",
    "ESTIMATORS",
    "NOISE_READINGS",
    "MAX_DELAY_SAMPLES",
    "MAX_WINDOW_SAMPLES",
    "MAX_SUBSTEPS",
    "TABLE4_K1",
    "TABLE4_K2",
    "validation_group",
]

#: Table 4: maxima of k1_i and k2_i, i = 1..9.
TABLE4_K1 = (300.0, 160.0, 160.0, 300.0, 300.0, 160.0, 160.0, 300.0, 180.0)
TABLE4_K2 = (50.0, 40.0, 35.0, 44.0, 50.0, 40.0, 40.0, 50.0, 10.0)


def _pos(obj, section, name, strict=True, high=None):
    v = number(getattr(obj, name), f"{section}.{name}")
    check(v, f"{section}.{name}", low=0.0, strict=strict, high=high)
    set_field(obj, name, v)
    return v


def _flag(obj, section, name):
    v = getattr(obj, name)
    if not isinstance(v, bool):
        raise ConfigError(f"{section}.{name}: expected true or false, got {v!r}")


def _choice(obj, section, name, choices):
    v = getattr(obj, name)
    if v not in choices:
        raise ConfigError(
            f"{section}.{name}: expected one of {', '.join(map(repr, choices))}, got {v!r}"
        )


@dataclass(frozen=True)
class Gait:
    """Crawl gait (eqs 16-28). Times in s, lengths in m.

    Parameters
    ----------
    step_length : S_L, how far a foot moves forward in its swing (and the body per cycle).
    swing_time : T_s, planned duration of a swing.
    support_time : T_sup, the four-feet support phase between swings.
    apex_height : H_m, foot clearance at ``apex_time``.
    apex_time : T_m, time of the apex within the swing; default ``swing_time / 2``.
    hip_height : H_h, height of both hips (eq 24); the body is level.
    touchdown_speed : v_td, downward foot speed planned at T_s (eq 19 has 0; docs/paper-map.md).
    late_descent_speed : speed at which a foot still up after T_s keeps descending
        (used when ``touchdown_speed`` is 0).
    stance_center : mean position of a stance foot relative to its hip, averaged over
        its stance (0: feet under the hips on average).
    knee : "front" or "back", the knee-bend convention of the inverse kinematics.
    start_com_x : x of the whole-robot CoM in the initial standing pose (Fig 8a: 0.4).
    order : the swing order, the paper's left back, left front, right back, right front.
    foot_placement : where a swing foot lands. "pattern" (default): where the nominal
        pattern puts it relative to the mean of the four footholds at lift-off (the feet
        S_L/4 apart; on the nominal gait this is exactly one S_L past its last foothold),
        so that a disturbed spacing of the feet returns to the pattern. "previous": one
        S_L past its last foothold, the literal reading of eq (21); the spacing of the feet
        is then not regulated, and the stride map has three eigenvalues at 1
        (docs/stability.md).
    """

    step_length: float = 0.3
    swing_time: float = 0.6
    support_time: float = 0.25
    apex_height: float = 0.08
    apex_time: float | None = None
    hip_height: float = 1.05
    touchdown_speed: float = 0.05
    late_descent_speed: float = 0.05
    stance_center: float = 0.0
    knee: str = "front"
    start_com_x: float = 0.4
    order: str = "ACBD"
    foot_placement: str = "pattern"

    def __post_init__(self) -> None:
        s = "gait"
        for name in ("step_length", "apex_height", "hip_height", "late_descent_speed"):
            _pos(self, s, name)
        for name in ("swing_time", "support_time"):
            _pos(self, s, name, high=MAX_PHASE_TIME)
        _pos(self, s, "touchdown_speed", strict=False)
        set_field(self, "stance_center", number(self.stance_center, "gait.stance_center"))
        set_field(self, "start_com_x", number(self.start_com_x, "gait.start_com_x"))
        if self.apex_time is None:
            set_field(self, "apex_time", self.swing_time / 2)
        t_m = _pos(self, s, "apex_time")
        if not t_m < self.swing_time:
            raise ConfigError(
                f"gait.apex_time: must be inside the swing (< swing_time = {self.swing_time:g}), got {t_m:g}"
            )
        _choice(self, s, "knee", ("front", "back"))
        _choice(self, s, "foot_placement", ("pattern", "previous"))
        if not isinstance(self.order, str) or sorted(self.order.upper()) != list("ABCD"):
            raise ConfigError(
                f"gait.order: expected the four legs once each, such as 'ACBD', got {self.order!r}"
            )
        set_field(self, "order", self.order.upper())

    @property
    def cycle_time(self) -> float:
        """One gait cycle: four swings and four support phases."""
        return 4.0 * (self.swing_time + self.support_time)

    @property
    def speed(self) -> float:
        """Mean forward speed of the body, S_L per cycle."""
        return self.step_length / self.cycle_time


@dataclass(frozen=True)
class Fuzzy:
    """The 18 Mamdani systems of eq (42), Tables 2-4.

    Parameters
    ----------
    e_max, edot_max : 9 floats each (or one number)
        Input ranges: seven triangular sets NB..PB evenly spread on ``[-e_max, e_max]``
        (rad) and ``[-edot_max, edot_max]`` (rad/s), outer sets saturating. Fig 5 of
        the paper is not in the text; these defaults are ours.
    y_small, y_big : output centres of S and B in [0, 1], ``y_small < y_big``.
    k1_max, k2_max : 9 floats each, Table 4.
    """

    e_max: tuple[float, ...] | float = 0.1
    edot_max: tuple[float, ...] | float = 1.0
    y_small: float = 0.5
    y_big: float = 1.0
    k1_max: tuple[float, ...] = TABLE4_K1
    k2_max: tuple[float, ...] = TABLE4_K2

    def __post_init__(self) -> None:
        for name in ("e_max", "edot_max", "k1_max", "k2_max"):
            v = vector(getattr(self, name), N_LINKS, f"fuzzy.{name}", broadcast=True)
            check(v, f"fuzzy.{name}", low=0.0, strict=True)
            set_field(self, name, v)
        ys = _pos(self, "fuzzy", "y_small", strict=False)
        yb = _pos(self, "fuzzy", "y_big", strict=False)
        if yb > 1.0:
            raise ConfigError(f"fuzzy.y_big: must be <= 1, got {yb:g}")
        if not ys < yb:
            raise ConfigError(f"fuzzy.y_small: must be < y_big = {yb:g}, got {ys:g}")


@dataclass(frozen=True)
class Control:
    """Backstepping controller (eqs 29-41) and its realization through the motors.

    Parameters
    ----------
    sample_time : controller period (zero-order hold), s. Default 1 ms (1 kHz).
    cross_term : add ``-z1`` to the desired acceleration, the textbook backstepping
        term that makes eq (41) exact; eq (40) as printed has none and relies on
        ``4 k1 k2 > 1``. Default False (as printed).
    internal_forces : "qp" (minimal voltages subject to a minimum normal force and the
        friction cone, docs/paper-map.md) or "min_norm" (the minimum-norm voltages).
    min_normal_force : F_min of the QP, N.
    friction_margin : the QP keeps ``|F_t| <= friction_margin * mu * F_n``.
    voltage_aware : the internal-force QP keeps every motor within ``motor.V_t`` (needs
        ``internal_forces = "qp"``); when no voltages within the rating realize the
        backstepping accelerations, the tracking is relaxed in least squares, the contact
        constraints kept (an ``actuator_limited`` event). Default False.
    relax_weight : in that relaxed problem, the weight of the voltages' norm against the
        tracking, relative to the tracking's mean curvature (small: it only breaks ties).
    k1, k2 : fixed gains (9 each, or one number) for :class:`~fuzzyquad.control.Backstepping`;
        default: what the fuzzy bank gives at zero error, ``y_big k1_max`` and
        ``y_small k2_max``.
    """

    sample_time: float = 1e-3
    cross_term: bool = False
    internal_forces: str = "qp"
    min_normal_force: float = 5.0
    friction_margin: float = 0.9
    voltage_aware: bool = False
    relax_weight: float = 1e-6
    k1: tuple[float, ...] | float | None = None
    k2: tuple[float, ...] | float | None = None

    def __post_init__(self) -> None:
        _pos(self, "control", "sample_time")
        _flag(self, "control", "cross_term")
        _choice(self, "control", "internal_forces", ("qp", "min_norm"))
        _flag(self, "control", "voltage_aware")
        _pos(self, "control", "relax_weight")
        if self.voltage_aware and self.internal_forces != "qp":
            raise ConfigError(
                'control.voltage_aware: needs internal_forces = "qp" (the limits are QP constraints)'
            )
        _pos(self, "control", "min_normal_force", strict=False)
        m = _pos(self, "control", "friction_margin")
        if m > 1.0:
            raise ConfigError(f"control.friction_margin: must be <= 1, got {m:g}")
        for name in ("k1", "k2"):
            if getattr(self, name) is not None:
                v = vector(getattr(self, name), N_LINKS, f"control.{name}", broadcast=True)
                check(v, f"control.{name}", low=0.0, strict=True)
                set_field(self, name, v)


#: Longest swing or support phase, s: the longest run (an hour) would not finish one
#: longer, and the swing's polynomial in time overflows a float for phases past about 1e61 s.
MAX_PHASE_TIME = 3600.0
#: Most samples a sliding window of the verdict rules may span (its ring buffer is fixed).
MAX_WINDOW_SAMPLES = 4096
#: Most integration steps per control sample. One step already agrees with sixteen (the
#: package's fine reference) to 4e-11 rad over the nominal walk, and the fourth-order error
#: of 1000 steps is 1e-12 of one step's; beyond that a run only gets slower (a 20 s walk
#: takes over a minute at 1000, each added step costing it about 0.08 s), so more is a mistake.
MAX_SUBSTEPS = 1000


@dataclass(frozen=True)
class Simulation:
    """Integration and failure criteria of the hybrid simulation.

    The rules are spelled out in :mod:`fuzzyquad.sim.status`.

    Parameters
    ----------
    substeps : integration steps (fourth-order Runge-Kutta-Nystrom) per control sample,
        1 to :data:`MAX_SUBSTEPS` = 1000 (1: the nominal walk then differs from one
        integrated with 16 steps per sample by 4e-11 rad; more than 1000 cannot improve on
        that and only makes a run unstoppably long).
    tracking_bound : |th - th_d| above this (rad) ends the run as ``tracking_lost``.
    fall_height : a hip or knee below this height (m) ends the run as ``fell``.
    violation_time, violation_window : a stance foot that the ground pulls on, or holds
        outside the friction cone, in samples adding up to more than ``violation_time``
        within any ``violation_window`` (s) ends the run as ``foot_lifted`` or
        ``slipped``. Defaults 5 ms in 50 ms.
    strict_controller : count the controller's fallbacks (no QP solution with exact
        tracking, singular inverse dynamics) in the same window, ending the run as
        ``control_failed`` (the rule before physical verdicts). Default false: they are
        events and measurements (``summary()``), and the robot's motion decides.
    impulse_time : a touchdown whose pulling impulse on a stance foot exceeds that foot's
        weight share times this (s) ends the run as ``foot_lifted`` (a tangential impulse
        beyond the cone by as much as ``slipped``). Default 1 ms, one control sample.
    max_rate : a generalized velocity above this (m/s or rad/s) ends the run as ``diverged``.
    strict_contacts : the native engine's ground holds every stance foot (bilateral
        contacts) and the window rules above on the pull and the cone decide
        ``foot_lifted`` and ``slipped`` (the rule before unilateral contacts). Default
        false, unilateral contacts: a foot whose normal force reaches zero is
        released, one at the edge of its cone slides with Coulomb friction and sticks
        again when it stops, a released foot lands again (each located inside the
        integration step); a planned stance foot off the ground in more than
        ``violation_time`` of a ``violation_window`` is ``foot_lifted``, one that slid
        more than ``slip_distance`` in its stance ``slipped`` (MuJoCo's rules).
    slip_distance : a stance foot's slip beyond this (m) in one stance is ``slipped``
        (native with unilateral contacts: the distances slid, summed; MuJoCo: the contact
        point's distance from its foothold). Default 5 mm.
    contact_feedback : the controller is told which of the planned stance feet touch the
        ground (its inverse dynamics and leg odometry use those); default true. False: it
        assumes the planned stance.
    pitch_bound : the body pitched beyond this (rad) from level is ``fell``. Default
        0.5 rad (29 degrees).
    """

    substeps: int = 1
    tracking_bound: float = 0.5
    fall_height: float = 0.3
    violation_time: float = 0.005
    violation_window: float = 0.05
    impulse_time: float = 0.001
    max_rate: float = 100.0
    strict_controller: bool = False
    strict_contacts: bool = False
    slip_distance: float = 0.005
    contact_feedback: bool = False
    pitch_bound: float = 0.5

    def __post_init__(self) -> None:
        if (
            isinstance(self.substeps, bool)
            or not isinstance(self.substeps, int)
            or self.substeps < 1
        ):
            raise ConfigError(
                f"simulation.substeps: expected an integer >= 1, got {self.substeps!r}"
            )
        if self.substeps > MAX_SUBSTEPS:
            raise ConfigError(
                f"simulation.substeps: at most {MAX_SUBSTEPS} steps per control sample (one already "
                f"agrees with sixteen to 4e-11 rad), got {self.substeps!r}"
            )
        for name in (
            "tracking_bound",
            "fall_height",
            "violation_window",
            "max_rate",
            "slip_distance",
            "pitch_bound",
        ):
            _pos(self, "simulation", name)
        for name in ("violation_time", "impulse_time"):
            _pos(self, "simulation", name, strict=False)
        for name in ("strict_controller", "strict_contacts", "contact_feedback"):
            _flag(self, "simulation", name)
        if self.violation_time >= self.violation_window:
            raise ConfigError(
                f"simulation.violation_time: must be shorter than violation_window = "
                f"{self.violation_window:g} s, got {self.violation_time:g}"
            )


#: ``sensing.estimator``: what the controller reads (docs/sensing.md).
ESTIMATORS = ("none", "lowpass", "kalman", "truth")
#: ``sensing.noise_reading``: what a :class:`~fuzzyquad.sim.SensorNoise` of level ``l``
#: perturbs, readings of the paper's "8% SNR" (docs/paper-map.md).
NOISE_READINGS = ("all", "angles", "rates", "body", "band", "power")
#: Most samples of measurement latency (``sensing.delay_samples``).
MAX_DELAY_SAMPLES = 3
#: Most second-order sections of the low-pass filter (``filter_order`` up to 4).
MAX_FILTER_ORDER = 4


@dataclass(frozen=True)
class Sensing:
    """The sensing stage between the plant and the controller (docs/sensing.md).

    Every sample the stage measures the nine link angles and their rates, adds the run's
    :class:`~fuzzyquad.sim.SensorNoise` as ``noise_reading`` says, delays the
    measurement by ``delay_samples`` and hands it to the estimator, whose output is what
    the controller (and its leg odometry) reads. The defaults are the ideal sensors of
    the paper's law: exact angles and rates, no latency, no filter.

    Parameters
    ----------
    estimator : "none" (the measurement as is), "lowpass" (Butterworth on the angles and
        rates), "kalman" (a steady-state Kalman filter per joint coordinate, the eight
        joints and the body's pitch, on a constant-acceleration model) or "truth" (the true state, noise and latency bypassed: a reference).
    noise_reading : how a ``SensorNoise(level)`` acts, std ``level`` times the planned
        motion's RMS: "all" (white on the nine angles and rates), "angles", "rates",
        "body" (the body's pitch and pitch rate only), "band" (all, each sample held for
        ``1 / noise_hz``) or "power" (all, ``level`` read as a noise-to-signal power
        ratio: std ``sqrt(level)`` times the RMS).
    noise_hz : the band-limited reading's rate of new noise samples, Hz (10 to 1/dt).
    encoder_counts : counts per motor revolution of the joint encoders (0: exact joint
        angles); the joint-side resolution is ``2 pi / (counts * gear_ratio)``.
    rates : "sensor" (the rates are measured, plus their noise) or "difference" (joint
        rates by backward difference of the measured angles; the body's from the IMU).
    imu_angle_noise, imu_rate_noise : std of the IMU's pitch (rad) and pitch rate
        (rad/s), white, drawn from the run's seed.
    imu_angle_bias, imu_rate_bias : the IMU's constant errors, rad and rad/s.
    delay_samples : measurement latency, 0 to 3 control samples.
    cutoff_hz : the low-pass filter's cutoff, Hz (below the Nyquist frequency).
    filter_order : the low-pass filter's order, 1 to 4 (Butterworth).
    jerk_psd : spectral density of the Kalman model's white jerk, rad^2/s^5.
    planner : "truth" (the gait planner starts each support phase from the true hip
        state, as before) or "estimate" (from the controller's estimate).
    """

    estimator: str = "none"
    noise_reading: str = "all"
    noise_hz: float = 50.0
    encoder_counts: int = 0
    rates: str = "sensor"
    imu_angle_noise: float = 0.0
    imu_rate_noise: float = 0.0
    imu_angle_bias: float = 0.0
    imu_rate_bias: float = 0.0
    delay_samples: int = 0
    cutoff_hz: float = 50.0
    filter_order: int = 2
    jerk_psd: float = 1.0e6
    planner: str = "truth"

    def __post_init__(self) -> None:
        _choice(self, "sensing", "estimator", ESTIMATORS)
        _choice(self, "sensing", "noise_reading", NOISE_READINGS)
        _choice(self, "sensing", "rates", ("sensor", "difference"))
        _choice(self, "sensing", "planner", ("truth", "estimate"))
        _pos(self, "sensing", "noise_hz")
        _pos(self, "sensing", "cutoff_hz")
        _pos(self, "sensing", "jerk_psd")
        for name in ("imu_angle_noise", "imu_rate_noise"):
            _pos(self, "sensing", name, strict=False)
        for name in ("imu_angle_bias", "imu_rate_bias"):
            set_field(self, name, number(getattr(self, name), f"sensing.{name}"))
        for name, low, high in (
            ("encoder_counts", 0, 2**31),
            ("delay_samples", 0, MAX_DELAY_SAMPLES),
            ("filter_order", 1, MAX_FILTER_ORDER),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise ConfigError(f"sensing.{name}: expected an integer {low}..{high}, got {v!r}")


_SECTIONS = {
    "gait": Gait,
    "fuzzy": Fuzzy,
    "control": Control,
    "simulation": Simulation,
    "sensing": Sensing,
}


@dataclass(frozen=True)
class Config:
    """Everything a walking run needs besides the scenario: robot, gait, controller, integration."""

    robot: Robot
    gait: Gait = field(default_factory=Gait)
    fuzzy: Fuzzy = field(default_factory=Fuzzy)
    control: Control = field(default_factory=Control)
    simulation: Simulation = field(default_factory=Simulation)
    sensing: Sensing = field(default_factory=Sensing)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, Robot):
            raise ConfigError(f"robot: expected a Robot (fq.load_robot(...)), got {self.robot!r}")
        for name, cls in _SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name}: expected a {cls.__name__}, got {getattr(self, name)!r}")
        # the ratio as a float first: a tiny sample_time makes it overflow (inf has no integer)
        ratio = self.simulation.violation_window / self.control.sample_time
        n = self.window_samples if ratio < MAX_WINDOW_SAMPLES + 1 else ratio
        if n > MAX_WINDOW_SAMPLES:
            raise ConfigError(
                f"simulation.violation_window: spans {n:.3g} control samples, at most "
                f"{MAX_WINDOW_SAMPLES} allowed (a shorter window or a longer control.sample_time)"
            )
        nyquist = 0.5 / self.control.sample_time
        if self.sensing.estimator == "lowpass" and self.sensing.cutoff_hz >= nyquist:
            raise ConfigError(
                f"sensing.cutoff_hz: must be below the Nyquist frequency {nyquist:g} Hz "
                f"(control.sample_time = {self.control.sample_time:g} s), got {self.sensing.cutoff_hz:g}"
            )
        rate = 1.0 / self.control.sample_time
        band = self.sensing.noise_reading == "band"
        if band and not 10.0 <= self.sensing.noise_hz <= rate * (1 + 1e-12):
            raise ConfigError(
                f"sensing.noise_hz: expected 10 Hz to the sample rate {rate:g} Hz, "
                f"got {self.sensing.noise_hz:g}"
            )

    @property
    def window_samples(self) -> int:
        """Control samples in the verdicts' sliding window (at least 1)."""
        return max(1, int(round(self.simulation.violation_window / self.control.sample_time)))

    @property
    def allowed_samples(self) -> int:
        """Violating samples allowed in a window."""
        return int(math.floor(self.simulation.violation_time / self.control.sample_time + 1e-9))

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict, the file's vocabulary (TOML/JSON serializable)."""
        out = self.robot.to_dict()
        for name in _SECTIONS:
            obj = getattr(self, name)
            out[name] = {
                f.name: (list(v) if isinstance(v, tuple) else v)
                for f in dataclasses.fields(obj)
                if (v := getattr(obj, f.name)) is not None
            }
        return out

    def with_overrides(self, overrides: Mapping[str, Any]) -> Config:
        """A validated copy with some values changed (nested tables or dotted keys)."""
        data = merge(self.to_dict(), undot(overrides, "<overrides>"), "<overrides>")
        return config_from_dict(data, source=f"{self.robot.source} + overrides")


def validation_group(path: str) -> str:
    """Which part of a configuration's checks a dotted field ``path`` takes part in.

    Fields of different groups are checked apart (each section on its own, the robot's
    tables together, and ``control`` with ``simulation``: the verdicts' window is counted
    in control samples), so a grid of values needs its combinations checked only within
    a group.
    """
    head = path.split(".", 1)[0]
    if head not in _SECTIONS:
        return "robot"
    return "control" if head in ("simulation", "sensing") else head


def config_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Config:
    """Build a :class:`Config` from the nested-dict form of a preset."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a table of parameters, got {type(data).__name__}")
    robot_part = {k: v for k, v in data.items() if k not in _SECTIONS}
    robot = robot_from_dict(robot_part, source=source)
    parts = {}
    try:
        for name, cls in _SECTIONS.items():
            parts[name] = build(cls, data.get(name, {}), name)
        return Config(robot=robot, **parts)  # its checks across sections name the file too
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_config(source="paper", overrides: Mapping[str, Any] | None = None) -> Config:
    """Load a whole preset or TOML file: robot, gait, fuzzy bank, controller, simulation.

    Parameters
    ----------
    source : str or path
        A preset name (``"paper"``, ``"paper-literal"``, ``"rated"``) or a TOML file, which
        may name a ``base`` (a preset or another file) and override any of its fields.
    overrides : mapping, optional
        Dotted field names and values applied on top, e.g.
        ``{"control.internal_forces": "min_norm"}``.

    Returns
    -------
    Config
        Frozen and validated.

    Raises
    ------
    ConfigError
        Naming the file and the field.
    """
    data, label = resolve(source)
    if overrides:
        data = merge(data, undot(overrides, "<overrides>"), "<overrides>")
        label = f"{label} + overrides"
    return config_from_dict(data, source=label)


def load_robot(source: str | Path = "paper", overrides: Mapping[str, Any] | None = None) -> Robot:
    """Load robot parameters from a shipped preset or a TOML file.

    Parameters
    ----------
    source : str or Path
        A preset name (``"paper"``, ``"paper-literal"``, see :func:`preset_names`) or a
        path to a TOML file. A file may hold ``base = "<preset or path>"`` and only the
        values it changes.
    overrides : mapping, optional
        Values to change after loading, as for :meth:`Robot.with_overrides`.

    Returns
    -------
    Robot

    Raises
    ------
    ConfigError
        One error that names the file and the field (missing, unknown, wrong type,
        NaN, out of range, inconsistent).
    """
    # the whole file is validated, walking tables too
    return load_config(source, overrides).robot
