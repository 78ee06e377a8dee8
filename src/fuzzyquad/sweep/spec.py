"""Sweep specifications: a TOML file that expands to cases, checked before anything runs.

Example (``examples/`` has more)::

    name = "mass-push"               # the default output folder is sweep-NAME: 1-64 letters,
                                     # digits, ".", "_", "-", starting with a letter or digit
    config = "paper"                 # a preset or a TOML path, or a list of them (an axis)
    controllers = ["fuzzy", "backstepping"]
    baseline = []                    # controllers run without the [parameters] grid ...
    baseline_parameters = []         # ... except over these of its paths
    duration = 20.0
    engine = "native"                # the plant: "native" or "mujoco" (the mujoco extra)
    seeds = 1                        # seeds 0 .. seeds-1 per case
    measures = ["status", "max_tracking_error_rad", "peak_voltage_V", "min_normal_force_N"]

    [overrides]                      # applied to every case
    "gait.touchdown_speed" = 0.05

    [perturbation]                   # one kind: kind = "mass", values = [...]; or a grid:
    mass = [0.0, 0.2, 0.4]           # fractional body-mass increase from t = 3 s
    push = {linspace = [0, 200, 5]}  # N m for 0.15 s from t = 3 s; or {logspace = [a, b, n]}

    [parameters]                     # any parameter path of the config, swept as a grid
    "fuzzy.e_max" = {logspace = [-3, -1, 3]}

The perturbations are those of :mod:`fuzzyquad.stability.margins` (``mass``, ``push``,
``noise``); several kinds in one case act together. The measures ``mass_margin``,
``push_margin`` and ``noise_margin`` run :func:`fuzzyquad.stability.margin` on the case's
configuration at one point, the paper's (a push at t = 3 s in the scenarios' direction,
the noise of the case's seed): the largest value that survives with every value checked
below it, and ``*_fails`` the smallest found to fail. They search their own
perturbation, so they go with no ``[perturbation]``. The margins over the gait cycle's
phases and over seeds are ``fuzzyquad margin``'s (a point each is the sweep's unit).

Every case is one run (or one margin search); its id is a hash of its full configuration
(the resolved config and the config's name, which is a column of its row), the baseline
flag, controller, perturbation, parameters, seed, duration, measures, and the code: the
hash of the package's source files with the releases of numpy, scipy, numba, llvmlite
and mujoco (:mod:`fuzzyquad._code`). A sweep rerun after an upgrade or an edit of the
package runs every case again.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import read_user_text
from ..config import load_config, validation_group
from ..errors import ConfigError, InputError
from ..sim.driver import MAX_DURATION, MAX_SAMPLES

__all__ = [
    "SweepSpec",
    "load_spec",
    "spec_from_dict",
    "case_id",
    "MEASURES",
    "KINDS",
    "MARGIN_MEASURES",
    "MAX_SEEDS",
    "MAX_VALUES",
    "MAX_CASES",
    "NAME_PATTERN",
]

KINDS = ("mass", "push", "noise")
CONTROLLERS = ("fuzzy", "backstepping")
#: Measures that run a margin search (:func:`fuzzyquad.stability.margin` at the paper's point).
MARGIN_MEASURES = ("mass_margin", "push_margin", "noise_margin")
#: Measures a case can report (scalars of the run's summary, two analyses, the margins).
MEASURES = (
    "status",
    "duration_s",
    "max_tracking_error_rad",
    "min_normal_force_N",
    "zmp_margin_min_m",
    "peak_voltage_V",
    "time_at_voltage_limit_s",
    "actuator_limited_s",
    "estimation_rms_angle_rad",
    "estimation_rms_rate_rad_s",
    "spectral_radius",
) + MARGIN_MEASURES
#: Plants a sweep can run on (:func:`fuzzyquad.simulate`'s ``engine``).
ENGINES = ("native", "mujoco")
#: Most seeds per case: 10000 already pin a survival fraction to within 1% (the 95% Wilson
#: interval's half-width is at most 0.98 / sqrt(seeds)).
MAX_SEEDS = 10_000
#: Most values of one axis (a list, or the count of a linspace or logspace): far finer than
#: any parameter or perturbation can be told apart by a run.
MAX_VALUES = 100_000
#: Most cases of a spec, counted before any is made: a million 20 s walks are over two days
#: of one core, and the list of cases alone holds about a gigabyte.
MAX_CASES = 1_000_000
#: What a sweep's ``name`` may be: it names the default output folder ``sweep-NAME``, so it is
#: one plain path component (no separator, not ``.`` or ``..``, no leading dot) of at most 64 characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
_KEYS = (
    "config",
    "controllers",
    "baseline",
    "baseline_parameters",
    "duration",
    "engine",
    "seeds",
    "measures",
    "overrides",
    "perturbation",
    "parameters",
    "name",
    "description",
)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (see the module docstring)."""

    name: str
    configs: tuple  # preset names or TOML paths
    controllers: tuple  # run over the [parameters] grid
    baseline: tuple  # run once per config, perturbation and seed, without the grid ...
    baseline_parameters: tuple  # ... except over these paths of it
    duration: float
    seeds: int
    measures: tuple
    overrides: tuple  # ((path, value), ...)
    perturbation: tuple  # ((kind, (v1, v2, ...)), ...), kinds in KINDS order
    parameters: tuple  # ((path, (v1, v2, ...)), ...)
    source: str = "<dict>"
    engine: str = "native"

    @property
    def values(self) -> tuple:
        """The values of the one perturbation kind (``(0.0,)`` for none)."""
        if len(self.perturbation) > 1:
            raise InputError("values: this spec perturbs several kinds; see .perturbation")
        return self.perturbation[0][1] if self.perturbation else (0.0,)

    @property
    def n_cases(self) -> int:
        """How many cases :meth:`cases` makes (counted, not made)."""
        return _count(
            self.configs,
            self.controllers,
            self.baseline,
            self.baseline_parameters,
            self.perturbation,
            self.parameters,
            self.seeds,
        )

    def cases(self) -> list[dict]:
        """Every case: config x parameter grid x controller x perturbation grid x seed, then
        the baseline controllers over the grid of ``baseline_parameters`` only."""
        names = [p for p, _ in self.parameters]
        grid = list(itertools.product(*[vals for _, vals in self.parameters]))
        kinds = [k for k, _ in self.perturbation]
        perturbations = [
            dict(zip(kinds, combo))
            for combo in itertools.product(*[vals for _, vals in self.perturbation])
        ]
        pert_json = [_canonical(p) for p in perturbations]
        out = []

        def add(config, head, controller, params, baseline):
            # the ids hash what the case's fields serialize to; the configuration's part and
            # each perturbation's are serialized once, so a million cases take seconds
            params_json = _canonical(params)
            for pert, pj in zip(perturbations, pert_json):
                for seed in range(self.seeds):
                    out.append(
                        {
                            "config": config,
                            "controller": controller,
                            "baseline": baseline,
                            "perturbation": pert,
                            "seed": seed,
                            "duration": self.duration,
                            "engine": self.engine,
                            "parameters": params,
                            "measures": list(self.measures),
                            "case_id": _case_digest(
                                head, controller, baseline, pj, params_json, seed
                            ),
                        }
                    )

        for config in self.configs:
            head = _config_head(
                config, load_config(config).to_dict(), self.duration, self.measures, self.engine
            )
            for combo in grid:
                params = dict(self.overrides) | dict(zip(names, combo))
                for controller in self.controllers:
                    add(config, head, controller, params, False)
            sub = [(p, vals) for p, vals in self.parameters if p in self.baseline_parameters]
            for combo in itertools.product(*[vals for _, vals in sub]):
                params = dict(self.overrides) | dict(zip([p for p, _ in sub], combo))
                for controller in self.baseline:
                    add(config, head, controller, params, True)
        return out


def _count(
    configs, controllers, baseline, baseline_parameters, perturbation, parameters, seeds
) -> int:
    """How many cases :meth:`SweepSpec.cases` makes, from the axes' lengths alone."""
    grid = math.prod(len(vals) for _, vals in parameters)
    sub = math.prod(len(vals) for path, vals in parameters if path in baseline_parameters)
    return (
        len(configs)
        * (grid * len(controllers) + sub * len(baseline))
        * math.prod(len(vals) for _, vals in perturbation)
        * seeds
    )


def case_id(case: dict, resolved: dict) -> str:
    """A hash of everything that determines a case's row: the resolved base configuration
    (``resolved``, its ``to_dict()``), the case's fields (the config's name and the baseline
    flag too: they are columns of the row) and the code that computes it: the hash of the
    package's source files and the releases of its libraries
    (:func:`fuzzyquad._code.code_identity`), so that a row of other code is never reused."""
    head = _config_head(
        case["config"], resolved, case["duration"], case["measures"], case.get("engine", "native")
    )
    return _case_digest(
        head,
        case["controller"],
        case["baseline"],
        _canonical(case["perturbation"]),
        _canonical(case["parameters"]),
        case["seed"],
    )


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True)


def _config_head(config, resolved: dict, duration, measures, engine: str = "native") -> bytes:
    """The digest of a case's fields that a sweep's cases of one config share."""
    from .._code import code_identity

    blob = _canonical(
        {
            "config": config,
            "resolved": resolved,
            "code": code_identity(),
            "duration": duration,
            "measures": list(measures),
            # the native engine's cases keep the ids they had before engines were an option
            **({"engine": engine} if engine != "native" else {}),
        }
    )
    return hashlib.sha256(blob.encode()).digest()


def _case_digest(
    head: bytes, controller, baseline, perturbation_json: str, parameters_json: str, seed
) -> str:
    # NUL cannot occur in JSON text (it is escaped there), so the fields cannot run together
    fields = (
        f"\0{controller}\0{bool(baseline)}\0{perturbation_json}\0{parameters_json}\0{int(seed)}"
    )
    return hashlib.sha256(head + fields.encode()).hexdigest()[:16]


def _fail(source, where, msg):
    raise ConfigError(f"{source}: {where}: {msg}")


def _number(source, where, x, *, positive=False):
    if isinstance(x, int) and not isinstance(x, bool):
        try:
            float(x)
        except OverflowError:  # an integer beyond the floats (TOML's integers have no bound)
            _fail(
                source, where, f"expected a finite number, got an integer of {x.bit_length()} bits"
            )
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        _fail(source, where, f"expected a finite number, got {x!r}")
    if positive and not x > 0:
        _fail(source, where, f"must be > 0, got {x!r}")
    return float(x)


def _values(source, where, spec) -> tuple:
    """A list, or {linspace = [a, b, n]} / {logspace = [a, b, n]} (n >= 1)."""
    if isinstance(spec, dict):
        if len(spec) != 1 or next(iter(spec)) not in ("linspace", "logspace"):
            _fail(
                source, where, f"expected a list or a table with linspace or logspace, got {spec!r}"
            )
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or len(args) != 3:
            _fail(source, where, f"{kind}: expected [start, stop, count], got {args!r}")
        a, b = _number(source, where, args[0]), _number(source, where, args[1])
        n = args[2]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            _fail(source, where, f"{kind}: count must be a positive integer, got {n!r}")
        if n > MAX_VALUES:
            _fail(
                source, where, f"{kind}: at most {MAX_VALUES} values per axis, got a count of {n}"
            )
        # the values are floats: a span or a power beyond them would be inf (or NaN), with a warning
        if kind == "linspace" and not math.isfinite(b - a):
            _fail(
                source,
                where,
                f"linspace: the span from {a:g} to {b:g} is beyond the floating-point numbers",
            )
        if kind == "logspace" and max(a, b) > math.log10(sys.float_info.max):
            _fail(source, where, f"logspace: 10^{max(a, b):g} is beyond the floating-point numbers")
        vals = np.linspace(a, b, n) if kind == "linspace" else np.logspace(a, b, n)
        return _distinct(source, where, tuple(float(v) for v in vals))
    if not isinstance(spec, list):
        _fail(source, where, f"expected a list of values, got {spec!r}")
    if not spec:
        _fail(source, where, "empty list of values")
    if len(spec) > MAX_VALUES:
        _fail(source, where, f"at most {MAX_VALUES} values per axis, got {len(spec)}")
    for v in spec:
        if not isinstance(v, (bool, int, float, str)):
            _fail(source, where, f"expected numbers, strings or booleans, got {v!r}")
    # one kind of value per axis: a parameter takes numbers, strings or booleans, never a
    # mix, and a mix is a typo (true for 1, "0.5" for 0.5) that would otherwise surface
    # as a rejected case deep in a configuration's own message, or not at all where a
    # field converts what it is given
    kinds = [_kind(v) for v in spec]
    if len(set(kinds)) > 1:
        odd = next(v for v, k in zip(spec, kinds) if k != kinds[0])
        # JSON spells scalars as TOML does (true, "fast"), unlike repr (True, 'fast')
        _fail(
            source,
            where,
            f"values of mixed types: {json.dumps(odd)} ({_kind(odd)}) among {_kind(spec[0])}s "
            f"{json.dumps(spec)}; an axis takes values of one type",
        )
    return _distinct(source, where, tuple(spec))


def _kind(value) -> str:
    """``"number"`` (int or float alike: 1 and 1.0 are one value), ``"boolean"`` or ``"string"``."""
    return (
        "boolean" if isinstance(value, bool) else "string" if isinstance(value, str) else "number"
    )


def _distinct(source, where, values: tuple) -> tuple:
    """``values``, unless one is listed twice (1 and 1.0 are the same case)."""
    try:
        keys = [
            float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
            for v in values
        ]
    except OverflowError:  # an integer beyond the floats (TOML's integers have no bound)
        _fail(source, where, "an integer is beyond the floating-point numbers")
    if len(set(map(repr, keys))) != len(keys):
        _fail(source, where, f"a value is listed twice: {list(values)!r}")
    return values


def _name(source, data) -> str:
    """The spec's ``name`` (default: the file's name without ``.toml``, ``unnamed`` for a dict
    without a file), one path component of :data:`NAME_PATTERN`."""
    given = "name" in data
    name = data["name"] if given else "unnamed" if source == "<dict>" else Path(source).stem
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        where = (
            "name" if given else f"name (from the file name {Path(source).name!r}; give name = ...)"
        )
        _fail(
            source,
            where,
            f"expected 1 to 64 letters, digits, '.', '_' or '-', starting with a letter or digit "
            f"(it names the folder sweep-NAME), got {name!r}",
        )
    return name


def _controllers(source, where, value, *, allow_empty) -> tuple:
    if (
        not isinstance(value, list)
        or (not value and not allow_empty)
        or any(c not in CONTROLLERS for c in value)
    ):
        _fail(
            source,
            where,
            f"expected a {'' if allow_empty else 'non-empty '}list of 'fuzzy' and 'backstepping', "
            f"got {value!r}",
        )
    if len(set(value)) != len(value):
        _fail(source, where, f"a controller is listed twice: {value!r}")
    return tuple(value)


def _perturbation(source, pert) -> tuple:
    """``{kind, values}``, ``{kind = "none"}`` or ``{mass = [...], push = [...], ...}``."""
    if not isinstance(pert, dict):
        _fail(source, "perturbation", f"expected a table, got {pert!r}")
    if "kind" in pert or "values" in pert:
        if set(pert) - {"kind", "values"}:
            _fail(
                source,
                "perturbation",
                f"give kind and values, or one list per kind, not both: {pert!r}",
            )
        kind = pert.get("kind", "none")
        if kind == "none":
            if "values" in pert:
                _fail(source, "perturbation.values", "kind 'none' takes no values")
            return ()
        if kind not in KINDS:
            _fail(source, "perturbation.kind", f"expected none, {', '.join(KINDS)}, got {kind!r}")
        pert, single = {kind: pert.get("values")}, True
    else:
        single = False
    unknown = sorted(set(pert) - set(KINDS))
    if unknown:
        _fail(
            source,
            f"perturbation.{unknown[0]}",
            f"unknown perturbation (known: {', '.join(KINDS)})",
        )
    out = []
    for kind in KINDS:
        if kind not in pert:
            continue
        where = "perturbation.values" if single else f"perturbation.{kind}"
        vals = _values(source, where, pert[kind])
        for v in vals:
            _number(source, where, v)
            if v < 0:
                _fail(source, where, f"must be >= 0, got {v!r}")
        out.append((kind, tuple(float(v) for v in vals)))
    return tuple(out)


def spec_from_dict(data: dict, *, source: str = "<dict>") -> SweepSpec:
    """Validate a spec's nested dict; one :class:`~fuzzyquad.errors.ConfigError` names the field.

    Every parameter value is also checked by building the case's configuration, so a value
    the config's own validation rejects fails here, before any case runs.
    """
    if not isinstance(data, dict):
        _fail(source, "spec", f"expected a table, got {type(data).__name__}")
    unknown = sorted(
        set(data) - set(_KEYS), key=str
    )  # a dict built in code may have keys of any type
    if unknown:
        _fail(source, unknown[0], f"unknown key (known: {', '.join(_KEYS)})")
    name = _name(source, data)
    configs = data.get("config", "paper")
    configs = [configs] if isinstance(configs, str) else configs
    if not isinstance(configs, list) or not configs or not all(isinstance(c, str) for c in configs):
        _fail(
            source,
            "config",
            f"expected a preset name or a TOML path, or a list of them, got {configs!r}",
        )
    if len(set(configs)) != len(configs):
        _fail(source, "config", f"a config is listed twice: {configs!r}")
    controllers = _controllers(
        source, "controllers", data.get("controllers", ["fuzzy"]), allow_empty=False
    )
    baseline = _controllers(source, "baseline", data.get("baseline", []), allow_empty=True)
    both = sorted(set(controllers) & set(baseline))
    if both:
        _fail(
            source,
            "baseline",
            f"{both[0]!r} is also in controllers (a baseline runs without the grid)",
        )
    duration = _number(source, "duration", data.get("duration", 20.0), positive=True)
    if duration > MAX_DURATION:
        _fail(
            source,
            "duration",
            f"at most {MAX_DURATION:g} s of simulated time per run, got {duration:g}",
        )
    engine = data.get("engine", "native")
    if engine not in ENGINES:
        _fail(source, "engine", f"expected one of {', '.join(map(repr, ENGINES))}, got {engine!r}")
    seeds = data.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        _fail(source, "seeds", f"expected a positive integer, got {seeds!r}")
    if seeds > MAX_SEEDS:
        _fail(source, "seeds", f"at most {MAX_SEEDS} seeds per case, got {seeds}")
    measures = data.get("measures", ["status", "max_tracking_error_rad"])
    if not isinstance(measures, list) or not measures:
        _fail(source, "measures", f"expected a non-empty list, got {measures!r}")
    for m in measures:
        if m not in MEASURES:
            _fail(source, "measures", f"unknown measure {m!r} (known: {', '.join(MEASURES)})")
    overrides = data.get("overrides", {})
    if not isinstance(overrides, dict):
        _fail(source, "overrides", f"expected a table of parameter paths, got {overrides!r}")
    if engine != "native":
        native_only = [m for m in measures if m in MARGIN_MEASURES or m == "spectral_radius"]
        if native_only:
            _fail(
                source,
                "measures",
                f"{native_only[0]!r} is computed on the native engine only (engine = {engine!r})",
            )
    perturbation = _perturbation(source, data.get("perturbation", {"kind": "none"}))
    if perturbation and any(m in MARGIN_MEASURES for m in measures):
        _fail(
            source,
            "measures",
            "a margin measure searches its own perturbation: give no [perturbation]",
        )
    from ..stability.margins import PERTURBATION_TIME, PUSH_DURATION

    kinds = {k for k, _ in perturbation}
    if kinds & {"mass", "push"} and not duration > PERTURBATION_TIME + PUSH_DURATION * (
        "push" in kinds
    ):
        _fail(
            source,
            "duration",
            f"the mass and push perturbations act from t = {PERTURBATION_TIME:g} s: runs of "
            f"{duration:g} s would never meet them",
        )
    if any(m in MARGIN_MEASURES for m in measures):
        if not duration > PERTURBATION_TIME + PUSH_DURATION:
            _fail(
                source,
                "duration",
                f"a margin needs runs longer than {PERTURBATION_TIME + PUSH_DURATION:g} s "
                f"(perturbations act from t = {PERTURBATION_TIME:g} s), got {duration!r}",
            )
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        _fail(source, "parameters", f"expected a table of parameter paths, got {params!r}")
    parameters = tuple(
        (path, _values(source, f"parameters.{path}", v)) for path, v in params.items()
    )
    baseline_parameters = data.get("baseline_parameters", [])
    if not isinstance(baseline_parameters, list) or any(
        p not in params for p in baseline_parameters
    ):
        _fail(
            source,
            "baseline_parameters",
            f"expected a list of paths of [parameters], got {baseline_parameters!r}",
        )
    if baseline_parameters and not baseline:
        _fail(source, "baseline_parameters", "given without baseline controllers")
    # counted from the axes' lengths, so that an oversized spec fails before its cases or
    # its configurations are built
    n_cases = _count(
        configs, controllers, baseline, baseline_parameters, perturbation, parameters, seeds
    )
    if n_cases > MAX_CASES:
        _fail(
            source,
            "spec",
            f"{n_cases} cases (configs x parameter grid x controllers, plus the baseline, x "
            f"perturbations x seeds), at most {MAX_CASES} allowed",
        )

    def samples(cfg, where):
        n = duration / cfg.control.sample_time  # a float: a subnormal sample_time makes it inf
        if n >= MAX_SAMPLES + 0.5:
            _fail(
                source,
                where,
                f"{duration:g} s at control.sample_time = {cfg.control.sample_time:g} s is "
                f"{n:.3g} samples per run, at most {MAX_SAMPLES:.3g} allowed",
            )

    # build each distinct configuration once: unknown paths and rejected values fail here
    for config in configs:
        try:
            base = load_config(config)
        except ConfigError as exc:
            _fail(source, "config", str(exc))
        over = base
        if overrides:
            try:
                over = base.with_overrides(overrides)
            except (ConfigError, InputError) as exc:
                _fail(source, "overrides", str(exc))
        samples(over, "duration")
        checked = set()
        for path, vals in parameters:
            for v in vals:
                if (path, repr(v)) in checked:
                    continue
                checked.add((path, repr(v)))
                try:
                    one = base.with_overrides({**overrides, path: v})
                except (ConfigError, InputError) as exc:
                    _fail(source, f"parameters.{path}", f"value {v!r} rejected on {config}: {exc}")
                samples(one, f"parameters.{path}")
        # values valid one at a time can still clash together (y_small < y_big): the grid
        # of each group of fields checked together, since fields of different groups are
        # checked apart and cannot clash (a grid over two sections costs their sum, not product)
        groups: dict[str, list[tuple[str, tuple]]] = {}
        for path, vals in parameters:
            groups.setdefault(validation_group(path), []).append((path, vals))
        for group in groups.values():
            names = [p for p, _ in group]
            for combo in itertools.product(*[vals for _, vals in group]) if len(group) > 1 else ():
                try:
                    base.with_overrides({**overrides, **dict(zip(names, combo))})
                except (ConfigError, InputError) as exc:
                    _fail(
                        source,
                        "parameters",
                        f"the combination {dict(zip(names, combo))} is rejected on {config}: {exc}",
                    )
    spec = SweepSpec(
        name=name,
        configs=tuple(configs),
        controllers=controllers,
        baseline=baseline,
        baseline_parameters=tuple(p for p in params if p in baseline_parameters),
        duration=duration,
        seeds=seeds,
        measures=tuple(measures),
        overrides=tuple(sorted(overrides.items())),
        perturbation=perturbation,
        parameters=parameters,
        source=source,
        engine=engine,
    )
    return spec


def load_spec(path) -> SweepSpec:
    """Read and validate a sweep spec from a TOML file."""
    path = Path(path)
    text = read_user_text(path, "sweep spec", ConfigError)
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer of more digits than Python converts
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return spec_from_dict(data, source=str(path))
