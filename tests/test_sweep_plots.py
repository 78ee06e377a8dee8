"""Sweep figures (fuzzyquad.report.sweep_plots): the drawn numbers are the table's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import require_module

import fuzzyquad as fq
from fuzzyquad.report.sweep_plots import plot_heatmap, plot_survival_curves
from fuzzyquad.sweep import run_sweep, spec_from_dict
from fuzzyquad.sweep.summary import SweepTable, wilson_interval

require_module("pyarrow")

MASS, PUSH, SEEDS = [0.0, 1.0], [0.0, 10.0, 20.0], 4


def _ok(controller, mass, push, seed):
    # a made-up survival rule: the seeds below a threshold survive
    limit = {"fuzzy": 4 - 2 * mass - push / 10, "backstepping": 3 - mass - push / 20}[controller]
    return seed < limit


def _table(seeds=SEEDS, push=PUSH):
    rows = [
        {
            "case_id": f"{c}{m}{p}{s}",
            "config": "paper",
            "controller": c,
            "baseline": False,
            "perturbation:mass": m,
            "perturbation:push": p,
            "seed": s,
            "status": "ok" if _ok(c, m, p, s) else "tracking_lost",
            "max_tracking_error_rad": m + p + s,
        }
        for c in ("fuzzy", "backstepping")
        for m in MASS
        for p in push
        for s in range(seeds)
    ]
    record = {
        "configs": ["paper"],
        "controllers": ["fuzzy", "backstepping"],
        "baseline": [],
        "seeds": seeds,
        "measures": ["status", "max_tracking_error_rad"],
        "perturbation": {"mass": MASS, "push": push},
        "parameters": {},
    }
    return SweepTable(rows, record)


def test_heatmap_shows_survival_fractions_and_medians():
    table = _table()
    fig = plot_heatmap(table, "perturbation:mass", "perturbation:push")
    for ax, controller in zip(fig.axes, ("fuzzy", "backstepping")):
        shown = np.asarray(ax.images[0].get_array())
        expected = [
            [np.mean([_ok(controller, m, p, s) for s in range(SEEDS)]) for m in MASS] for p in PUSH
        ]
        assert np.array_equal(shown, expected)
    fig = plot_heatmap(table, "perturbation:mass", "perturbation:push", "max_tracking_error_rad")
    shown = np.asarray(fig.axes[0].images[0].get_array())
    # median over the seeds 0..3 of m + p + s is m + p + 1.5
    assert np.array_equal(shown, [[m + p + 1.5 for m in MASS] for p in PUSH])


def test_survival_curves_carry_wilson_intervals():
    table = _table(seeds=20, push=[0.0])
    table.record["perturbation"]["push"] = [0.0]  # one axis: mass
    fig = plot_survival_curves(table, "perturbation:mass")
    ax = fig.axes[0]
    for line, controller in zip(ax.lines, ("fuzzy", "backstepping")):
        ok = [sum(_ok(controller, m, 0.0, s) for s in range(20)) for m in MASS]
        assert np.array_equal(line.get_ydata(), np.array(ok) / 20)
        assert "(n = 20)" in line.get_label()
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    lows = [wilson_interval(sum(_ok("fuzzy", m, 0.0, s) for s in range(20)), 20)[0] for m in MASS]
    assert all(np.isclose(band, lo).any() for lo in lows)


def test_bad_axes_and_measures_are_named():
    table = _table()
    with pytest.raises(fq.InputError, match="noise"):
        plot_heatmap(table, "perturbation:noise", "perturbation:push")
    with pytest.raises(fq.InputError, match="must differ"):
        plot_heatmap(table, "perturbation:push", "perturbation:push")
    with pytest.raises(fq.InputError, match="not measured"):
        plot_heatmap(table, "perturbation:mass", "perturbation:push", "peak_voltage_V")


def test_sweep_plot_command_on_a_sweep_folder(tmp_path, capsys):
    from fuzzyquad.cli import main

    spec = spec_from_dict(
        {
            "name": "p",
            "controllers": ["fuzzy", "backstepping"],
            "duration": 3.2,
            "perturbation": {"mass": [0.0, 0.5], "push": [0.0, 10.0]},
        }
    )
    run_sweep(spec, tmp_path / "s", workers=1, progress=False)
    assert main(["sweep-plot", str(tmp_path / "s"), "--json"]) == 0
    written = json.loads(capsys.readouterr().out)["written"]
    assert [p.rsplit("/", 1)[1] for p in written] == [
        "survival-mass-push.png",
        "max_tracking_error_rad-mass-push.png",
    ]
    assert main(["sweep-plot", str(tmp_path / "s"), "--x", "push", "--curves", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["written"][0].endswith("survival-push.png")
    assert main(["sweep-plot", str(tmp_path / "nothing")]) == 2
    capsys.readouterr()
    # a bad --x, --y or --measure: one line naming it, before the output folder is made
    for options, message in (
        (["--x", "speed"], "--x: 'speed' is not a swept axis of this sweep (axes: perturbation:"),
        (["--y", "speed"], "--y: 'speed' is not a swept axis"),
        (["--x", "mass", "--y", "perturbation:mass"], "--y: the same axis as x"),
        (["--measure", "speed"], "--measure: 'speed' was not measured in this sweep"),
        (["--curves", "--measure", "max_tracking_error_rad"], "--measure: survival curves show"),
    ):
        argv = ["sweep-plot", str(tmp_path / "s"), "--out", str(tmp_path / "p"), *options]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("fuzzyquad: error: " + message) and err.count("\n") == 1, err
        assert not (tmp_path / "p").exists()


def test_baseline_panels_and_error_rows():
    """A baseline run without the parameter grid still fills its panel when a grid
    parameter is a facet; rows that raised are left out of the survival fractions."""
    rows = [
        {
            "case_id": f"{c}{e}{m}{p}",
            "config": "paper",
            "controller": c,
            "baseline": c == "backstepping",
            "perturbation:mass": m,
            "perturbation:push": p,
            "seed": 0,
            **({"param:fuzzy.e_max": e} if c == "fuzzy" else {}),
            "status": "error" if (c, m, p) == ("fuzzy", 1.0, 0.0) else "ok",
        }
        for c, es in (("fuzzy", (0.05, 0.1)), ("backstepping", (None,)))
        for e in es
        for m in MASS
        for p in PUSH
    ]
    record = {
        "configs": ["paper"],
        "controllers": ["fuzzy"],
        "baseline": ["backstepping"],
        "seeds": 1,
        "measures": ["status"],
        "perturbation": {"mass": MASS, "push": PUSH},
        "parameters": {"fuzzy.e_max": [0.05, 0.1]},
        "baseline_parameters": [],
    }
    fig = plot_heatmap(SweepTable(rows, record), "perturbation:mass", "perturbation:push")
    fuzzy, base = (np.asarray(ax.images[0].get_array()) for ax in fig.axes[:2])
    assert np.array_equal(base, np.ones((3, 2)))  # the baseline panel of the first facet is full
    assert np.isnan(fuzzy[0, 1]) and np.nansum(fuzzy) == 5  # the error cell is empty, not a failure
