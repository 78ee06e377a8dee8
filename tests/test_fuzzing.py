"""Fault injection: corrupted presets, sweep specs and result files.

Each loader's contract is that bad input ends in one documented error naming the field
(:class:`~fuzzyquad.errors.ConfigError` for presets and specs,
:class:`~fuzzyquad.errors.InputError` for result files) and never in whatever a deeper layer
happens to raise (TypeError, KeyError, OverflowError, a numpy or zipfile error). hypothesis
corrupts a known-good input (the ``paper`` preset, a small valid spec, a saved short run) at
random places with random values, and the explicit tests below keep the crashes it found.

The runs are bounded and reproducible: ``derandomize=True`` draws the same examples every
time, and a few hundred examples of the pure validation cost a few seconds.
"""

from __future__ import annotations

import copy
import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fuzzyquad as fq
from fuzzyquad.config import config_from_dict
from fuzzyquad.sim.status import STATUS_NAMES
from fuzzyquad.sweep.spec import KINDS, MEASURES, SweepSpec, spec_from_dict

#: Reproducible and quiet: the same examples every run, no example database in the checkout.
FUZZ = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)

PAPER = fq.load_config("paper").to_dict()
PACKAGE = Path(fq.__file__).parent


def _package_files() -> list[tuple[str, int]]:
    """Every file under the installed package (with __pycache__), and its size."""
    return sorted(
        (p.relative_to(PACKAGE).as_posix(), p.stat().st_size)
        for p in PACKAGE.rglob("*")
        if p.is_file()
    )


# ----------------------------------------------------------------------------- tree surgery
def _paths(tree, prefix=()) -> list[tuple]:
    """The path of every table, list, list item and value inside a nested dict."""
    out = []
    items = (
        tree.items()
        if isinstance(tree, dict)
        else enumerate(tree)
        if isinstance(tree, list)
        else ()
    )
    for key, value in items:
        out.append(prefix + (key,))
        out.extend(_paths(value, prefix + (key,)))
    return out


def _tables(tree, prefix=()) -> list[tuple]:
    """The path of the root and of every nested dict."""
    out = [prefix]
    if isinstance(tree, dict):
        for key, value in tree.items():
            if isinstance(value, dict):
                out.extend(_tables(value, prefix + (key,)))
    return out


def _at(tree, path):
    for key in path:
        tree = tree[key]
    return tree


def _mutate(tree, mutation):
    """A copy of ``tree`` with one ``(op, path, value)`` applied: replace the item at ``path``,
    delete it (a list gets shorter), or add the key ``value[0]`` (with ``value[1]``) to the table at ``path``."""
    out = copy.deepcopy(tree)
    op, path, value = mutation
    if op == "add":
        _at(out, path)[value[0]] = value[1]
        return out
    parent = _at(out, path[:-1])
    if op == "delete":
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return out


#: Values a corrupted field may take: not-a-numbers, signs, zero, overflowing floats and
#: integers beyond them, subnormals, booleans, strings, lists of wrong lengths and types,
#: nested tables.
SPECIAL = [
    math.nan,
    math.inf,
    -math.inf,
    0,
    0.0,
    -0.0,
    -1,
    -1.0,
    1e300,
    -1e300,
    1e15,
    5e-324,
    1e-310,
    10**400,
    -(10**400),
    2**63,
    True,
    False,
    "",
    "paper",
    "1:10",
    "0:0",
    "nan",
    "front",
]


def _uniform(items):
    """One of ``items``, each as likely (sampled_from favours the first ones, which shrink best)."""
    return st.randoms(use_true_random=False).map(lambda r: r.choice(items))


_SPECIAL = _uniform(SPECIAL)
TOML_VALUES = st.one_of(
    _SPECIAL,
    _SPECIAL,
    _SPECIAL,  # drawn as often as the rest together
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.text(max_size=8),
    st.lists(st.floats(-10, 10), max_size=12),
    st.lists(
        st.one_of(st.floats(), st.integers(), st.text(max_size=3), st.booleans()), max_size=10
    ),
    st.dictionaries(
        st.text(max_size=5), st.one_of(st.integers(), st.floats(), st.text(max_size=3)), max_size=3
    ),
)
#: Dicts built in code can hold what no TOML file can: None, tuples, non-string keys.
DICT_VALUES = st.one_of(
    TOML_VALUES,
    TOML_VALUES,
    TOML_VALUES,
    st.none(),
    st.tuples(st.floats(), st.floats()),
    st.dictionaries(st.integers(), st.integers(), min_size=1, max_size=2),
)


@st.composite
def tree_mutation(draw, tree, values, keys=None):
    """One corruption of ``tree``: a replaced item, a deleted key or item, an unknown key."""
    keys = st.text(max_size=6) if keys is None else keys
    op = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
    if op == "add":
        return op, draw(_uniform(_tables(tree))), (draw(keys), draw(values))
    return op, draw(_uniform(_paths(tree))), draw(values) if op == "replace" else None


def _corrupted(draw, tree, values, keys=None, most=3):
    """``tree`` after one to ``most`` corruptions (each drawn on the tree as it is by then)."""
    keys = st.text(max_size=6) if keys is None else keys
    for _ in range(
        draw(st.sampled_from([1, 1, 1, 2, 3][: 2 + most]))
    ):  # mostly one: later fields get checked too
        if not _paths(tree):
            break
        tree = _mutate(tree, draw(tree_mutation(tree, values, keys)))
    return tree


def _valid_or_config_error(build):
    """``build()``: a Config or one ConfigError (a FuzzyquadError); anything else fails the test."""
    try:
        cfg = build()
    except fq.ConfigError as exc:
        assert isinstance(exc, fq.FuzzyquadError)
        return None
    assert isinstance(cfg, fq.Config)
    # a valid configuration's own dict is a valid configuration again, the same one
    # (a cache key, a sweep case and a result file store that dict)
    again = config_from_dict(cfg.to_dict())
    assert again.to_dict() == cfg.to_dict()
    return cfg


# ----------------------------------------------------------------------------- presets
@settings(max_examples=200, **FUZZ)
@given(data=st.data())
def test_a_corrupted_preset_dict_is_a_config_or_one_config_error(data):
    """The paper preset as a dict with a random field replaced (NaN, inf, a negative, zero,
    an integer beyond the floats, a string, a list of another length, a table, None), a key
    deleted or an unknown key added: the dict loaders give a Config or a ConfigError."""
    tree = _corrupted(
        data.draw, PAPER, DICT_VALUES, keys=st.one_of(st.text(max_size=6), st.integers())
    )
    _valid_or_config_error(lambda: config_from_dict(tree))
    robot_part = {
        k: v for k, v in tree.items() if k not in ("gait", "fuzzy", "control", "simulation")
    }
    try:
        assert isinstance(fq.robot_from_dict(robot_part), fq.Robot)
    except fq.ConfigError:
        pass


@settings(max_examples=100, **FUZZ)
@given(data=st.data())
def test_a_corrupted_preset_file_is_a_config_or_one_config_error(data, tmp_path_factory):
    """The same corruptions written as a TOML file (some on top of ``base = "paper"``) and
    read by load_config: a Config or a ConfigError naming the file."""
    folder = tmp_path_factory.mktemp("preset", numbered=True)
    tree = _corrupted(data.draw, PAPER, TOML_VALUES)
    if data.draw(st.booleans(), label="on top of base = paper"):
        tree = {"base": "paper", **{k: v for k, v in tree.items() if isinstance(v, dict)}}
    path = folder / "corrupt.toml"
    path.write_text(tomli_w.dumps(tree), encoding="utf-8")
    _valid_or_config_error(lambda: fq.load_config(path))


@settings(max_examples=100, **FUZZ)
@given(
    cut=st.integers(0, 4000),
    flips=st.lists(st.tuples(st.integers(0, 4000), st.integers(1, 255)), max_size=6),
)
def test_a_damaged_preset_file_is_a_config_or_one_config_error(tmp_path_factory, cut, flips):
    """The bytes of paper.toml truncated and with random bytes flipped (which can make it
    invalid TOML, invalid UTF-8, or another valid file): a Config or a ConfigError."""
    text = bytearray((PACKAGE / "presets" / "paper.toml").read_bytes())
    text = text[:cut]
    for pos, bits in flips:
        if pos < len(text):
            text[pos] ^= bits
    path = tmp_path_factory.mktemp("damaged", numbered=True) / "damaged.toml"
    path.write_bytes(bytes(text))
    _valid_or_config_error(lambda: fq.load_config(path))


#: Numeric fields of the paper preset (with list items), for changes that mostly stay valid.
_NUMERIC = [
    p
    for p in _paths(PAPER)
    if isinstance(_at(PAPER, p), (int, float)) and not isinstance(_at(PAPER, p), bool)
]


@pytest.mark.boundscheck  # corrupted values through the compiled kernels, bounds-checked in CI
@settings(max_examples=6, **FUZZ)
@given(
    path=_uniform(_NUMERIC),
    factor=st.sampled_from([0.0, 0.5, 0.9, 1.1, 2.0, 5.0]),
    controller=st.sampled_from(["fuzzy", "backstepping"]),
)
def test_a_valid_but_unusual_preset_runs_to_a_status(path, factor, controller):
    """A field scaled (or zeroed) that the validation accepts: a 0.05 s run returns a result
    whose status is ok or a failure, as simulate documents for a diverging run; the only
    exception allowed is a documented one (a gait out of the legs' reach is a ConfigError)."""
    tree = _mutate(PAPER, ("replace", path, _at(PAPER, path) * factor))
    try:
        cfg = config_from_dict(tree)
        result = fq.simulate(cfg, controller, 0.05)
    except fq.FuzzyquadError:
        return
    assert result.status in STATUS_NAMES
    assert result.t.size >= 1
    if result.ok:
        assert np.isfinite(result.q).all() and np.isfinite(result.voltages).all()


def test_every_field_of_the_preset_with_every_special_value():
    """The random corruptions above rarely hit one field with one value (a subnormal
    control.sample_time, an integer beyond the floats in one mass): every field and list
    item of the paper preset replaced by every special value, and deleted, one at a time
    (about 2700 dicts, a few seconds): a Config or one ConfigError each."""
    for path in _paths(PAPER):
        _valid_or_config_error(lambda p=path: config_from_dict(_mutate(PAPER, ("delete", p, None))))
        for value in SPECIAL + [None]:
            _valid_or_config_error(
                lambda p=path, v=value: config_from_dict(_mutate(PAPER, ("replace", p, v)))
            )


# ----------------------------------------------------------------------------- sweep specs
_PATHS = [
    "gait.step_length",
    "gait.swing_time",
    "control.sample_time",
    "fuzzy.e_max",
    "fuzzy.y_small",
    "fuzzy.y_big",
    "motor.V_t",
    "links.mass",
    "simulation.substeps",
    "gait.knee",
    "bogus.path",
    "gait",
    "",
    "gait.step_length.x",
    "simulation.violation_window",
]
_SMALL = st.one_of(st.sampled_from([0.0, 0.5, 1.0, 0.1, 0.3, 2, "front", True]), st.floats(-1, 2))
_AXIS = st.one_of(
    st.lists(_SMALL, min_size=0, max_size=3),
    st.lists(TOML_VALUES, max_size=3),
    st.fixed_dictionaries(
        {"linspace": st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.integers(-1, 3)).map(list)}
    ),
    st.fixed_dictionaries(
        {"logspace": st.tuples(st.floats(-2, 0), st.floats(-2, 0), st.integers(0, 3)).map(list)}
    ),
    st.dictionaries(
        st.sampled_from(["linspace", "logspace", "range"]),
        st.one_of(TOML_VALUES, st.lists(st.one_of(st.floats(), st.integers()), max_size=4)),
        max_size=2,
    ),
    st.sampled_from(
        [
            {"linspace": [0, 1, 10**6]},
            {"logspace": [0, 400, 3]},
            {"linspace": [0, 1e308, 3]},
            {"linspace": [0, 10**400, 2]},
            [10**400],
            [1, 1.0],
            [math.nan, math.nan],
        ]
    ),
    TOML_VALUES,
)
_LIST_OF = lambda choices: st.one_of(st.lists(st.sampled_from(choices), max_size=3), TOML_VALUES)  # noqa: E731
SPEC_VALUES = {
    "config": st.one_of(
        st.sampled_from(
            ["paper", "rated", "paper-literal", "nope", "x/none.toml", "a" * 300 + ".toml"]
        ),
        _LIST_OF(["paper", "rated", "paper-literal", "nope"]),
        TOML_VALUES,
    ),
    "controllers": _LIST_OF(["fuzzy", "backstepping", "qp"]),
    "baseline": _LIST_OF(["fuzzy", "backstepping", "qp"]),
    "baseline_parameters": _LIST_OF(_PATHS),
    "duration": st.one_of(st.sampled_from([0.5, 4.0, 3.2]), st.floats(-1, 10), TOML_VALUES),
    "seeds": st.one_of(
        st.integers(-1, 3), st.sampled_from([10**4, 10**4 + 1, 10**400]), TOML_VALUES
    ),
    "measures": _LIST_OF(list(MEASURES) + ["speed"]),
    "overrides": st.one_of(
        st.dictionaries(st.sampled_from(_PATHS), st.one_of(_SMALL, TOML_VALUES), max_size=2),
        TOML_VALUES,
    ),
    "perturbation": st.one_of(
        st.fixed_dictionaries(
            {"kind": st.sampled_from(list(KINDS) + ["none", "wind"])}, optional={"values": _AXIS}
        ),
        st.dictionaries(st.sampled_from(list(KINDS) + ["wind", "kind"]), _AXIS, max_size=2),
        TOML_VALUES,
    ),
    "parameters": st.one_of(
        st.dictionaries(st.sampled_from(_PATHS), _AXIS, max_size=3), TOML_VALUES
    ),
    "name": st.one_of(
        st.sampled_from(["mass-push", "..", "a/b", "", "x" * 65, ".hidden"]),
        st.text(max_size=8),
        TOML_VALUES,
    ),
    "description": st.one_of(st.text(max_size=8), TOML_VALUES),
}


@st.composite
def sweep_specs(draw):
    """A dict over the spec's keys (a few, each valid-ish or corrupted), sometimes with an unknown key."""
    keys = draw(st.lists(st.sampled_from(sorted(SPEC_VALUES)), unique=True, max_size=6))
    spec = {k: draw(SPEC_VALUES[k]) for k in keys}
    if draw(st.integers(0, 9)) == 0:
        spec[draw(st.one_of(st.text(max_size=6), st.integers()))] = draw(TOML_VALUES)
    return spec


@settings(max_examples=200, **FUZZ)
@given(spec=sweep_specs())
def test_a_random_sweep_spec_is_a_sweep_spec_or_one_config_error(spec):
    """Random values under the spec's keys: spec_from_dict gives a SweepSpec or one
    ConfigError, and a valid spec makes as many cases as it counts."""
    try:
        out = spec_from_dict(spec)
    except fq.ConfigError:
        return
    assert isinstance(out, SweepSpec)
    if out.n_cases <= 200:
        assert len(out.cases()) == out.n_cases


@settings(max_examples=50, **FUZZ)
@given(spec=sweep_specs())
def test_a_random_sweep_spec_file_is_a_sweep_spec_or_one_config_error(tmp_path_factory, spec):
    """The same through a TOML file and load_spec."""
    from fuzzyquad.sweep.spec import load_spec

    path = tmp_path_factory.mktemp("spec", numbered=True) / "spec.toml"
    path.write_text(tomli_w.dumps({str(k): v for k, v in spec.items()}), encoding="utf-8")
    try:
        assert isinstance(load_spec(path), SweepSpec)
    except fq.ConfigError:
        pass


_SPEC = {
    "name": "grid",
    "config": ["paper", "rated"],
    "controllers": ["fuzzy"],
    "baseline": ["backstepping"],
    "baseline_parameters": ["gait.step_length"],
    "duration": 4.0,
    "seeds": 2,
    "measures": ["status", "duration_s"],
    "overrides": {"gait.touchdown_speed": 0.04},
    "perturbation": {"mass": [0.0, 0.1], "push": {"linspace": [0, 20, 2]}},
    "parameters": {"gait.step_length": [0.25, 0.3], "fuzzy.e_max": {"logspace": [-2, -1, 2]}},
    "description": "a small valid grid",
}


def test_every_field_of_a_valid_spec_with_every_special_value():
    """A small valid spec with each of its fields and list items replaced by every special
    value, and deleted, one at a time: a SweepSpec or one ConfigError each."""
    assert (
        spec_from_dict(_SPEC).n_cases == 2 * (4 + 2) * 4 * 2
    )  # configs x (grid + baseline's) x pert. x seeds
    for path in _paths(_SPEC):
        for change in [("delete", path, None)] + [("replace", path, v) for v in SPECIAL + [None]]:
            try:
                assert isinstance(spec_from_dict(_mutate(_SPEC, change)), SweepSpec)
            except fq.ConfigError:
                pass


# ----------------------------------------------------------------------------- result files
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A short run with a mass change and a push (so the file has perturbations to corrupt),
    saved whole and decimated: ``{kind: (npz bytes, json text)}``."""
    run = fq.simulate(
        "paper", "fuzzy", 0.2, (fq.MassChange(0.1, 1.2), fq.TorquePulse(0.05, 0.05, 10.0))
    )
    folder = tmp_path_factory.mktemp("saved")
    out = {}
    for kind, result in (("whole", run), ("decimated", run.every(10))):
        npz, js = result.save(folder / kind)
        out[kind] = (npz.read_bytes(), js.read_text(encoding="utf-8"))
    return out


def _members(npz_bytes) -> dict:
    with np.load(io.BytesIO(npz_bytes), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


_DTYPES = [
    "float64",
    "float32",
    "float16",
    ">f8",
    "int64",
    "uint8",
    "bool",
    "complex128",
    "<U2",
    "longdouble",
]


@st.composite
def arrays(draw, n):
    """An array of a random shape (sizes near the record's) and a random type."""
    sizes = st.sampled_from([0, 1, 2, 3, 4, 8, 9, 11, n - 1, n, n + 1])
    shape = tuple(draw(st.lists(sizes, max_size=3)))
    dtype = np.dtype(draw(st.sampled_from(_DTYPES)))
    values = np.arange(math.prod(shape)).reshape(shape) % 7
    if draw(st.booleans()) and dtype.kind == "f":
        values = np.where(values == 3, np.nan, values * 1e300)
    with np.errstate(
        over="ignore", invalid="ignore"
    ):  # 1e300 as float16 is inf, NaN as an integer anything
        return values.astype(dtype)


#: JSON values a corrupted field may take (json writes NaN and Infinity, and reads them back).
JSON_VALUES = st.one_of(
    st.sampled_from(
        [
            math.nan,
            math.inf,
            -math.inf,
            -1,
            -1.0,
            0,
            0.0,
            1e15,
            1e300,
            -1e300,
            5e-324,
            10**400,
            True,
            False,
            None,
            "",
            "ok",
            "fell",
            "failure",
            "A",
            "1",
            [],
            {},
            [1, 2],
            {"x": 1},
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.text(max_size=5),
    st.lists(st.one_of(st.integers(), st.floats(), st.text(max_size=2)), max_size=4),
    st.dictionaries(
        st.sampled_from(
            [
                "type",
                "time",
                "factor",
                "link",
                "start",
                "duration",
                "torque",
                "level",
                "kind",
                "leg",
                "value",
                "x",
            ]
        ),
        st.one_of(st.integers(-2, 12), st.floats(), st.text(max_size=5), st.none()),
        max_size=5,
    ),
)
#: The header fields that rebuild a result or that its methods read, corrupted more often.
_HOT = [
    ("meta", "sample_time"),
    ("meta", "requested_duration"),
    ("meta", "plant"),
    ("meta", "decimated"),
    ("perturbations",),
    ("events",),
    ("seed",),
    ("status",),
    ("meta",),
    ("meta", "plant", "motor", "V_t"),
    ("meta", "plant", "links", "mass"),
    ("perturbations", 0, "factor"),
    ("perturbations", 1, "start"),
]


@st.composite
def damaged_files(draw, saved):
    """A saved result's pair of files with one kind of damage: the archive truncated, bytes
    flipped, a member replaced by an array of another shape or type or deleted, or JSON
    fields replaced, deleted or added."""
    kind = draw(st.sampled_from(["whole", "decimated"]))
    npz, text = saved[kind]
    damage = draw(
        st.sampled_from(["truncate", "flip", "array", "drop", "json", "json", "json", "hot"])
    )
    if damage == "truncate":
        return npz[: draw(st.integers(0, len(npz) - 1))], text
    if damage == "flip":
        out = bytearray(npz)
        for pos, bits in draw(
            st.lists(
                st.tuples(st.integers(0, len(npz) - 1), st.integers(1, 255)), min_size=1, max_size=4
            )
        ):
            out[pos] ^= bits
        return bytes(out), text
    if damage in ("array", "drop"):
        members = _members(npz)
        name = draw(st.sampled_from(sorted(members) + ["extra"]))
        if damage == "drop":
            members.pop(name, None)
        else:
            members[name] = draw(arrays(members["t"].shape[0]))
        buf = io.BytesIO()
        np.savez_compressed(buf, **members)
        return buf.getvalue(), text
    tree = json.loads(text)
    if damage == "hot":
        path = draw(st.sampled_from([p for p in _HOT if _has(tree, p)]))
        op = draw(st.sampled_from(["replace", "replace", "delete"]))
        tree = _mutate(tree, (op, path, draw(JSON_VALUES) if op == "replace" else None))
    else:
        tree = _corrupted(draw, tree, JSON_VALUES, most=2)
    return npz, json.dumps(tree)


def _has(tree, path) -> bool:
    try:
        _at(tree, path)
        return True
    except (KeyError, IndexError, TypeError):
        return False


def _loaded_or_input_error(folder: Path, npz: bytes, text: str):
    """Write the pair of files and load them: a SimulationResult whose methods work, or one
    InputError; anything else fails the test."""
    (folder / "r.npz").write_bytes(npz)
    (folder / "r.json").write_text(text, encoding="utf-8")
    try:
        result = fq.load_result(folder / "r")
    except fq.InputError:
        return None
    assert isinstance(result, fq.SimulationResult)
    assert result.status in STATUS_NAMES
    summary = result.summary()  # what save() writes: a loaded result can be saved again
    assert summary["samples"] == result.t.size
    result.save(folder / "again")
    return result


@pytest.mark.boundscheck  # corrupted values through the compiled kernels, bounds-checked in CI
@settings(max_examples=150, **FUZZ)
@given(data=st.data())
def test_a_damaged_result_file_is_a_result_or_one_input_error(saved, tmp_path_factory, data):
    """Damaged result files (a truncated or bit-flipped archive, foreign arrays, edited
    header fields: type changes, NaN, negative and huge numbers, missing keys, in
    sample_time, requested_duration, the plant, the perturbations, the events...):
    load_result gives a result (that summarizes and saves) or one InputError, and writes
    nothing into the package (no compiled kernels or bytecode for new types under it)."""
    before = _package_files()
    npz, text = data.draw(damaged_files(saved))
    _loaded_or_input_error(tmp_path_factory.mktemp("damaged", numbered=True), npz, text)
    assert _package_files() == before


def test_every_header_field_with_every_special_value(saved, tmp_path):
    """Each header field that loading or the result's methods read (sample_time,
    requested_duration, decimated, the plant and its motor and mass tables, the
    perturbations and their fields, the events, seed, status...) replaced by each special
    JSON value, and deleted (the decimated file: its meta fields, which it reads otherwise):
    a result or one InputError each."""
    specials = [math.nan, math.inf, -1, 0, 1e15, 5e-324, 10**400, True, None, "1", [], {"x": 1}]
    for kind in ("whole", "decimated"):
        npz, text = saved[kind]
        tree = json.loads(text)
        paths = [p for p in _HOT if _has(tree, p)] + [
            ("events", 0),
            ("events", 0, "value"),
            ("events", 0, "kind"),
            ("controller",),
            ("params",),
            ("format",),
        ]
        for path in paths if kind == "whole" else [p for p in _HOT if p[0] == "meta"]:
            if not _has(tree, path):
                continue
            for change in [("delete", path, None)] + [("replace", path, v) for v in specials]:
                _loaded_or_input_error(tmp_path, npz, json.dumps(_mutate(tree, change)))


# ----------------------------------------------------------------------------- regressions
def _edited(text: str, path: tuple, value) -> str:
    return json.dumps(_mutate(json.loads(text), ("replace", path, value)))


HEADER_CASES = [
    # found by the fuzzing: each raised another exception, or loaded a result whose methods failed
    (
        ("meta", "requested_duration"),
        1e15,
        "meta.requested_duration: expected a positive number of seconds",
    ),
    (
        ("meta", "requested_duration"),
        math.inf,
        "meta.requested_duration",
    ),  # OverflowError in round()
    (("meta", "requested_duration"), "1", "meta.requested_duration"),
    (
        ("meta", "requested_duration"),
        0.05,
        "meta.requested_duration: .* but the file records 201",
    ),  # too few
    (("meta", "sample_time"), -1e-3, "meta.sample_time: expected a positive number"),
    (("meta", "sample_time"), 0, "meta.sample_time"),  # ZeroDivisionError
    (
        ("meta", "sample_time"),
        5e-324,
        "meta.requested_duration: .* samples, at most",
    ),  # OverflowError
    (("meta", "sample_time"), None, "meta.sample_time"),  # TypeError
    (
        ("meta", "decimated"),
        "2",
        "meta.decimated: expected a positive integer",
    ),  # TypeError in the comparison
    (("meta", "decimated"), 10**400, "meta.decimated"),  # OverflowError in summary()
    (("meta", "sample_time"), 10**400, "meta.sample_time"),  # OverflowError in math.isfinite
    (
        ("events",),
        [{"time": 0.0, "kind": "actuator_limited", "leg": None, "value": 10**400}],
        r"events\[0\].value: expected a number",
    ),  # OverflowError in summary()
    (("meta", "plant"), [[1]], "meta.plant: .*expected a table"),
    (("meta",), [1, 2], "meta: expected a table"),  # TypeError in dict()
    (("meta",), "ab", "meta: expected a table"),  # ValueError in dict()
    (("meta", "extra_summary"), 3, "meta.extra_summary"),  # summary() failed
    (("perturbations",), [5], r"perturbations\[0\]: expected a table"),  # AttributeError
    (("perturbations",), 5, "perturbations: expected a list"),
    (("perturbations", 0, "factor"), 1e308, "cannot rebuild the plant"),  # an infinite mass
    (("perturbations", 0, "link"), 0, r"perturbations\[0\]: MassChange.link"),
    (
        ("perturbations", 1),
        {"type": "TorquePulse"},
        r"perturbations\[1\]: a TorquePulse has the fields",
    ),
    (("events",), 7, "events: expected a list"),  # TypeError in tuple()
    (("events",), [{"time": 0.0}], r"events\[0\]: expected a table of time, kind, leg and value"),
    (
        ("events",),
        [{"time": 0.0, "kind": "touchdown", "leg": "A", "value": "x"}],
        r"events\[0\].value",
    ),
    (("status",), 3, "status: expected a string"),
    (("seed",), -1, "seed: expected a non-negative integer"),
]


@pytest.mark.parametrize(
    "path, value, message",
    HEADER_CASES,
    ids=[f"{'.'.join(map(str, p))}={v!r}"[:60] for p, v, _ in HEADER_CASES],
)
def test_header_fields_are_checked_before_use(saved, tmp_path, path, value, message):
    """Each header field is checked for its type and range before load_result uses it:
    one InputError naming the JSON file and the field."""
    npz, text = saved["whole"]
    (tmp_path / "r.npz").write_bytes(npz)
    (tmp_path / "r.json").write_text(_edited(text, path, value), encoding="utf-8")
    with pytest.raises(
        fq.InputError, match=f"r.json: {message}" if not message.startswith("cannot") else message
    ):
        fq.load_result(tmp_path / "r")


def test_an_empty_record_is_refused(saved, tmp_path):
    """A run records at least its start; zero rows loaded before, and summary() then failed
    on the maxima of empty arrays."""
    npz, text = saved["whole"]
    members = {k: v[:0] for k, v in _members(npz).items()}
    np.savez_compressed(tmp_path / "r.npz", **members)
    (tmp_path / "r.json").write_text(text, encoding="utf-8")
    with pytest.raises(fq.InputError, match=r"t: expected shape \(n,\) with n >= 1"):
        fq.load_result(tmp_path / "r")


def test_a_damaged_archive_leaves_no_file_open(saved, tmp_path):
    """np.load opening the file itself left it open when the zip directory was damaged (a
    ResourceWarning when it was collected); a single .npy array in its place passed
    np.load and then failed as a context manager (TypeError)."""
    import gc
    import warnings

    npz, text = saved["whole"]
    (tmp_path / "r.json").write_text(text, encoding="utf-8")
    for damaged in (npz[: len(npz) - 30], npz[:100] + bytes(50) + npz[150:]):
        (tmp_path / "r.npz").write_bytes(damaged)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ResourceWarning)
            try:
                fq.load_result(tmp_path / "r")
            except fq.InputError:
                pass
            else:
                raise AssertionError("a damaged archive loaded")
            gc.collect()
        assert not [w for w in caught if issubclass(w.category, ResourceWarning)]
    np.save(tmp_path / "r.npz", np.zeros(3))
    (tmp_path / "r.npz.npy").rename(tmp_path / "r.npz")
    with pytest.raises(fq.InputError, match="holds one array, not the archive of a result"):
        fq.load_result(tmp_path / "r")


def test_a_damaged_deflate_stream_is_an_input_error(saved, tmp_path):
    """Bytes flipped inside a member's compressed data raised zlib.error."""
    npz, text = saved["whole"]
    info = zipfile.ZipFile(io.BytesIO(npz)).infolist()[1]
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    damaged = bytearray(npz)
    for k in range(16):
        damaged[start + 20 + k] ^= 0xFF
    (tmp_path / "r.npz").write_bytes(bytes(damaged))
    (tmp_path / "r.json").write_text(text, encoding="utf-8")
    with pytest.raises(fq.InputError, match="not a readable fuzzyquad result"):
        fq.load_result(tmp_path / "r")


PRESET_CASES = [
    # each raised another exception before (the class it raised in the comment)
    ([("gravity",), 10**400], "gravity: must be finite"),  # OverflowError in float()
    ([("links", "mass", 8), 10**400], r"links.mass\[8\]: must be finite"),  # OverflowError
    (
        [("control", "sample_time"), 1e-310],
        "violation_window: spans inf control samples",
    ),  # OverflowError
    (
        [("links", "length"), [1e300] * 9],
        r"links.inertia\[0\]: the uniform rod's m l\^2 / 12 is not finite",
    ),
]


@pytest.mark.parametrize("change, message", PRESET_CASES, ids=[m[:40] for _, m in PRESET_CASES])
def test_preset_regressions(change, message):
    """Values the dict loader let through to a crash (or, for the overflowing inertia, to a
    Config whose own dict was rejected): one ConfigError naming the field."""
    path, value = change
    with pytest.raises(fq.ConfigError, match=message):
        config_from_dict(_mutate(PAPER, ("replace", path, value)))


def test_unknown_keys_of_mixed_types_are_one_config_error():
    """Unknown keys 1 and "x" in a table: sorting them for the message raised TypeError."""
    data = _mutate(_mutate(PAPER, ("add", ("motor",), (1, 2))), ("add", ("motor",), ("x", 3)))
    with pytest.raises(fq.ConfigError, match=r"motor\.1: unknown key"):
        config_from_dict(data)
    with pytest.raises(fq.ConfigError, match="1: unknown key"):
        config_from_dict({**PAPER, 1: 2, "x": 3})


def test_dict_loaders_refuse_a_non_table():
    """A list where the preset's table belongs raised AttributeError or TypeError."""
    with pytest.raises(fq.ConfigError, match="expected a table of parameters, got list"):
        config_from_dict([["name", "x"]])
    with pytest.raises(fq.ConfigError, match="expected a table of parameters, got list"):
        fq.robot_from_dict([[1]])


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "gravity = 1" + "0" * 5000,
            "not valid TOML",
        ),  # ValueError: more digits than Python converts
        (b'name = "\xff"', "bad.toml: not UTF-8 text"),  # UnicodeDecodeError
    ],
    ids=["5000-digit integer", "not UTF-8"],
)
def test_unreadable_preset_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(fq.ConfigError, match=message):
        fq.load_config(path)


def test_a_preset_path_too_long_for_the_system_is_a_config_error(tmp_path):
    """Path.is_file raises OSError (ENAMETOOLONG) on Python 3.11 for a component over 255 bytes."""
    with pytest.raises(fq.ConfigError, match="cannot read the parameter file: File name too long"):
        fq.load_config(tmp_path / ("a" * 300 + ".toml"))


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            {"duration": 10**400},
            "duration: expected a finite number, got an integer of",
        ),  # OverflowError
        (
            {"parameters": {"gait.step_length": [10**400]}},
            "beyond the floating-point numbers",
        ),  # OverflowError
        (
            {"perturbation": {"kind": "mass", "values": {"linspace": [0, 10**400, 2]}}},
            "expected a finite number",
        ),
        (
            {"overrides": {"control.sample_time": 1e-310}},
            "spans inf control samples",
        ),  # OverflowError
        ({1: 2, "x": 3}, "1: unknown key"),  # TypeError in sorted()
        # these made inf (or NaN) values with an overflow warning, refused later as another field's error
        (
            {"parameters": {"fuzzy.e_max": {"logspace": [-1, 1e15, 2]}}},
            "logspace: 10\\^1e\\+15 is beyond",
        ),
        (
            {"parameters": {"gait.start_com_x": {"linspace": [-1e308, 1e308, 3]}}},
            "linspace: the span",
        ),
    ],
    ids=[
        "huge duration",
        "huge value",
        "huge linspace",
        "subnormal sample time",
        "mixed keys",
        "huge power",
        "huge span",
    ],
)
def test_sweep_spec_regressions(spec, message):
    with pytest.raises(fq.ConfigError, match=message):
        spec_from_dict(spec)


def test_an_unreadable_sweep_spec_is_a_config_error(tmp_path):
    from fuzzyquad.sweep.spec import load_spec

    (tmp_path / "s.toml").write_bytes(b'name = "\xff"')
    with pytest.raises(fq.ConfigError, match=r"s\.toml: not UTF-8 text"):
        load_spec(tmp_path / "s.toml")
    (tmp_path / "t.toml").write_text("seeds = 1" + "0" * 5000)
    with pytest.raises(fq.ConfigError, match="not valid TOML"):
        load_spec(tmp_path / "t.toml")
