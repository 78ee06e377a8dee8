"""Reading and checking parameter files: the layer below :mod:`.params` and :mod:`.config`.

TOML reading, ``base = ...`` chains, dotted overrides, merging, and the value checks
shared by every parameter table. Every failure is one :class:`~fuzzyquad.errors.ConfigError`
naming the field (the callers prefix the file).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ._files import read_user_text
from .errors import ConfigError

__all__ = [
    "number",
    "vector",
    "check",
    "set_field",
    "preset_names",
    "read_toml",
    "undot",
    "merge",
    "build",
    "resolve",
]


def number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the floats (TOML's integers have no bound)
        raise ConfigError(
            f"{where}: must be finite, got an integer of {value.bit_length()} bits"
        ) from None
    if not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    return value


def vector(value: Any, n: int, where: str, *, broadcast: bool = False) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, Mapping)):
        raise ConfigError(
            f"{where}: expected {'one number or ' if broadcast else ''}a list of {n} numbers, "
            f"got {type(value).__name__} {value!r}"
        )
    if broadcast and not isinstance(value, (list, tuple)) and not hasattr(value, "__len__"):
        return (number(value, where),) * n
    try:
        items = list(value)
    except TypeError:
        raise ConfigError(
            f"{where}: expected a list of {n} numbers"
            + (" or one number" if broadcast else "")
            + f", got {type(value).__name__} {value!r}"
        ) from None
    if len(items) != n:
        raise ConfigError(f"{where}: expected {n} values, got {len(items)}")
    return tuple(number(v, f"{where}[{i}]") for i, v in enumerate(items))


def check(
    values: tuple[float, ...] | float,
    where: str,
    *,
    low: float,
    strict: bool,
    high: float | None = None,
) -> None:
    seq = values if isinstance(values, tuple) else (values,)
    for i, v in enumerate(seq):
        name = f"{where}[{i}]" if isinstance(values, tuple) else where
        bad_low = v <= low if strict else v < low
        if bad_low:
            raise ConfigError(f"{name}: must be {'>' if strict else '>='} {low:g}, got {v:g}")
        if high is not None and v > high:
            raise ConfigError(f"{name}: must be <= {high:g}, got {v:g}")


def set_field(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    folder = resources.files("fuzzyquad") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def read_toml(source: str | Path) -> tuple[dict[str, Any], str]:
    """Read a preset by name or a file by path; return (data, label for messages)."""
    text: str
    if (
        isinstance(source, Path)
        or any(ch in str(source) for ch in "/\\")
        or str(source).endswith(".toml")
    ):
        path = Path(source)
        label = str(path)
        text = read_user_text(path, "parameter file", ConfigError)
    else:
        name = str(source)
        if name not in preset_names():
            raise ConfigError(
                f"unknown preset {name!r}; shipped presets: {', '.join(preset_names())}"
            )
        label = f"{name}.toml"
        text = (resources.files("fuzzyquad") / "presets" / label).read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer of more digits than Python converts
        raise ConfigError(f"{label}: not valid TOML: {exc}") from None
    return data, label


def undot(mapping: Mapping[str, Any], label: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        parts = str(key).split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{label}: {key}: {p} is not a table")
        if isinstance(value, Mapping):
            node[parts[-1]] = undot(value, label)
        else:
            node[parts[-1]] = value
    return out


def merge(
    base: dict[str, Any], over: Mapping[str, Any], label: str, prefix: str = ""
) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        where = f"{prefix}{key}"
        if isinstance(value, Mapping):
            if key in out and not isinstance(out[key], dict):
                raise ConfigError(f"{label}: {where}: expected a value, got a table")
            out[key] = merge(out.get(key, {}), value, label, where + ".")
        else:
            if isinstance(out.get(key), dict):
                raise ConfigError(f"{label}: {where}: expected a table [{where}], got {value!r}")
            out[key] = value
    return out


def build(cls: type, table: Any, section: str) -> Any:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{section}: expected a table [{section}], got {table!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - names, key=str)  # a dict built in code may have keys of any type
    if unknown:
        raise ConfigError(
            f"{section}.{unknown[0]}: unknown key (known: {', '.join(sorted(names))})"
        )
    required = [
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    missing = [n for n in required if n not in table]
    if missing:
        raise ConfigError(f"{section}.{missing[0]}: missing required key")
    return cls(**table)


#: Longest chain of ``base = ...`` files (a file, its base, its base's base, ...).
MAX_BASE_DEPTH = 32


def _is_path(source: str | Path) -> bool:
    """Whether ``source`` names a file (else a shipped preset), as :func:`read_toml` reads it."""
    return (
        isinstance(source, Path)
        or any(ch in str(source) for ch in "/\\")
        or str(source).endswith(".toml")
    )


def _identity(source: str | Path) -> str:
    """What a chain of base files compares: the file's absolute path, or the preset's name."""
    if not _is_path(source):
        return f"preset {source}"
    try:
        return str(Path(source).resolve())
    except OSError:  # e.g. a name too long: read_toml names the failure
        return str(Path(source).absolute())


def resolve(
    source: str | Path, seen: tuple[tuple[str, str], ...] = ()
) -> tuple[dict[str, Any], str]:
    """A parameter file with its chain of ``base`` files merged under it; returns (data, label).

    A relative ``base`` path is looked for beside the file that names it (a shipped preset's
    by its name); a missing one, a chain that comes back to a file it has read (``seen``:
    the identities and labels so far) and a chain of more than :data:`MAX_BASE_DEPTH` files
    are one :class:`~fuzzyquad.errors.ConfigError` naming the file that names the base.
    """
    data, label = read_toml(source)
    if "base" not in data:
        return data, label
    base = data.pop("base")
    if not isinstance(base, str):
        raise ConfigError(f"{label}: base: expected a preset name or a path, got {base!r}")
    here = seen + ((_identity(source), label),)
    if _is_path(base):
        candidate = Path(base)
        if not candidate.is_absolute() and _is_path(source):
            candidate = Path(source).parent / base
        try:
            found = candidate.is_file()
        except OSError:  # e.g. a name too long: read_toml names the failure
            found = True
        if not found:
            raise ConfigError(
                f"{label}: base: no such parameter file {base!r} (looked for {candidate})"
            )
        base = str(candidate)
    if _identity(base) in {identity for identity, _ in here}:
        chain = " -> ".join(
            [lab for _, lab in here] + [Path(base).name if _is_path(base) else f"{base}.toml"]
        )
        raise ConfigError(f"{label}: base: circular chain of base files: {chain}")
    if len(here) >= MAX_BASE_DEPTH:
        raise ConfigError(f"{label}: base: a chain of more than {MAX_BASE_DEPTH} base files")
    base_data, _ = resolve(base, here)
    return merge(base_data, data, label), label
