"""Walking configuration: gait (Sect. 3), fuzzy bank (Sect. 4.2), controller, simulation.

These tables sit in the same TOML file as the robot (``[gait]``, ``[fuzzy]``,
``[control]``, ``[simulation]``); every key is optional and has a documented default.
:func:`load_config` reads a whole file into a frozen :class:`Config`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import ConfigError
from .params import (
    N_LINKS,
    Robot,
    _build,
    _check,
    _merge,
    _number,
    _resolve,
    _set,
    _undot,
    _vector,
    robot_from_dict,
)

__all__ = ["Gait", "Fuzzy", "Control", "Simulation", "Config", "load_config", "TABLE4_K1", "TABLE4_K2"]

#: Table 4: maxima of k1_i and k2_i, i = 1..9.
TABLE4_K1 = (300.0, 160.0, 160.0, 300.0, 300.0, 160.0, 160.0, 300.0, 180.0)
TABLE4_K2 = (50.0, 40.0, 35.0, 44.0, 50.0, 40.0, 40.0, 50.0, 10.0)


def _pos(obj, section, name, strict=True):
    v = _number(getattr(obj, name), f"{section}.{name}")
    _check(v, f"{section}.{name}", low=0.0, strict=strict)
    _set(obj, name, v)
    return v


def _flag(obj, section, name):
    v = getattr(obj, name)
    if not isinstance(v, bool):
        raise ConfigError(f"{section}.{name}: expected true or false, got {v!r}")


def _choice(obj, section, name, choices):
    v = getattr(obj, name)
    if v not in choices:
        raise ConfigError(f"{section}.{name}: expected one of {', '.join(map(repr, choices))}, got {v!r}")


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
    touchdown_speed : v_td, downward foot speed planned at T_s (eq 19 has 0; DESIGN.md 3).
    late_descent_speed : speed at which a foot still up after T_s keeps descending
        (used when ``touchdown_speed`` is 0).
    stance_center : mean position of a stance foot relative to its hip, averaged over
        its stance (0: feet under the hips on average).
    knee : "front" or "back", the knee-bend convention of the inverse kinematics.
    start_com_x : x of the whole-robot CoM in the initial standing pose (Fig 8a: 0.4).
    order : the swing order, the paper's left back, left front, right back, right front.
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

    def __post_init__(self) -> None:
        s = "gait"
        for name in ("step_length", "swing_time", "support_time", "apex_height", "hip_height",
                     "late_descent_speed"):
            _pos(self, s, name)
        _pos(self, s, "touchdown_speed", strict=False)
        _set(self, "stance_center", _number(self.stance_center, "gait.stance_center"))
        _set(self, "start_com_x", _number(self.start_com_x, "gait.start_com_x"))
        if self.apex_time is None:
            _set(self, "apex_time", self.swing_time / 2)
        t_m = _pos(self, s, "apex_time")
        if not t_m < self.swing_time:
            raise ConfigError(f"gait.apex_time: must be inside the swing (< swing_time = {self.swing_time:g}), got {t_m:g}")
        _choice(self, s, "knee", ("front", "back"))
        if not isinstance(self.order, str) or sorted(self.order.upper()) != list("ABCD"):
            raise ConfigError(f"gait.order: expected the four legs once each, such as 'ACBD', got {self.order!r}")
        _set(self, "order", self.order.upper())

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
            v = _vector(getattr(self, name), N_LINKS, f"fuzzy.{name}", broadcast=True)
            _check(v, f"fuzzy.{name}", low=0.0, strict=True)
            _set(self, name, v)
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
        friction cone, DESIGN.md 4) or "min_norm" (the minimum-norm voltages).
    min_normal_force : F_min of the QP, N.
    friction_margin : the QP keeps ``|F_t| <= friction_margin * mu * F_n``.
    k1, k2 : fixed gains (9 each, or one number) for :class:`~fuzzyquad.control.Backstepping`;
        default: what the fuzzy bank gives at zero error, ``y_big k1_max`` and
        ``y_small k2_max``.
    """

    sample_time: float = 1e-3
    cross_term: bool = False
    internal_forces: str = "qp"
    min_normal_force: float = 5.0
    friction_margin: float = 0.9
    k1: tuple[float, ...] | float | None = None
    k2: tuple[float, ...] | float | None = None

    def __post_init__(self) -> None:
        _pos(self, "control", "sample_time")
        _flag(self, "control", "cross_term")
        _choice(self, "control", "internal_forces", ("qp", "min_norm"))
        _pos(self, "control", "min_normal_force", strict=False)
        m = _pos(self, "control", "friction_margin")
        if m > 1.0:
            raise ConfigError(f"control.friction_margin: must be <= 1, got {m:g}")
        for name in ("k1", "k2"):
            if getattr(self, name) is not None:
                v = _vector(getattr(self, name), N_LINKS, f"control.{name}", broadcast=True)
                _check(v, f"control.{name}", low=0.0, strict=True)
                _set(self, name, v)


@dataclass(frozen=True)
class Simulation:
    """Integration and failure criteria of the hybrid simulation.

    Parameters
    ----------
    substeps : RK4 steps per control sample (1: the nominal walk then differs from one
        integrated with 16 steps per sample by 3e-11 rad).
    tracking_bound : |th - th_d| above this (rad) ends the run as ``tracking_lost``.
    fall_height : a hip below this height (m) ends the run as ``fell``.
    slip_time : the friction cone violated at a stance foot for this long (s) ends the
        run as ``slipped``, a pulling (negative) normal force as ``foot_lifted``;
        shorter violations are events.
    max_rate : a generalized velocity above this (m/s or rad/s) ends the run as ``diverged``.
    """

    substeps: int = 1
    tracking_bound: float = 0.5
    fall_height: float = 0.3
    slip_time: float = 0.02
    max_rate: float = 100.0

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or self.substeps < 1:
            raise ConfigError(f"simulation.substeps: expected an integer >= 1, got {self.substeps!r}")
        for name in ("tracking_bound", "fall_height", "slip_time", "max_rate"):
            _pos(self, "simulation", name)


_SECTIONS = {"gait": Gait, "fuzzy": Fuzzy, "control": Control, "simulation": Simulation}


@dataclass(frozen=True)
class Config:
    """Everything a walking run needs besides the scenario: robot, gait, controller, integration."""

    robot: Robot
    gait: Gait = field(default_factory=Gait)
    fuzzy: Fuzzy = field(default_factory=Fuzzy)
    control: Control = field(default_factory=Control)
    simulation: Simulation = field(default_factory=Simulation)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, Robot):
            raise ConfigError(f"robot: expected a Robot (fq.load_robot(...)), got {self.robot!r}")
        for name, cls in _SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name}: expected a {cls.__name__}, got {getattr(self, name)!r}")

    def __hash__(self) -> int:
        return id(self)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict, the file's vocabulary (TOML/JSON serializable)."""
        out = self.robot.to_dict()
        for name in _SECTIONS:
            obj = getattr(self, name)
            out[name] = {f.name: (list(v) if isinstance(v, tuple) else v)
                         for f in dataclasses.fields(obj) if (v := getattr(obj, f.name)) is not None}
        return out

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A validated copy with some values changed (nested tables or dotted keys)."""
        data = _merge(self.to_dict(), _undot(overrides, "<overrides>"), "<overrides>")
        return config_from_dict(data, source=f"{self.robot.source} + overrides")


def config_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Config:
    """Build a :class:`Config` from the nested-dict form of a preset."""
    robot_part = {k: v for k, v in data.items() if k not in _SECTIONS}
    robot = robot_from_dict(robot_part, source=source)
    parts = {}
    try:
        for name, cls in _SECTIONS.items():
            parts[name] = _build(cls, data.get(name, {}), name)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    return Config(robot=robot, **parts)


def load_config(source="paper", overrides: Mapping[str, Any] | None = None) -> Config:
    """Load a whole preset or TOML file: robot, gait, fuzzy bank, controller, simulation.

    Raises
    ------
    ConfigError
        Naming the file and the field.
    """
    data, label = _resolve(source, seen=())
    if overrides:
        data = _merge(data, _undot(overrides, "<overrides>"), "<overrides>")
        label = f"{label} + overrides"
    return config_from_dict(data, source=label)

