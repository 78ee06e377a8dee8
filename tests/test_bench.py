"""The benchmark suite and ``fuzzyquad simulate``: every key present, numbers where measured,
null with a note where skipped; the start-up uses a private numba cache. Nothing is timed
against a threshold here (speed is measured by ``fuzzyquad bench``, not by tests)."""

import json
import math
import os
import statistics
import subprocess
import sys

import pytest
from conftest import require_module

from fuzzyquad import bench
from fuzzyquad.bench import REQUIRED_KEYS, TARGETS, SuiteSizes, format_suite, run_suite
from fuzzyquad.cli import main

TINY = SuiteSizes(
    repeats=1,
    walk_duration=0.5,
    mujoco_duration=0.2,
    calls=50,
    stability_repeats=1,
    sweep_cases=3,
    sweep_repeats=1,
    sweep_duration=0.5,
    startup_repeats=1,
    startup=False,
)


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
    skipped |= startup
    _check_keys(res, skipped)
    assert all(res["notes"][k] == "skipped with --quick" for k in skipped - startup)
    m = res["machine"]
    assert m["cpu"] and m["cores"] >= 1 and m["versions"]["numba"] and m["versions"]["fuzzyquad"]
    assert [t["key"] for t in res["targets"]] == [t[0] for t in TARGETS]
    for t in res["targets"]:
        assert t["met"] is None if t["value"] is None else t["met"] in (True, False)
    # the floor: its parts timed in the same rounds as a native walk, the ratio per round
    assert res["mujoco_floor_rtf"] == pytest.approx(
        1e3 / (res["mujoco_step_us"] + res["floor_controller_us"])
    )
    assert len(res["speedup_vs_mujoco_floor_per_round"]) == TINY.repeats
    assert res["speedup_vs_mujoco_floor"] == pytest.approx(
        statistics.median(res["speedup_vs_mujoco_floor_per_round"])
    )
    parts = res["breakdown"]["us_per_sample"]
    assert set(parts) == {"controller_step", "step_dynamics", "touchdowns", "rest"}
    # the modelled parts as _breakdown documents them (the rest is the loop's time minus these)
    per_step = 3 * res["dynamics_us"] + res["dynamics_known_position_us"]
    assert parts["controller_step"] == res["controller_step_us"]
    assert parts["step_dynamics"] == pytest.approx(res["substeps"] * per_step)
    json.dumps(res)  # serializable as it is
    text = format_suite(res)
    assert "walk_rtf" in text and "skipped with --quick" in text and "targets" in text


def test_breakdown_of_a_sample_by_hand():
    """bench._breakdown on made-up figures, worked by hand: a step is 3 x 1.0 + 0.5 = 3.5 us;
    each of 2 touchdowns takes its 16 / 2 = 8 locating steps, the step to it and the rest of
    the substep (10 steps, 35 us) and an impact (3 us), 38 us each over 1000 samples, 0.076 us
    a sample; the rest is 10 - 2 - 3.5 - 0.076 = 4.424 us."""
    res = {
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
    b = bench._breakdown(res)
    assert b["us_per_sample"] == pytest.approx(
        {"controller_step": 2.0, "step_dynamics": 3.5, "touchdowns": 0.076, "rest": 4.424},
        rel=1e-12,
    )
    assert (
        b["python_side_us_per_sample"] == pytest.approx(2.0)
        and b["fuzzy_share_of_controller_step"] == 0.1
    )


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
        main(["simulate", "noise-8", "--duration", "0.5"]) == 1
    )  # ends control_failed within 10 ms
    assert "run failed" in capsys.readouterr().err
    assert main(["simulate", "no-such-scenario"]) == 2
    assert "unknown 'no-such-scenario'" in capsys.readouterr().err
    assert main(["simulate", "nominal", "--duration", "-1"]) == 2
    assert main(["simulate", "nominal", "--figures"]) == 2  # --figures needs --out


def test_the_old_bench_subcommands_still_run():
    out = subprocess.run(
        [sys.executable, "-m", "fuzzyquad.bench", "model", "--calls", "50", "--repeats", "1"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.stdout)["benchmark"] == "model"
