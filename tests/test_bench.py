"""The benchmark suite and ``fuzzyquad simulate``: every key present, numbers where measured,
null with a note where skipped, and related to each other as their definitions say; the
start-up uses a private numba cache. Nothing is timed against a threshold here (speed is
measured by ``fuzzyquad bench``, not by tests)."""

import json
import math
import os
import statistics
import subprocess
import sys
import tracemalloc

import pytest
from conftest import require_module

from fuzzyquad import bench
from fuzzyquad.bench import (
    REQUIRED_KEYS,
    TARGETS,
    SuiteSizes,
    command,
    format_suite,
    run_suite,
    walk_memory,
    walks,
)
from fuzzyquad.bench.suite import unit
from fuzzyquad.cli import main

#: The smallest suite that still measures every part it runs (a walk long enough for a
#: touchdown, the first at about 0.85 s; the memory in fresh processes tested apart).
TINY = SuiteSizes(
    repeats=1,
    walk_duration=1.0,
    mujoco_duration=0.2,
    calls=50,
    stability_repeats=1,
    sweep_cases=3,
    sweep_repeats=1,
    sweep_duration=0.5,
    startup_repeats=1,
    startup=False,
    memory=False,
)
#: Relative round-off of a few sums and products of measured figures.
ROUND_OFF = 1e-12


@pytest.fixture(scope="module")
def quick_result():
    return run_suite(quick=True, sizes=TINY)


def _check_keys(res, skipped):
    for key in REQUIRED_KEYS:
        assert key in res, key
        v = res[key]
        if key in skipped:
            assert v is None and res["notes"][key], key
        else:
            assert isinstance(v, float) and math.isfinite(v) and v > 0, (key, v)


def test_quick_suite_has_every_key_finite_and_positive_or_null_with_a_note(quick_result):
    res = quick_result
    skipped = {
        k
        for k in REQUIRED_KEYS
        if k.startswith(("stride", "poincare", "margin", "sweep", "reproduce"))
    }
    startup = {"cold_start_s", "cold_start_one_process_s", "warm_start_s"}
    memory = {"walk_peak_mb", "walk_tracemalloc_peak_mb"}
    skipped |= startup | memory
    _check_keys(res, skipped)
    assert all(res["notes"][k] == "skipped with --quick" for k in skipped - startup - memory)
    m = res["machine"]
    assert m["cpu"] and m["cores"] >= 1 and m["versions"]["numba"] and m["versions"]["fuzzyquad"]
    json.dumps(res)  # serializable as it is
    text = format_suite(res)
    assert "walk_rtf" in text and "skipped with --quick" in text and "targets" in text


def test_the_walk_figures_follow_from_their_definitions(quick_result):
    """A real-time factor is simulated over wall seconds, a speed-up the ratio of two of
    them; one round, so the loop's and the Python side's seconds add up to the walk's."""
    res = quick_result
    assert res["walk_rtf"] * res["walk_wall_s"] == pytest.approx(TINY.walk_duration, ROUND_OFF)
    assert res["mujoco_walk_rtf"] * res["mujoco_walk_wall_s"] == pytest.approx(
        TINY.mujoco_duration, ROUND_OFF
    )
    assert res["speedup_vs_mujoco"] == pytest.approx(
        res["walk_rtf"] / res["mujoco_walk_rtf"], ROUND_OFF
    )
    assert res["samples"] == round(TINY.walk_duration / res["sample_time_s"])
    assert res["loop_s"] + res["python_side_s"] == pytest.approx(res["walk_wall_s"], ROUND_OFF)
    assert res["loop_us_per_sample"] * res["samples"] * 1e-6 == pytest.approx(
        res["loop_s"], ROUND_OFF
    )
    # every touchdown is located by at least one step of the bisection's bracket
    assert res["touchdowns"] >= 1 and res["touchdown_steps"] >= res["touchdowns"]
    assert res["walk_spread_s"]["n"] == TINY.repeats
    # the floor: its parts timed in the same rounds as a native walk, the ratio per round
    assert res["mujoco_floor_rtf"] == pytest.approx(
        1e3 / (res["mujoco_step_us"] + res["floor_controller_us"])
    )
    assert len(res["speedup_vs_mujoco_floor_per_round"]) == TINY.repeats
    assert res["speedup_vs_mujoco_floor"] == pytest.approx(
        statistics.median(res["speedup_vs_mujoco_floor_per_round"])
    )


def test_the_kernel_figures_are_medians_of_their_spreads(quick_result):
    res = quick_result
    for name, spread in res["kernel_spread_us"].items():
        assert spread["n"] == TINY.repeats, name
        assert spread["min"] <= spread["median"] <= spread["max"], name
        if name in res:
            assert res[name] == pytest.approx(spread["median"], ROUND_OFF), name
    assert 0.0 <= res["four_feet_fraction"] <= 1.0


def test_every_target_is_met_as_its_comparison_says(quick_result):
    assert [t["key"] for t in quick_result["targets"]] == [t[0] for t in TARGETS]
    for target, (key, comparison, threshold, _) in zip(quick_result["targets"], TARGETS):
        value = quick_result[key]
        assert target["value"] == value
        if value is None:
            assert target["met"] is None
        else:
            assert target["met"] == (
                value >= threshold if comparison == ">=" else value < threshold
            )


def test_every_key_has_a_unit():
    """Seconds, microseconds, MiB, ratios (x) or cases per second: none without one."""
    units = {key: unit(key) for key in REQUIRED_KEYS}
    assert set(units.values()) == {"s", "us", "MiB", "x", "cases/s"}, units
    assert unit("walk_rtf") == unit("speedup_vs_mujoco") == "x"
    assert unit("loop_us_per_sample") == unit("dynamics_us") == "us"
    assert unit("walk_peak_mb") == "MiB" and unit("reproduce_s") == "s"


#: Made-up figures of a loop: 10 us a sample, 2 touchdowns over 1000 samples.
FIGURES = {
    "loop_us_per_sample": 10.0,
    "controller_step_us": 2.0,
    "dynamics_us": 1.0,
    "dynamics_known_position_us": 0.5,
    "impact_us": 3.0,
    "substeps": 1,
    "touchdowns": 2,
    "touchdown_steps": 16,
    "samples": 1000,
    "python_side_s": 0.002,
    "fuzzy_us": 0.2,
}


def test_the_breakdown_parts_sum_to_the_loop(quick_result):
    """Measured or made up, the parts add up to the loop's microseconds and the fractions
    to one: the rest is what the modelled parts leave."""
    for res in (quick_result, FIGURES):
        b = bench.breakdown(res)
        assert set(b["us_per_sample"]) == {"controller_step", "step_dynamics", "touchdowns", "rest"}
        total = res["loop_us_per_sample"]
        assert sum(b["us_per_sample"].values()) == pytest.approx(total, ROUND_OFF)
        assert sum(b["fraction"].values()) == pytest.approx(1.0, ROUND_OFF)
        assert b["us_per_sample"]["controller_step"] == res["controller_step_us"]
        assert b["python_side_us_per_sample"] * res["samples"] * 1e-6 == pytest.approx(
            res["python_side_s"], ROUND_OFF
        )
        assert b["fuzzy_share_of_controller_step"] * res["controller_step_us"] == pytest.approx(
            res["fuzzy_us"], ROUND_OFF
        )
    assert quick_result["breakdown"] == bench.breakdown(quick_result)


def test_the_breakdown_follows_the_figures_it_is_made_of():
    """Twice the substeps, twice the step dynamics; no touchdown, no touchdown share;
    more locating steps, a larger touchdown share taken from the rest; a figure missing,
    no breakdown."""
    base = bench.breakdown(FIGURES)["us_per_sample"]
    doubled = bench.breakdown({**FIGURES, "substeps": 2})["us_per_sample"]
    assert doubled["step_dynamics"] == pytest.approx(2 * base["step_dynamics"], ROUND_OFF)
    none = bench.breakdown({**FIGURES, "touchdowns": 0, "touchdown_steps": 0})["us_per_sample"]
    assert none["touchdowns"] == 0.0
    assert none["rest"] == pytest.approx(base["rest"] + base["touchdowns"], ROUND_OFF)
    more = bench.breakdown({**FIGURES, "touchdown_steps": 32})["us_per_sample"]
    assert more["touchdowns"] > base["touchdowns"]
    assert more["rest"] - base["rest"] == pytest.approx(
        base["touchdowns"] - more["touchdowns"], ROUND_OFF
    )
    assert bench.breakdown({**FIGURES, "impact_us": None}) is None


def test_the_walk_memory_module_measures_the_walk_in_process(capsys):
    """The module a fresh process runs (``python -m fuzzyquad.bench.walk_memory``), run
    here: one line of JSON, the traced peak positive only when traced."""
    assert walk_memory.main(["0.05", "traced"]) == 0
    traced = json.loads(capsys.readouterr().out)
    assert traced["status"] == "ok" and traced["tracemalloc_peak_mb"] > 0
    assert walk_memory.main(["0.05", "plain"]) == 0
    assert json.loads(capsys.readouterr().out)["tracemalloc_peak_mb"] == 0
    assert not tracemalloc.is_tracing()  # left on, it slowed every later test of the suite


def test_the_walk_memory_runs_the_module_in_fresh_processes(monkeypatch):
    """bench_walk_memory starts the module twice (the process's peak from the plain run,
    tracemalloc's from the traced one), each through run_measured."""
    commands = []

    def measured(cmd, **_):
        commands.append(cmd)
        peak = 0.0 if cmd[-1] == "plain" else 12.5
        line = json.dumps({"status": "ok", "wall_s": 0.1, "tracemalloc_peak_mb": peak})
        return {"returncode": 0, "stdout": line + "\n", "peak_mb": 300.0 + len(commands)}

    monkeypatch.setattr(walks, "run_measured", measured)
    assert bench.bench_walk_memory(0.5) == {"walk_peak_mb": 301.0, "walk_tracemalloc_peak_mb": 12.5}
    assert [c[1:] for c in commands] == [
        ["-m", "fuzzyquad.bench.walk_memory", "0.5", mode] for mode in ("plain", "traced")
    ]


def test_the_parts_run_alone_as_json(capsys, quick_result):
    """``python -m fuzzyquad.bench kernels`` in this process (the wrappers are compiled by
    the fixture), ``walk`` in a fresh one (the entry point)."""
    assert command.main(["kernels", "--calls", "20", "--repeats", "1", "--duration", "0.2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["benchmark"] == "kernels" and out["calls"] == 20
    assert out["kernel_spread_us"]["dynamics_us"]["n"] == 1
    walk = subprocess.run(
        [sys.executable, "-m", "fuzzyquad.bench", "walk", "--duration", "0.2", "--repeats", "1"],
        capture_output=True,
        text=True,
        check=True,
    )
    out = json.loads(walk.stdout)
    assert out["benchmark"] == "walk" and out["walk_status"] == "ok"
    assert out["walk_rtf"] * out["walk_wall_s"] == pytest.approx(0.2, ROUND_OFF)


def test_cli_bench_json_quick(monkeypatch, capsys, quick_result):
    """``fuzzyquad bench --json --quick`` prints the suite's result (the suite replaced by the
    tiny one above: the wiring, not the measurement)."""
    calls = []
    monkeypatch.setattr(
        bench,
        "run_suite",
        lambda quick, preset, progress: calls.append((quick, preset, progress)) or quick_result,
    )
    assert main(["bench", "--json", "--quick"]) == 0
    assert calls == [(True, "paper", False)]
    assert set(REQUIRED_KEYS) <= set(json.loads(capsys.readouterr().out))
    assert main(["bench", "--quick"]) == 0
    assert "targets" in capsys.readouterr().out


def test_sweeps_with_tiny_sizes():
    require_module("dask.distributed")
    notes = {}
    res = bench.bench_sweeps(TINY, notes)
    for key in (
        "sweep_cases_per_s",
        "sweep_cases_per_s_1",
        "sweep_cases_per_s_2",
        "sweep_cases_per_s_dask",
        "sweep_speedup_2_over_1",
        "sweep_dask_over_local",
    ):
        assert math.isfinite(res[key]) and res[key] > 0, key
    assert res["sweep_cases"] == 3


def test_startup_uses_a_private_numba_cache(tmp_path):
    """NUMBA_CACHE_DIR is honoured for cache=True functions: the cache files go to the
    benchmark's temporary folder, none beside the module, and that folder is removed."""
    mod = tmp_path / "mod.py"
    mod.write_text(
        "import numba\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1\nprint(f(1))\n"
    )
    before = set(os.listdir(os.environ.get("TMPDIR", "/tmp")))
    res = bench.bench_startup(1, command=[sys.executable, str(mod)])
    assert res["startup_cache_files"] >= 1
    assert not (tmp_path / "__pycache__").exists()
    assert (
        res["cold_start_s"] > 0 and res["cold_start_one_process_s"] > 0 and res["warm_start_s"] > 0
    )
    after = set(os.listdir(os.environ.get("TMPDIR", "/tmp")))
    assert not [n for n in after - before if n.startswith("fuzzyquad-bench-numba-cache-")]


def test_run_measured_reports_the_child_peak_memory():
    res = bench.run_measured(
        [sys.executable, "-c", "import numpy as np; a = np.ones(40_000_000); print(a.sum())"],
        sample_tree=True,
    )
    assert res["returncode"] == 0 and res["stdout"].strip() == "40000000.0"
    assert res["peak_mb"] > 300  # 320 MB of ones, resident
    if sys.platform.startswith("linux"):
        assert res["tree_peak_mb"] is not None and res["tree_peak_mb"] > 0


def test_simulate_prints_a_summary_and_writes_nothing_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "nominal", "--duration", "0.3", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["status"] == "ok" and res["controller"] == "fuzzy" and res["written"] == []
    assert res["summary"]["samples"] == 301
    assert list(tmp_path.iterdir()) == []
    assert main(["simulate", "nominal", "--duration", "0.3", "--controller", "backstepping"]) == 0
    assert "status ok" in capsys.readouterr().out
    out = tmp_path / "out"
    assert main(["simulate", "nominal", "--duration", "0.3", "--out", str(out), "--json"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "nominal_fuzzy.json",
        "nominal_fuzzy.npz",
        "nominal_fuzzy_summary.json",
    ]


def test_simulate_exit_codes(capsys):
    assert (
        main(["simulate", "noise-8", "--duration", "1.5"]) == 1
    )  # ends foot_lifted at 0.867 s (guide.md, unilateral contacts)
    assert "run failed" in capsys.readouterr().err
    assert main(["simulate", "no-such-scenario"]) == 2
    assert "unknown 'no-such-scenario'" in capsys.readouterr().err
    assert main(["simulate", "nominal", "--duration", "-1"]) == 2
    assert main(["simulate", "nominal", "--figures"]) == 2  # --figures needs --out
