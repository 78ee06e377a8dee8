"""A finished sweep as numbers: its axes, survival over seeds with confidence intervals,
a measure over a grid.

The table's columns (:mod:`.run`): ``config``, ``controller``, ``baseline``,
``perturbation:KIND``, ``param:PATH``, ``seed``, ``status`` and the measures. An *axis* is
one of ``config``, ``perturbation:KIND`` or ``param:PATH`` with more than one value in
the spec; the seeds are repetitions, not an axis.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..stability.margins import wilson_interval  # one definition, the margins' (a lower layer)
from .run import read_record, read_rows

__all__ = ["SweepTable", "load_sweep", "wilson_interval", "Cell"]


@dataclass(frozen=True)
class Cell:
    """One grid point of one controller: the rows there (over seeds; rows of cases that
    raised or were lost left out), how many are ok, and the measure's median over the rows
    that have it."""

    key: tuple
    rows: int
    ok: int
    value: float | None  # the median of the measure (None: no row has it)
    low: float  # Wilson interval of the survival fraction
    high: float

    @property
    def survival(self) -> float:
        return self.ok / self.rows


class SweepTable:
    """The rows of a sweep folder with its spec's axes (see the module docstring)."""

    def __init__(self, rows: list[dict], record: dict, folder: Path | None = None):
        self.rows = rows
        self.record = record
        self.folder = folder

    @property
    def axes(self) -> list[str]:
        """Swept columns in the spec's order: perturbations, parameters, then config."""
        out = [f"perturbation:{k}" for k, v in self.record["perturbation"].items() if len(v) > 1]
        out += [f"param:{k}" for k, v in self.record["parameters"].items() if len(v) > 1]
        if len(self.record["configs"]) > 1:
            out.append("config")
        return out

    @property
    def controllers(self) -> list[str]:
        return list(self.record["controllers"])

    @property
    def baseline(self) -> list[str]:
        return list(self.record["baseline"])

    def values(self, axis: str) -> list:
        """The spec's values of an axis, in the spec's order."""
        if axis == "config":
            return list(self.record["configs"])
        kind, _, name = axis.partition(":")
        table = {
            "perturbation": self.record["perturbation"],
            "param": self.record["parameters"],
        }.get(kind)
        if table is None or name not in table:
            raise InputError(
                f"axis: {axis!r} is not a column of this sweep (axes: {', '.join(self.axes) or 'none'})"
            )
        return list(table[name])

    def baseline_where(self, facet: dict) -> dict:
        """The part of ``facet`` (column -> value) that the baseline rows have: no parameter
        of the grid but those in ``baseline_parameters``."""
        keep = {f"param:{p}" for p in self.record.get("baseline_parameters", [])}
        return {a: v for a, v in facet.items() if not a.startswith("param:") or a in keep}

    def measures(self) -> list[str]:
        return [m for m in self.record["measures"] if m != "status"]

    def cells(
        self,
        controller: str,
        by: list[str],
        measure: str | None = None,
        *,
        baseline: bool = False,
        where: dict | None = None,
    ) -> dict[tuple, Cell]:
        """Rows of ``controller`` grouped by the columns ``by`` (restricted to ``where``,
        column -> value): survival with its Wilson interval, and the median of ``measure``."""
        if measure is not None and measure not in self.record["measures"]:
            raise InputError(
                f"measure: {measure!r} was not measured in this sweep "
                f"(measured: {', '.join(self.measures()) or 'status only'})"
            )
        groups: dict[tuple, list[dict]] = {}
        for r in self.rows:
            if r["controller"] != controller or bool(r.get("baseline")) != baseline:
                continue
            if where and any(r.get(c) != v for c, v in where.items()):
                continue
            groups.setdefault(tuple(r.get(c) for c in by), []).append(r)
        out = {}
        for key, rows in groups.items():
            # a case that raised or whose worker died says nothing about survival
            rows = [r for r in rows if r["status"] not in ("error", "lost")]
            if not rows:
                continue
            ok = sum(r["status"] == "ok" for r in rows)
            vals = (
                [v for r in rows if (v := r.get(measure)) is not None and math.isfinite(v)]
                if measure
                else []
            )
            median = statistics.median(vals) if vals else None
            low, high = wilson_interval(ok, len(rows))
            out[key] = Cell(key, len(rows), ok, median, low, high)
        return out


def load_sweep(folder) -> SweepTable:
    """A sweep folder's rows and spec record (``spec.json``)."""
    folder = Path(folder)
    record = read_record(folder)
    rows = read_rows(folder, record["case_ids"])
    if not rows:
        raise InputError(f"{folder}: no finished case yet")
    return SweepTable(rows, record, folder)
