"""Figures of a sweep folder: heat maps over two axes, survival curves over one.

Heat maps show, per controller side by side (one row per value of any further axis), the
survival fraction over seeds or the median of a measure; a baseline controller (run
without the parameter grid) is drawn as its own panel when the axes are perturbations or
configs, and otherwise, for a measure, by its value in each panel's title (and a line on
the colour bar when there is one facet). Survival
curves show the fraction of ok runs against one axis with its 95% Wilson interval over
the seeds (:func:`fuzzyquad.sweep.summary.wilson_interval`).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from .._files import write_atomic
from ..errors import InputError
from ..sweep.summary import SweepTable, load_sweep
from .figures import _plt

__all__ = ["plot_heatmap", "plot_survival_curves", "plot_sweep"]

LABELS = {"fuzzy": "fuzzy-backstepping", "backstepping": "fixed-gain backstepping"}


def _name(axis: str) -> str:
    return axis.partition(":")[2] or axis


def _fmt(v) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _facets(table: SweepTable, used: list[str]) -> list[dict]:
    """Every combination of the axes not in ``used`` (one row of panels each)."""
    rest = [a for a in table.axes if a not in used]
    return [dict(zip(rest, combo)) for combo in itertools.product(*[table.values(a) for a in rest])]


def _check_axes(table, *axes):
    for a in axes:
        if a not in table.axes:
            raise InputError(
                f"axis: {a!r} is not a swept axis of this sweep (axes: {', '.join(table.axes) or 'none'})"
            )
    if len(set(axes)) != len(axes):
        raise InputError(f"axes: x and y must differ, got {axes[0]!r} twice")


def plot_heatmap(table: SweepTable, x: str, y: str, measure: str | None = None, fig=None):
    """Survival (``measure=None``) or the median of ``measure`` over the axes ``x`` and ``y``."""
    plt = _plt()
    _check_axes(table, x, y)
    xs, ys = table.values(x), table.values(y)
    facets = _facets(table, [x, y])
    on_grid = not (x.startswith("param:") or y.startswith("param:"))
    panels = [(c, False) for c in table.controllers] + [
        (c, True) for c in table.baseline if on_grid
    ]
    fig = fig or plt.figure(
        figsize=(4.2 * len(panels) + 1.2, 3.4 * len(facets)), layout="constrained"
    )
    axes = fig.subplots(len(facets), len(panels), squeeze=False)
    grids = []
    for facet in facets:
        row = []
        for controller, baseline in panels:
            cells = table.cells(
                controller,
                [y, x],
                measure,
                baseline=baseline,
                where=table.baseline_where(facet) if baseline else facet,
            )
            grid = np.full((len(ys), len(xs)), np.nan)
            for (vy, vx), cell in cells.items():
                if vy in ys and vx in xs:
                    grid[ys.index(vy), xs.index(vx)] = (
                        cell.survival
                        if measure is None
                        else (np.nan if cell.value is None else cell.value)
                    )
            row.append(grid)
        grids.append(row)
    parts = [g[np.isfinite(g)] for row in grids for g in row]
    finite = np.concatenate(parts) if parts else np.array([])
    vmin, vmax = (
        (0.0, 1.0)
        if measure is None
        else ((float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0))
    )
    image = None
    for i, facet in enumerate(facets):
        for j, (controller, baseline) in enumerate(panels):
            ax, grid = axes[i, j], grids[i][j]
            image = ax.imshow(
                grid,
                origin="lower",
                aspect="auto",
                vmin=vmin,
                vmax=vmax,
                cmap="RdYlGn" if measure is None else "viridis",
            )
            ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs], rotation=45, fontsize=7)
            ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys], fontsize=7)
            ax.set_xlabel(_name(x))
            if j == 0:
                ax.set_ylabel(_name(y))
            if len(xs) * len(ys) <= 225:
                for (iy, ix), v in np.ndenumerate(grid):
                    if np.isfinite(v):
                        ax.text(
                            ix,
                            iy,
                            f"{v:.3g}",
                            ha="center",
                            va="center",
                            fontsize=6,
                            color="white" if (v - vmin) < 0.4 * (vmax - vmin) else "black",
                        )
            title = LABELS.get(controller, controller) + (" (baseline)" if baseline else "")
            if facet:
                title += "\n" + ", ".join(f"{_name(a)} = {_fmt(v)}" for a, v in facet.items())
            if not on_grid and table.baseline and measure is not None:
                for b in table.baseline:
                    found = next(
                        iter(
                            table.cells(
                                b, [], measure, baseline=True, where=table.baseline_where(facet)
                            ).values()
                        ),
                        None,
                    )
                    if found is not None and found.value is not None:
                        title += f"\n{LABELS.get(b, b)}: {found.value:.4g}"
            ax.set_title(title, fontsize=8)
    cbar = fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8)
    cbar.set_label("survival fraction" if measure is None else measure)
    if (
        not on_grid
        and measure is not None
        and len(facets) == 1
        and not table.record.get("baseline_parameters")
    ):
        for b in table.baseline:
            values = list(table.cells(b, [], measure, baseline=True).values())
            if len(values) == 1 and values[0].value is not None and vmin <= values[0].value <= vmax:
                cbar.ax.axhline(values[0].value, color="k", lw=1.5)  # one baseline value: a line
    return fig


def plot_survival_curves(table: SweepTable, x: str, fig=None):
    """The fraction of ok runs against ``x``, per controller (and any further axis), with
    its 95% Wilson interval over the seeds."""
    plt = _plt()
    _check_axes(table, x)
    xs = table.values(x)
    numeric = all(isinstance(v, (int, float)) for v in xs)
    fig = fig or plt.figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    for facet in _facets(table, [x]):
        for controller, baseline in [(c, False) for c in table.controllers] + [
            (c, True) for c in table.baseline
        ]:
            where = table.baseline_where(facet) if baseline else facet
            cells = table.cells(controller, [x], None, baseline=baseline, where=where)
            pts = [(i, xs.index(k[0]), c) for i, (k, c) in enumerate(cells.items()) if k[0] in xs]
            pts.sort(key=lambda p: p[1])
            if not pts:
                continue
            pos = np.array([xs[p[1]] if numeric else p[1] for p in pts], dtype=float)
            frac = np.array([p[2].survival for p in pts])
            low = np.array([p[2].low for p in pts])
            high = np.array([p[2].high for p in pts])
            label = LABELS.get(controller, controller) + (" (baseline)" if baseline else "")
            if facet:
                label += ", " + ", ".join(f"{_name(a)} = {_fmt(v)}" for a, v in facet.items())
            n = sorted({p[2].rows for p in pts})
            label += f" (n = {n[0]})" if len(n) == 1 else f" (n = {n[0]}..{n[-1]})"
            (line,) = ax.plot(pos, frac, "o-", ms=3, label=label)
            ax.fill_between(pos, low, high, color=line.get_color(), alpha=0.2, lw=0)
    if not numeric:
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
    ax.set_xlabel(_name(x))
    ax.set_ylabel("survival fraction (95% Wilson interval)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def plot_sweep(
    folder,
    out=None,
    *,
    x: str | None = None,
    y: str | None = None,
    measure: str | None = None,
    curves: bool = False,
) -> list[Path]:
    """Draw a sweep folder's figures into ``out`` (default ``FOLDER/plots``); returns the files.

    With two or more axes: heat maps over ``x`` and ``y`` (default: the first two axes) of
    survival and of each measure (or only ``measure``; ``"survival"`` for survival only). With one axis, or ``curves``:
    survival curves over ``x`` (default: the first axis), one line per controller and per
    value of the other axes. Axis names are table columns
    (``perturbation:mass``, ``param:fuzzy.e_max``, ``config``); a bare name (``mass``,
    ``fuzzy.e_max``) is accepted.
    """
    table = load_sweep(folder)
    kind, x, y, measures = _plan(table, folder, x, y, measure, curves)  # before any folder is made
    plt = _plt()
    out = Path(out) if out is not None else Path(folder) / "plots"
    out.mkdir(parents=True, exist_ok=True)
    files = []

    def save(fig, name):
        path = out / name
        write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110, bbox_inches="tight"))
        plt.close(fig)
        files.append(path)

    if kind == "curves":
        save(plot_survival_curves(table, x), f"survival-{_name(x)}.png")
        return files
    for m in measures:
        save(plot_heatmap(table, x, y, m), f"{m or 'survival'}-{_name(x)}-{_name(y)}.png")
    return files


def _plan(table: SweepTable, folder, x, y, measure, curves):
    """What :func:`plot_sweep` draws: ``(kind, x, y, measures)``, kind ``"curves"`` or
    ``"heatmaps"``; an :class:`~fuzzyquad.errors.InputError` naming the argument (``x``,
    ``y``, ``measure``) that does not fit the sweep."""

    def column(which, name):
        if name is None or name in table.axes:
            return name
        for a in table.axes:
            if _name(a) == name:
                return a
        raise InputError(
            f"{which}: {name!r} is not a swept axis of this sweep (axes: {', '.join(table.axes) or 'none'})"
        )

    x, y = column("x", x), column("y", y)
    axes = table.axes
    if not axes:
        raise InputError(
            f"{folder}: nothing is swept (one value of every perturbation, parameter and config)"
        )
    if measure is not None and measure != "survival" and measure not in table.measures():
        raise InputError(
            f"measure: {measure!r} was not measured in this sweep "
            f"(measured: {', '.join(table.measures()) or 'status only'})"
        )
    if len(axes) == 1 or curves:
        if measure not in (None, "survival"):
            raise InputError(
                f"measure: survival curves show survival only; {measure!r} needs two axes (heat maps)"
            )
        return "curves", x or axes[0], None, [None]
    if x is not None and x == y:
        raise InputError(f"y: the same axis as x ({x!r}); a heat map needs two")
    x = x or next(a for a in axes if a != y)
    y = y or next(a for a in axes if a != x)
    measures = (
        [None] if measure == "survival" else [measure] if measure else [None] + table.measures()
    )
    return "heatmaps", x, y, measures


def check_plot_arguments(folder, *, x=None, y=None, measure=None, curves=False) -> None:
    """The checks of :func:`plot_sweep` on its arguments, without drawing or writing."""
    _plan(load_sweep(folder), folder, x, y, measure, curves)
