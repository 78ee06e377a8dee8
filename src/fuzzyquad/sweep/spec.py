"""Sweep specifications: a TOML file that expands to cases, checked before anything runs.

Example (``examples/`` has more)::

    config = "paper"                 # a preset or a TOML path
    controllers = ["fuzzy", "backstepping"]
    duration = 20.0
    seeds = 1                        # seeds 0 .. seeds-1 per case
    measures = ["status", "max_tracking_error_rad", "peak_voltage_V", "min_normal_force_N"]

    [overrides]                      # applied to every case
    "gait.touchdown_speed" = 0.05

    [perturbation]
    kind = "mass"                    # none, mass, push or noise (as fuzzyquad.stability.margins)
    values = [0.0, 0.2, 0.4]         # or {linspace = [a, b, n]} or {logspace = [a, b, n]}

    [parameters]                     # any parameter path of the config, swept as a grid
    "fuzzy.e_max" = {logspace = [-3, -1, 3]}

Every case is one run; its id is a hash of its full configuration and seed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import load_config
from ..errors import ConfigError, InputError

__all__ = ["SweepSpec", "load_spec", "spec_from_dict", "MEASURES", "KINDS"]

KINDS = ("none", "mass", "push", "noise")
#: Measures a case can report (scalars of the run's summary, and two analyses).
MEASURES = ("status", "duration_s", "max_tracking_error_rad", "min_normal_force_N", "zmp_margin_min_m",
            "peak_voltage_V", "actuator_limited_s", "spectral_radius")
_KEYS = ("config", "controllers", "duration", "seeds", "measures", "overrides", "perturbation", "parameters",
         "name", "description")


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (see the module docstring)."""

    name: str
    config: str
    controllers: tuple
    duration: float
    seeds: int
    measures: tuple
    overrides: tuple        # ((path, value), ...)
    kind: str
    values: tuple
    parameters: tuple       # ((path, (v1, v2, ...)), ...)
    source: str = "<dict>"

    def cases(self) -> list[dict]:
        """Every case: controller x perturbation value x parameter grid x seed."""
        names = [p for p, _ in self.parameters]
        grids = [vals for _, vals in self.parameters] or [()]
        out = []
        combos = itertools.product(*grids) if self.parameters else [()]
        for combo in combos:
            params = dict(self.overrides)
            params.update(dict(zip(names, combo)))
            for ctrl in self.controllers:
                for value in self.values:
                    for seed in range(self.seeds):
                        case = {"config": self.config, "controller": ctrl, "kind": self.kind, "value": value,
                                "seed": seed, "duration": self.duration, "parameters": params,
                                "measures": list(self.measures)}
                        case["case_id"] = case_id(case)
                        out.append(case)
        return out


def case_id(case: dict) -> str:
    """A hash of everything that determines a case's run (and the package version)."""
    from .._version import __version__

    blob = json.dumps({k: case[k] for k in ("config", "controller", "kind", "value", "seed", "duration",
                                             "parameters", "measures")} | {"version": __version__},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _fail(source, where, msg):
    raise ConfigError(f"{source}: {where}: {msg}")


def _number(source, where, x, *, positive=False):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        _fail(source, where, f"expected a finite number, got {x!r}")
    if positive and not x > 0:
        _fail(source, where, f"must be > 0, got {x!r}")
    return float(x)


def _values(source, where, spec) -> tuple:
    """A list, or {linspace = [a, b, n]} / {logspace = [a, b, n]} (n >= 1)."""
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in ("linspace", "logspace"):
            _fail(source, where, f"expected a list or a table with linspace or logspace, got {spec!r}")
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or len(args) != 3:
            _fail(source, where, f"{kind}: expected [start, stop, count], got {args!r}")
        a, b = _number(source, where, args[0]), _number(source, where, args[1])
        n = args[2]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            _fail(source, where, f"{kind}: count must be a positive integer, got {n!r}")
        vals = np.linspace(a, b, n) if kind == "linspace" else np.logspace(a, b, n)
        return tuple(float(v) for v in vals)
    if not isinstance(spec, list):
        _fail(source, where, f"expected a list of values, got {spec!r}")
    if not spec:
        _fail(source, where, "empty list of values")
    return tuple(spec)


def spec_from_dict(data: dict, *, source: str = "<dict>") -> SweepSpec:
    """Validate a spec's nested dict; one :class:`~fuzzyquad.errors.ConfigError` names the field.

    Every parameter value is also checked by building the case's configuration, so a value
    the config's own validation rejects fails here, before any case runs.
    """
    if not isinstance(data, dict):
        _fail(source, "spec", f"expected a table, got {type(data).__name__}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        _fail(source, unknown[0], f"unknown key (known: {', '.join(_KEYS)})")
    config = data.get("config", "paper")
    if not isinstance(config, str):
        _fail(source, "config", f"expected a preset name or a TOML path, got {config!r}")
    controllers = data.get("controllers", ["fuzzy"])
    if not isinstance(controllers, list) or not controllers or any(c not in ("fuzzy", "backstepping")
                                                                    for c in controllers):
        _fail(source, "controllers", f"expected a non-empty list of 'fuzzy' and 'backstepping', got {controllers!r}")
    duration = _number(source, "duration", data.get("duration", 20.0), positive=True)
    seeds = data.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        _fail(source, "seeds", f"expected a positive integer, got {seeds!r}")
    measures = data.get("measures", ["status", "max_tracking_error_rad"])
    if not isinstance(measures, list) or not measures:
        _fail(source, "measures", f"expected a non-empty list, got {measures!r}")
    for m in measures:
        if m not in MEASURES:
            _fail(source, "measures", f"unknown measure {m!r} (known: {', '.join(MEASURES)})")
    overrides = data.get("overrides", {})
    if not isinstance(overrides, dict):
        _fail(source, "overrides", f"expected a table of parameter paths, got {overrides!r}")
    pert = data.get("perturbation", {"kind": "none"})
    if not isinstance(pert, dict) or set(pert) - {"kind", "values"}:
        _fail(source, "perturbation", f"expected a table with kind and values, got {pert!r}")
    kind = pert.get("kind", "none")
    if kind not in KINDS:
        _fail(source, "perturbation.kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    if kind == "none":
        values = (0.0,)
    else:
        values = _values(source, "perturbation.values", pert.get("values"))
        for v in values:
            _number(source, "perturbation.values", v)
            if v < 0:
                _fail(source, "perturbation.values", f"must be >= 0, got {v!r}")
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        _fail(source, "parameters", f"expected a table of parameter paths, got {params!r}")
    parameters = tuple((path, _values(source, f"parameters.{path}", v)) for path, v in params.items())
    # build each distinct configuration once: unknown paths and rejected values fail here
    try:
        base = load_config(config)
    except ConfigError as exc:
        _fail(source, "config", str(exc))
    checked = set()
    for path, vals in parameters:
        for v in vals:
            if (path, repr(v)) in checked:
                continue
            checked.add((path, repr(v)))
            try:
                base.with_overrides({**overrides, path: v})
            except (ConfigError, InputError) as exc:
                _fail(source, f"parameters.{path}", f"value {v!r} rejected: {exc}")
    if overrides:
        try:
            base.with_overrides(overrides)
        except (ConfigError, InputError) as exc:
            _fail(source, "overrides", str(exc))
    return SweepSpec(name=str(data.get("name", Path(source).stem)), config=config, controllers=tuple(controllers),
                     duration=duration, seeds=seeds, measures=tuple(measures),
                     overrides=tuple(sorted(overrides.items())), kind=kind, values=tuple(float(v) for v in values),
                     parameters=parameters, source=source)


def load_spec(path) -> SweepSpec:
    """Read and validate a sweep spec from a TOML file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such sweep spec")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return spec_from_dict(data, source=str(path))
