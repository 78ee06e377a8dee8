"""Robot parameters: frozen, typed, validated at construction, loaded from TOML presets.

A preset is a TOML file with the tables ``[links]`` (paper Table 5), ``[motor]``
(paper Table 1) and ``[contact]``, plus ``name``, ``gravity`` and an optional
``description``. A user file may start from a shipped preset with ``base = "paper"``
and give only the values it changes::

    base = "paper"
    [links]
    mass = [3, 7, 3, 7, 3, 7, 7, 7, 14]   # a heavier body

Every value is checked when the objects are built, from a file or from code: a
missing or unknown key, a wrong type, a NaN, a non-positive mass or length, an
inconsistent gear ratio each raise one :class:`~fuzzyquad.errors.ConfigError`
that names the file and the field.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, cast

from ._validate import build, check, merge, number, set_field, undot, vector
from .errors import ConfigError

__all__ = [
    "Links",
    "Motors",
    "Contact",
    "Robot",
    "N_LINKS",
    "N_MOTORS",
]

N_LINKS = 9
N_MOTORS = 8
_TOP_LEVEL = ("name", "description", "gravity", "links", "motor", "contact")
#: Tables of the same file read by :mod:`fuzzyquad.config` (walking), not by the robot.
_WALKING = ("gait", "fuzzy", "control", "simulation")


# ----------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class Links:
    """The nine links (paper Table 5), indexed as in the paper: entry ``i`` is link ``i + 1``.

    Parameters
    ----------
    mass : tuple of 9 float
        Link masses in kg (> 0).
    length : tuple of 9 float
        Link lengths in m (> 0). Link 9 is the body, from rear hip to front hip.
    inertia : tuple of 9 float, optional
        Moments of inertia about each link's CoM in kg m^2 (>= 0). Default: uniform
        rods, ``m l^2 / 12``.
    com : tuple of 9 float, optional
        Position of each CoM along its link, as a fraction of the length measured from
        the joint nearer the body (the hip for thighs, the knee for shanks, the rear hip
        for the body), in [0, 1]. Default 0.5 (uniform rods).
    """

    mass: tuple[float, ...]
    length: tuple[float, ...]
    inertia: tuple[float, ...] | None = None
    com: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        mass = vector(self.mass, N_LINKS, "links.mass")
        length = vector(self.length, N_LINKS, "links.length")
        check(mass, "links.mass", low=0.0, strict=True)
        check(length, "links.length", low=0.0, strict=True)
        if self.inertia is None:
            inertia = tuple(m * l * l / 12.0 for m, l in zip(mass, length))
            for i, v in enumerate(inertia):
                if not v < float("inf"):  # finite mass and length whose m l^2 overflows
                    raise ConfigError(
                        f"links.inertia[{i}]: the uniform rod's m l^2 / 12 is not finite (mass "
                        f"{mass[i]:g}, length {length[i]:g}); give links.inertia"
                    )
        else:
            inertia = vector(self.inertia, N_LINKS, "links.inertia")
            check(inertia, "links.inertia", low=0.0, strict=False)
        com = (0.5,) * N_LINKS if self.com is None else vector(self.com, N_LINKS, "links.com")
        check(com, "links.com", low=0.0, strict=False, high=1.0)
        for name, value in (("mass", mass), ("length", length), ("inertia", inertia), ("com", com)):
            set_field(self, name, value)

    @property
    def total_mass(self) -> float:
        """Sum of the nine link masses in kg."""
        return float(sum(self.mass))


@dataclass(frozen=True)
class Motors:
    """The eight geared DC servomotors (paper Table 1, eqs 10-13).

    Each electrical or mechanical value is one number for all motors or a list of eight,
    in the motor order hip A, knee A, hip B, knee B, hip C, knee C, hip D, knee D.

    Parameters
    ----------
    R_a : armature resistance in ohm (> 0).
    K_E : back-EMF constant in V s/rad (>= 0).
    K_T : torque constant in N m/A (> 0).
    B_m : viscous friction at the rotor in N m s/rad (>= 0).
    J_m : rotor inertia in kg m^2 (>= 0). The ``paper`` preset reads Table 1's 0.51 as
        kg cm^2, i.e. 0.51e-4 kg m^2 (see docs/paper-map.md).
    gear_ratio : N, motor turns per joint turn (>= 1): motor angle = N x joint angle.
    V_t : rated (and, when ``saturate``, maximum) terminal voltage in V (> 0).
    saturate : clip the voltages to +-V_t before they reach the motors.
    W : optional, the paper's notation for the gear, joint/motor angle, as ``"1:10"`` or
        ``0.1``; when given it must equal ``1 / gear_ratio`` for every motor.
    """

    R_a: tuple[float, ...] | float
    K_E: tuple[float, ...] | float
    K_T: tuple[float, ...] | float
    B_m: tuple[float, ...] | float
    J_m: tuple[float, ...] | float
    gear_ratio: tuple[float, ...] | float
    V_t: float
    saturate: bool = False
    W: str | float | None = None

    def __post_init__(self) -> None:
        for name, strict in (
            ("R_a", True),
            ("K_E", False),
            ("K_T", True),
            ("B_m", False),
            ("J_m", False),
            ("gear_ratio", True),
        ):
            raw = getattr(self, name)
            values = vector(raw, N_MOTORS, f"motor.{name}", broadcast=True)
            scalar = not isinstance(raw, (list, tuple)) and not hasattr(raw, "__len__")
            check(values[0] if scalar else values, f"motor.{name}", low=0.0, strict=strict)
            set_field(self, name, values)
        for i, n in enumerate(_eight(self.gear_ratio)):
            if n < 1.0:
                raise ConfigError(
                    f"motor.gear_ratio[{i}]: a servo gear reduces speed, so N = motor/joint "
                    f"turns must be >= 1, got {n:g}"
                )
        set_field(self, "V_t", number(self.V_t, "motor.V_t"))
        check(self.V_t, "motor.V_t", low=0.0, strict=True)
        if not isinstance(self.saturate, bool):
            raise ConfigError(f"motor.saturate: expected true or false, got {self.saturate!r}")
        if self.W is not None:
            w = _parse_ratio(self.W, "motor.W")
            for i, n in enumerate(_eight(self.gear_ratio)):
                if abs(w * n - 1.0) > 1e-9:
                    raise ConfigError(
                        f"motor.W: inconsistent gear ratio: W = {self.W!r} means N = {1 / w:g}, "
                        f"but motor.gear_ratio[{i}] = {n:g}"
                    )

    @property
    def armature(self) -> tuple[float, ...]:
        """Reflected rotor inertia ``N^2 J_m`` on each joint, kg m^2."""
        return tuple(n * n * j for n, j in zip(_eight(self.gear_ratio), _eight(self.J_m)))

    @property
    def damping(self) -> tuple[float, ...]:
        """Joint damping ``N^2 (B_m + K_T K_E / R_a)`` (viscous + back-EMF), N m s/rad."""
        return tuple(
            n * n * (b + kt * ke / r)
            for n, b, kt, ke, r in zip(
                _eight(self.gear_ratio),
                _eight(self.B_m),
                _eight(self.K_T),
                _eight(self.K_E),
                _eight(self.R_a),
            )
        )

    @property
    def gain(self) -> tuple[float, ...]:
        """Stall torque per volt at the joint, ``N K_T / R_a``, N m/V."""
        return tuple(
            n * kt / r
            for n, kt, r in zip(_eight(self.gear_ratio), _eight(self.K_T), _eight(self.R_a))
        )


def _eight(value: tuple[float, ...] | float) -> tuple[float, ...]:
    # a per-motor field after __post_init__: always a tuple of eight (for the type checker)
    return cast(tuple[float, ...], value)


def _parse_ratio(value: Any, where: str) -> float:
    if isinstance(value, str):
        parts = value.split(":")
        try:
            a, b = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(
                f"{where}: expected 'joint:motor' such as '1:10', got {value!r}"
            ) from None
        if not (0 < a < float("inf") and 0 < b < float("inf")):
            raise ConfigError(f"{where}: both sides of {value!r} must be finite numbers > 0")
        return a / b
    w = number(value, where)
    check(w, where, low=0.0, strict=True)
    return w


@dataclass(frozen=True)
class Contact:
    """Ground contact: point feet, plastic impacts, Coulomb friction for the checks.

    Parameters
    ----------
    friction : Coulomb coefficient mu used by the unilateral checks (> 0).
    """

    friction: float = 0.8

    def __post_init__(self) -> None:
        set_field(self, "friction", number(self.friction, "contact.friction"))
        check(self.friction, "contact.friction", low=0.0, strict=True)


@dataclass(frozen=True)
class Robot:
    """All physical parameters of the planar quadruped.

    Build one with :func:`load_robot` (a preset name or a TOML path) or from code; both
    validate every field. Instances are immutable, compare and hash by value, and are picklable.
    Use :meth:`with_overrides` for a changed copy.

    Parameters
    ----------
    name : str
    gravity : float
        g in m/s^2 (>= 0; 0 switches gravity off).
    links, motors, contact : Links, Motors, Contact
    description : str
    source : str
        Where the parameters came from (a preset name or a path); informational.
    """

    name: str
    gravity: float
    links: Links
    motors: Motors
    contact: Contact = field(default_factory=Contact)
    description: str = ""
    source: str = "<code>"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"name: expected a non-empty string, got {self.name!r}")
        if not isinstance(self.description, str):
            raise ConfigError(f"description: expected a string, got {self.description!r}")
        set_field(self, "gravity", number(self.gravity, "gravity"))
        check(self.gravity, "gravity", low=0.0, strict=False)
        for name, cls in (("links", Links), ("motors", Motors), ("contact", Contact)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name}: expected a {cls.__name__}, got {getattr(self, name)!r}")

    @property
    def total_mass(self) -> float:
        """Total mass of the nine links in kg (rotors are inside the links)."""
        return self.links.total_mass

    @functools.cached_property
    def arrays(self):
        """The packed numerical model used by the compiled kernels (see :mod:`fuzzyquad.model.layout`)."""
        from .model.layout import pack  # local: params sits below model in the layering

        return pack(self)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (TOML/JSON serializable) that :func:`robot_from_dict` reads back."""

        def table(obj: Any) -> dict[str, Any]:
            out = {}
            for f in dataclasses.fields(obj):
                v = getattr(obj, f.name)
                if v is None:
                    continue
                out[f.name] = list(v) if isinstance(v, tuple) else v
            return out

        links = table(self.links)
        # derived defaults stay derived: a later change of mass or length recomputes them
        rods = [m * l * l / 12.0 for m, l in zip(self.links.mass, self.links.length)]
        if all(
            abs(i - r) <= 1e-15 * max(r, 1.0)
            for i, r in zip(cast(tuple[float, ...], self.links.inertia), rods)
        ):
            links.pop("inertia")
        return {
            "name": self.name,
            "description": self.description,
            "gravity": self.gravity,
            "links": links,
            "motor": table(self.motors),
            "contact": table(self.contact),
        }

    def with_overrides(self, overrides: Mapping[str, Any]) -> Robot:
        """A validated copy with some values changed.

        Parameters
        ----------
        overrides : mapping
            Nested tables (``{"motor": {"J_m": 0.51}}``) or dotted keys
            (``{"motor.J_m": 0.51, "links.mass": [...]}``), in the file's vocabulary.
        """
        data = merge(self.to_dict(), undot(overrides, "<overrides>"), "<overrides>")
        return robot_from_dict(data, source=f"{self.source} + overrides")


def robot_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Robot:
    """Build a :class:`Robot` from the nested-dict form of a preset (see :meth:`Robot.to_dict`).

    Raises
    ------
    ConfigError
        Naming ``source`` and the offending field.
    """
    try:
        if not isinstance(data, Mapping):
            raise ConfigError(f"expected a table of parameters, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_TOP_LEVEL) - set(_WALKING), key=str)
        if unknown:
            raise ConfigError(
                f"{unknown[0]}: unknown key (known: {', '.join(_TOP_LEVEL + _WALKING)})"
            )
        for key in ("name", "gravity", "links", "motor"):
            if key not in data:
                raise ConfigError(f"{key}: missing required key")
        return Robot(
            name=data["name"],
            gravity=data["gravity"],
            links=build(Links, data["links"], "links"),
            motors=build(Motors, data["motor"], "motor"),
            contact=build(Contact, data.get("contact", {}), "contact"),
            description=data.get("description", ""),
            source=source,
        )
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
