"""Sweeps (fuzzyquad.sweep): specs checked before anything runs, cases resumable, tables."""

from __future__ import annotations

import json

import pytest
from conftest import require_module

import fuzzyquad as fq
from fuzzyquad.sweep import load_spec, read_rows, run_case, run_sweep, spec_from_dict, sweep_status

require_module("pyarrow")  # the sweep extra; in the test extra

SMALL = {
    "name": "small",
    "config": "paper",
    "controllers": ["fuzzy", "backstepping"],
    "duration": 1.0,
    "seeds": 2,
    "measures": ["status", "max_tracking_error_rad", "peak_voltage_V"],
    "perturbation": {"kind": "noise", "values": [0.0, 0.005]},
    "parameters": {"gait.touchdown_speed": [0.02, 0.05]},
}


def _rows(out):
    return sorted(
        ({k: v for k, v in r.items() if k != "wall_s"} for r in read_rows(out)),
        key=lambda r: r["case_id"],
    )


def test_local_sweep_is_the_same_on_one_and_two_workers_and_resumes(tmp_path):
    spec = spec_from_dict(SMALL)
    assert len(spec.cases()) == 2 * 2 * 2 * 2  # controllers x values x parameter x seeds
    one = run_sweep(spec, tmp_path / "one", workers=1, progress=False)
    two = run_sweep(spec, tmp_path / "two", workers=2, progress=False)
    assert one["ran"] == two["ran"] == 16
    assert _rows(tmp_path / "one") == _rows(tmp_path / "two")  # row for row, wall times aside
    # an interrupted sweep: three rows missing; the rerun runs exactly those, no duplicate
    parts = sorted((tmp_path / "two" / "parts").glob("*.json"))
    for p in parts[:3]:
        p.unlink()
    again = run_sweep(spec, tmp_path / "two", workers=2, progress=False)
    assert again["ran"] == 3 and again["reused"] == 13
    assert _rows(tmp_path / "two") == _rows(tmp_path / "one")
    # a changed spec reuses every case whose id is unchanged
    bigger = spec_from_dict({**SMALL, "seeds": 3})
    grown = run_sweep(bigger, tmp_path / "two", workers=2, progress=False)
    assert grown["reused"] == 16 and grown["ran"] == 8
    status = sweep_status(tmp_path / "two")
    assert status["done"] == 24 and status["missing"] == 0
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "two" / "table.parquet")
    assert table.num_rows == 24 and "param:gait.touchdown_speed" in table.column_names
    assert (tmp_path / "two" / "table.csv").exists()


def test_a_torn_empty_or_foreign_part_is_missing_until_the_next_run_reruns_it(tmp_path):
    """A part file without a readable row (half of a row's JSON, an empty file, a row of
    another case) is not a finished case: --status counts it missing, the table leaves it
    out, and the next run_sweep runs it again (as ran, not reused) and overwrites it. The
    rerun rows equal the first ones (the runs are deterministic), each case once."""
    import pyarrow.parquet as pq

    spec = spec_from_dict(
        {
            "name": "torn",
            "config": "paper",
            "controllers": ["fuzzy"],
            "duration": 0.5,
            "seeds": 4,
            "measures": ["status", "max_tracking_error_rad"],
        }
    )
    out = tmp_path / "o"
    assert run_sweep(spec, out, workers=1, progress=False)["ran"] == 4
    first = _rows(out)
    torn, empty, foreign, kept = (out / "parts" / f"{c['case_id']}.json" for c in spec.cases())
    torn.write_text(torn.read_text()[: len(torn.read_text()) // 2])
    empty.write_text("")
    foreign.write_text(kept.read_text())  # valid JSON, but the row of another case
    status = sweep_status(out)
    assert status["done"] == 1 and status["missing"] == 3 and status["by_status"] == {"ok": 1}
    assert [r["case_id"] for r in read_rows(out)] == [kept.stem]
    again = run_sweep(spec, out, workers=1, progress=False)
    assert again["ran"] == 3 and again["reused"] == 1
    status = sweep_status(out)
    assert status["done"] == 4 and status["missing"] == 0 and status["by_status"] == {"ok": 4}
    assert _rows(out) == first
    ids = pq.read_table(out / "table.parquet").column("case_id").to_pylist()
    assert sorted(ids) == sorted(c["case_id"] for c in spec.cases())  # each case exactly once
    assert sorted(p.name for p in (out / "parts").iterdir()) == sorted(
        f"{i}.json" for i in ids
    )  # no .tmp


def test_a_case_that_raises_is_a_row():
    case = spec_from_dict({**SMALL, "seeds": 1}).cases()[0]
    row = run_case({**case, "config": "no-such-preset"})
    assert row["status"] == "error" and "unknown preset" in row["message"]


BAD = [
    ({"speed": 1}, "speed: unknown key"),
    ({"parameters": {"gait.no_such": [1.0]}}, "parameters.gait.no_such"),
    ({"parameters": {"gait.step_length": []}}, "empty list"),
    ({"parameters": {"gait.step_length": "0.3"}}, "expected a list"),
    ({"parameters": {"gait.step_length": [-0.3]}}, "rejected"),
    ({"seeds": 0}, "seeds"),
    ({"controllers": ["pid"]}, "controllers"),
    ({"measures": ["speed"]}, "unknown measure"),
    ({"perturbation": {"kind": "wind", "values": [1.0]}}, "perturbation.kind"),
    ({"perturbation": {"kind": "mass", "values": [-0.1]}}, "must be >= 0"),
    ({"perturbation": {"kind": "mass", "values": {"linspace": [0, 1, 0]}}}, "count"),
    ({"config": "no-such-preset"}, "config"),
    ({"duration": -1.0}, "duration"),
    ({"overrides": {"motor.R_a": -1.0}}, "overrides"),
    ({"perturbation": {"wind": [1.0]}}, "perturbation.wind: unknown perturbation"),
    ({"perturbation": {"mass": [0.1, 0.1]}}, "listed twice"),
    ({"perturbation": {"kind": "none", "values": [1.0]}}, "takes no values"),
    ({"measures": ["status", "push_margin"]}, "searches its own perturbation"),
    (
        {"measures": ["push_margin"], "perturbation": {"kind": "none"}, "duration": 2.0},
        "longer than 3.15 s",
    ),
    ({"baseline": ["fuzzy"]}, "also in controllers"),
    ({"config": ["paper", "paper"]}, "listed twice"),
    ({"config": ["paper", 3]}, "config"),
    ({"parameters": {"fuzzy.y_small": [0.5, 0.9], "fuzzy.y_big": [0.8]}}, "combination"),
    (
        {
            "baseline": ["backstepping"],
            "controllers": ["fuzzy"],
            "baseline_parameters": ["fuzzy.e_max"],
        },
        "baseline_parameters: expected a list of paths of \\[parameters\\]",
    ),
    ({"baseline_parameters": ["gait.touchdown_speed"]}, "without baseline controllers"),
    ({"perturbation": {"mass": {"linspace": [0.2, 0.2, 2]}}}, "listed twice"),
    ({"perturbation": {"mass": [1, 1.0]}}, "listed twice"),
    (
        {"parameters": {"fuzzy.k2_max": [[50.0] * 9, [40.0] * 9]}},
        "expected numbers, strings or booleans",
    ),
    ({"perturbation": {"push": [0.0, 500.0]}, "duration": 2.0}, "would never meet them"),
]


@pytest.mark.parametrize("change, message", BAD, ids=[m for _, m in BAD])
def test_malformed_specs_are_rejected_before_any_case_runs(change, message, tmp_path):
    with pytest.raises(fq.ConfigError, match=message):
        spec_from_dict({**SMALL, **change})


def test_spec_file_and_cli(tmp_path, capsys):
    from fuzzyquad.cli import main

    path = tmp_path / "s.toml"
    path.write_text(
        'name = "tiny"\nduration = 0.5\n[perturbation]\nkind = "noise"\nvalues = [0.0, 0.001]\n'
    )
    assert load_spec(path).values == (0.0, 0.001)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["cases"] == 2 and res["done"] == 2
    assert main(["sweep", "--status", str(tmp_path / "o"), "--json"]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text("seeds = 0\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert not (tmp_path / "b").exists()


def _no_configuration(*args, **kwargs):
    pytest.fail("a configuration was built (or cases expanded) before the size limits were checked")


@pytest.mark.parametrize(
    "change, message",
    [
        ({"seeds": 100_000_000}, "seeds: at most 10000 seeds per case, got 100000000"),
        ({"seeds": 10_001}, "seeds: at most 10000"),
        (
            {"perturbation": {"noise": {"linspace": [0, 0.1, 10_000_000]}}},
            "perturbation.noise: linspace: at most 100000 values per axis, got a count of 10000000",
        ),
        (
            {"parameters": {"fuzzy.e_max": {"logspace": [-3, -1, 100_001]}}},
            "parameters.fuzzy.e_max: logspace: at most",
        ),
        (
            {
                "perturbation": {"noise": {"linspace": [0, 0.1, 100_000]}},
                "seeds": 11,
                "controllers": ["fuzzy"],
                "parameters": {},
            },
            r"spec: 1100000 cases .* at most 1000000 allowed",
        ),  # one past the edge below
        (
            {
                "perturbation": {
                    "noise": {"linspace": [0, 0.1, 1000]},
                    "mass": {"linspace": [0, 0.1, 1000]},
                },
                "seeds": 1,
                "duration": 4.0,
            },
            r"spec: 4000000 cases",
        ),  # two kinds x two controllers x two parameter values
        ({"duration": 3601.0}, "duration: at most 3600 s"),
    ],
)
def test_oversized_specs_are_refused_before_anything_is_built(change, message, monkeypatch):
    """Each limit is checked on the spec's numbers alone: no configuration is built, no
    linspace of the oversized count made, no case expanded (each would take minutes)."""
    import numpy as np

    import fuzzyquad.sweep.spec as spec_module

    monkeypatch.setattr(spec_module, "load_config", _no_configuration)
    monkeypatch.setattr(spec_module.SweepSpec, "cases", _no_configuration)
    real_linspace = np.linspace
    monkeypatch.setattr(
        np,
        "linspace",
        lambda a, b, n: real_linspace(a, b, n) if n <= 100_000 else _no_configuration(),
    )
    with pytest.raises(fq.ConfigError, match=message):
        spec_from_dict({**SMALL, **change})


def test_runs_of_too_many_samples_are_refused_in_the_spec():
    """An hour is 3.6e6 samples at 1 ms but 3.6e7 at 0.1 ms: the samples per run are counted
    on each configuration the spec builds (after overrides, and per swept value)."""
    with pytest.raises(
        fq.ConfigError, match=r"duration: 3600 s at control.sample_time = 0.0001 s is 3.6e\+07"
    ):
        spec_from_dict({**SMALL, "duration": 3600.0, "overrides": {"control.sample_time": 1e-4}})
    with pytest.raises(
        fq.ConfigError,
        match=r"parameters.control.sample_time: 1000 s at control.sample_time = 0.0001",
    ):
        spec_from_dict(
            {**SMALL, "duration": 1000.0, "parameters": {"control.sample_time": [1e-3, 1e-4]}}
        )


def test_specs_at_the_limits_are_accepted():
    """The edges: 10000 seeds, an axis of 100000 values, exactly a million cases (counted, not
    expanded: their ids would take minutes)."""
    assert spec_from_dict({**SMALL, "seeds": 10_000}).seeds == 10_000
    spec = spec_from_dict(
        {
            **SMALL,
            "controllers": ["fuzzy"],
            "parameters": {},
            "seeds": 10,
            "perturbation": {"noise": {"linspace": [0, 0.1, 100_000]}},
        }
    )
    assert (
        spec.n_cases == 1_000_000 and len(spec.perturbation[0][1]) == 100_000
    )  # 1 x 1 x 1 x 100000 x 10
    assert spec_from_dict({**SMALL, "duration": 3600.0}).duration == 3600.0


def test_the_grid_is_checked_in_combination_only_within_fields_checked_together(monkeypatch):
    """Two sections' values cannot clash (each section checks its own fields), so a 30 x 30
    grid over fuzzy and gait builds 60 configurations, not 900; control and simulation are
    checked together (the verdicts' window is counted in control samples): a 4 s window is
    4000 samples of 1 ms but 4444 of 0.9 ms, beyond the 4096 allowed, and that combination
    is refused although each value passes alone."""
    import fuzzyquad.config as config_module

    built = []
    real = config_module.Config.with_overrides
    monkeypatch.setattr(
        config_module.Config, "with_overrides", lambda self, o: built.append(o) or real(self, o)
    )
    spec_from_dict(
        {
            **SMALL,
            "parameters": {
                "fuzzy.e_max": [0.01 + 0.001 * i for i in range(30)],
                "gait.touchdown_speed": [0.02 + 0.001 * i for i in range(30)],
            },
        }
    )
    assert len(built) == 30 + 30
    with pytest.raises(
        fq.ConfigError,
        match=r"parameters: the combination .*'control.sample_time': 0.0009, "
        r"'simulation.violation_window': 4.0",
    ):
        spec_from_dict(
            {
                **SMALL,
                "parameters": {
                    "control.sample_time": [1e-3, 0.9e-3],
                    "simulation.violation_window": [0.05, 4.0],
                },
            }
        )


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize(
    "name",
    [
        "../../../../escaped2",
        "../up",
        "/tmp/abs",
        "a/b",
        ".hidden",
        "..",
        "",
        "x" * 65,
        "tab\there",
        7,
    ],
)
def test_a_name_that_is_not_one_plain_folder_name_is_refused(name):
    """The name becomes the folder sweep-NAME: separators, a leading dot (``..`` among them),
    an empty or over-long name or a non-string would write elsewhere or nowhere sensible."""
    with pytest.raises(fq.ConfigError, match="<dict>: name: expected 1 to 64 letters"):
        spec_from_dict({**SMALL, "name": name})


def test_the_name_taken_from_the_file_is_checked_too(tmp_path):
    path = tmp_path / "my sweep.toml"  # a space: not a plain folder name
    path.write_text("duration = 0.5\n")
    with pytest.raises(
        fq.ConfigError, match=r"name \(from the file name 'my sweep\.toml'; give name = \.\.\.\)"
    ):
        load_spec(path)
    assert (
        spec_from_dict({**SMALL, "name": "a" + "b" * 63}).name == "a" + "b" * 63
    )  # 64 characters: the edge
    assert spec_from_dict({k: v for k, v in SMALL.items() if k != "name"}).name == "unnamed"


def test_a_traversing_name_writes_nothing_and_a_plain_one_writes_below_the_working_directory(
    tmp_path, monkeypatch, capsys
):
    """The tester's case: run from ``a/b``, a name climbing four levels up. One ConfigError
    naming the field, exit 2, and no file or folder made anywhere in the tree; a plain name
    then writes ``sweep-NAME`` in the working directory and nowhere else."""
    from fuzzyquad.cli import main

    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    (cwd / "s.toml").write_text('name = "../../../../escaped2"\nduration = 0.5\n')
    before = _tree(tmp_path)
    monkeypatch.chdir(cwd)
    assert main(["sweep", "s.toml", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert (
        "s.toml: name: expected" in err and "'../../../../escaped2'" in err and err.count("\n") == 1
    )
    assert _tree(tmp_path) == before
    assert not list(tmp_path.parent.glob("*escaped2"))  # the folders above the test's own
    (cwd / "s.toml").write_text('name = "tiny.v1"\nduration = 0.05\n')
    assert main(["sweep", "s.toml", "--workers", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["out"] == "sweep-tiny.v1"
    made = set(_tree(tmp_path)) - set(before)
    assert "a/b/sweep-tiny.v1" in made and all(
        p.startswith("a/b/sweep-tiny.v1/") for p in made - {"a/b/sweep-tiny.v1"}
    )


def test_an_output_folder_that_is_a_file_is_bad_input_before_any_case_runs(
    tmp_path, monkeypatch, capsys
):
    import fuzzyquad.cli as cli

    path = tmp_path / "s.toml"
    path.write_text('name = "tiny"\nduration = 0.5\n')
    (tmp_path / "taken").write_text("")
    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before checking the input")
    )
    for out in ("taken", "taken/deeper"):
        assert cli.main(["sweep", str(path), "--out", str(tmp_path / out)]) == 2
        assert (
            f"--out: {str(tmp_path / 'taken')!r} is a file, not a folder" in capsys.readouterr().err
        )
    assert cli.main(["walk", "--output", str(tmp_path / "taken"), "--duration", "0.1"]) == 2
    assert "--output: " in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "taken"]


def test_a_scheduler_without_dask_is_bad_input_before_anything_is_written(
    tmp_path, monkeypatch, capsys
):
    """``--scheduler`` where dask is not installed (its import made to fail): exit 2 with how
    to install it, before the kernels are compiled or the output folder is made."""
    import sys

    import fuzzyquad.cli as cli

    path = tmp_path / "s.toml"
    path.write_text(
        'name = "tiny"\nduration = 0.5\n[perturbation]\nkind = "noise"\nvalues = [0.0]\n'
    )
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import raises ImportError
    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before checking the input")
    )
    assert (
        cli.main(
            ["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]
        )
        == 2
    )
    assert 'pip install "fuzzyquad[sweep]"' in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(fq.InputError, match="--scheduler needs dask"):
        run_sweep(
            spec_from_dict({**SMALL, "seeds": 1}),
            tmp_path / "p",
            progress=False,
            scheduler="tcp://127.0.0.1:9",
        )
    assert not (tmp_path / "p").exists()


def test_dask_local_cluster_gives_the_same_table(tmp_path):
    """Two Dask workers on loopback (a LocalCluster the test starts and stops): the same rows
    as the local processes, row for row, wall times aside."""
    distributed = require_module("dask.distributed")  # the sweep extra; in the test extra
    spec = spec_from_dict({**SMALL, "seeds": 1})
    run_sweep(spec, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        counts = run_sweep(
            spec, tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address
        )
    assert counts["ran"] == len(spec.cases())
    assert _rows(tmp_path / "dask") == _rows(tmp_path / "local")


def test_a_dask_worker_killed_mid_case_is_rerun_and_nothing_is_duplicated(tmp_path):
    """SIGKILL the only Dask worker process while it runs a case: its nanny starts a new
    worker, the scheduler gives the case to it (a task may lose its worker
    ``distributed.scheduler.allowed-failures`` times, 3 by default, before it is a
    KilledWorker), and the sweep ends with one row per case, status "ok" for the killed
    one, equal to those of a run without the kill (wall times aside)."""
    import os
    import signal
    import threading
    import time

    import pyarrow.parquet as pq

    distributed = require_module("dask.distributed")  # the sweep extra; in the test extra
    # 20 s walks: about 0.2 s each, and the first case in a fresh worker about 1 s more
    # (numba's cache loaded), which is when the kill lands
    spec = spec_from_dict(
        {
            "name": "kill",
            "config": "paper",
            "controllers": ["fuzzy", "backstepping"],
            "duration": 20.0,
            "measures": ["status", "max_tracking_error_rad", "peak_voltage_V"],
            "perturbation": {"kind": "noise", "values": [0.0, 0.002]},
        }
    )
    run_sweep(spec, tmp_path / "local", workers=1, progress=False)

    def running(dask_worker):  # on the worker: its process and the tasks executing now
        return os.getpid(), [ts.key for ts in dask_worker.state.executing]

    killed, watching = {}, threading.Event()

    def kill_the_first_running_case(address):
        with distributed.Client(address) as client:
            watching.set()
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not killed:
                for pid, keys in client.run(running).values():
                    if keys:
                        os.kill(pid, signal.SIGKILL)
                        killed.update(pid=pid, key=keys[0])
                        break
                time.sleep(0.01)

    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        killer = threading.Thread(
            target=kill_the_first_running_case, args=(cluster.scheduler_address,)
        )
        killer.start()
        assert watching.wait(30)
        counts = run_sweep(
            spec, tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address
        )
        killer.join()
        assert killed, "no case was seen running"
        with distributed.Client(cluster.scheduler_address) as client:
            pids = list(client.run(os.getpid).values())
            story = client.story(killed["key"])
    assert pids and killed["pid"] not in pids  # the worker was killed, and replaced
    # the scheduler gave the killed case to a worker twice: the killed one, then the new one
    assert sum(1 for s in story if s[0] == "scheduler" and s[3] == "processing") == 2
    assert counts["ran"] == 4 and counts["errors_in_this_run"] == 0
    rows = {r["case_id"]: r for r in read_rows(tmp_path / "dask")}
    assert rows[killed["key"].removeprefix("case-")]["status"] == "ok"
    assert _rows(tmp_path / "dask") == _rows(tmp_path / "local")
    ids = pq.read_table(tmp_path / "dask" / "table.parquet").column("case_id").to_pylist()
    assert (
        sorted(ids) == sorted(rows) == sorted(c["case_id"] for c in spec.cases())
    )  # none twice, none missing
    assert sorted(p.name for p in (tmp_path / "dask" / "parts").iterdir()) == sorted(
        f"{i}.json" for i in ids
    )


def test_a_killed_worker_is_retried_and_a_case_that_always_kills_is_lost(tmp_path, monkeypatch):
    """A worker process that dies (os._exit) breaks the pool; its unfinished cases run again
    on a fresh one. A case that kills its worker every time is recorded as lost after the
    retries; every other case has exactly one row."""
    import os

    import fuzzyquad.sweep.run as sweep_run

    spec = spec_from_dict({**SMALL, "seeds": 1})
    cases = spec.cases()
    victim, doomed = cases[0]["case_id"], cases[1]["case_id"]
    marker = tmp_path / "died-once"
    real = sweep_run.run_case

    def fragile(case):
        if case["case_id"] == victim and not marker.exists():
            marker.write_text("x")
            os._exit(1)  # the worker dies once on this case
        if case["case_id"] == doomed:
            os._exit(1)  # and always on this one
        return real(case)

    monkeypatch.setattr(sweep_run, "run_case", fragile)  # inherited by the forked workers
    counts = run_sweep(spec, tmp_path / "out", workers=2, progress=False, max_retries=2)
    rows = {r["case_id"]: r for r in read_rows(tmp_path / "out")}
    # the victim once and the doomed case twice, at least; an innocent case that was running
    # beside them when the pool broke is retried too, depending on the timing
    assert counts["retried_in_this_run"] >= 3
    assert set(rows) == {c["case_id"] for c in cases}  # no case missing, none twice
    assert rows[victim]["status"] == "ok"
    assert rows[doomed]["status"] == "lost" and "died 3 times" in rows[doomed]["message"]


def test_a_killed_driver_resumes_without_duplicates(tmp_path):
    """SIGKILL the sweep command part way; the same command again completes the sweep with
    every case exactly once."""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "s.toml"
    path.write_text(
        'name = "k"\nduration = 2.0\nseeds = 6\ncontrollers = ["fuzzy", "backstepping"]\n'
        '[perturbation]\nkind = "noise"\nvalues = [0.0, 0.002]\n'
    )
    out = tmp_path / "o"
    cmd = [
        sys.executable,
        "-m",
        "fuzzyquad",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--json",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("parts/*.json"))) < 4:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers
    proc.wait()
    partial = len(list((out / "parts").glob("*.json")))
    assert 0 < partial < 24
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    status = sweep_status(out)
    assert status["done"] == 24 and status["missing"] == 0
    ids = [p.stem for p in (out / "parts").glob("*.json")]
    assert len(ids) == len(set(ids)) == 24


def test_perturbation_grid_config_axis_and_baseline(tmp_path):
    """Several perturbation kinds form a grid, a list of configs is an axis, and a baseline
    controller runs once per config, perturbation and seed, without the parameter grid."""
    spec = spec_from_dict(
        {
            "name": "g",
            "config": ["paper", "rated"],
            "controllers": ["fuzzy"],
            "baseline": ["backstepping"],
            "duration": 3.2,
            "overrides": {"gait.apex_height": 0.06},
            "parameters": {"gait.touchdown_speed": [0.02, 0.05]},
            "perturbation": {"mass": [0.0, 1.0], "push": {"linspace": [0.0, 50.0, 2]}},
        }
    )
    cases = spec.cases()
    assert (
        len(cases) == 2 * (2 * 1 + 1) * 4
    )  # configs x (grid x controllers + baseline) x perturbations
    assert spec.n_cases == len(
        cases
    )  # the count the size limit is checked on, before any case is made
    assert len({c["case_id"] for c in cases}) == len(cases)
    base = [c for c in cases if c["baseline"]]
    assert len(base) == 8 and all(c["parameters"] == {"gait.apex_height": 0.06} for c in base)
    assert {tuple(sorted(c["perturbation"].items())) for c in cases} == {
        (("mass", m), ("push", p)) for m in (0.0, 1.0) for p in (0.0, 50.0)
    }
    levels_spec = spec_from_dict(
        {
            "controllers": ["fuzzy"],
            "baseline": ["backstepping"],
            "baseline_parameters": ["fuzzy.y_small"],
            "parameters": {"fuzzy.e_max": [0.05, 0.1, 0.2], "fuzzy.y_small": [0.25, 0.5]},
        }
    )
    levels = levels_spec.cases()
    assert levels_spec.n_cases == len(levels)
    # the baseline over y_small only: 3 x 2 fuzzy cases and 2 fixed-gain ones
    assert sorted(c["parameters"]["fuzzy.y_small"] for c in levels if c["baseline"]) == [0.25, 0.5]
    assert len(levels) == 8 and all(
        "fuzzy.e_max" not in c["parameters"] for c in levels if c["baseline"]
    )
    counts = run_sweep(spec, tmp_path / "o", workers=1, progress=False)
    assert counts["ran"] == 24 and counts["errors_in_this_run"] == 0
    rows = read_rows(tmp_path / "o")
    assert {r["config"] for r in rows} == {"paper", "rated"}
    assert {"perturbation:mass", "perturbation:push", "baseline"} <= set(rows[0])


def test_case_id_follows_the_configuration_not_the_file_name(tmp_path):
    """The id hashes the resolved configuration: editing a config file changes it."""
    path = tmp_path / "c.toml"
    path.write_text('base = "paper"\n[gait]\napex_height = 0.05\n')
    first = spec_from_dict({**SMALL, "config": str(path)}).cases()
    path.write_text('base = "paper"\n[gait]\napex_height = 0.06\n')
    second = spec_from_dict({**SMALL, "config": str(path)}).cases()
    assert not {c["case_id"] for c in first} & {c["case_id"] for c in second}


def test_a_margin_measure_is_a_bracket_that_holds():
    """push_margin is the bisection's largest surviving torque and push_margin_fails the
    smallest failing one: rerunning both with fuzzyquad.stability.survives confirms them,
    and the bracket is within the 5 N m tolerance."""
    from fuzzyquad.stability.margins import TOLERANCES, survives

    spec = spec_from_dict(
        {
            "config": "paper",
            "controllers": ["fuzzy"],
            "duration": 4.0,
            "measures": ["status", "push_margin"],
        }
    )
    row = run_case(spec.cases()[0])
    assert row["status"] == "ok", row["message"]
    lo, hi = row["push_margin"], row["push_margin_fails"]
    assert 0 < hi - lo <= TOLERANCES["push"]
    assert survives("paper", "fuzzy", "push", lo, duration=4.0)[0]
    assert not survives("paper", "fuzzy", "push", hi, duration=4.0)[0]


def test_run_measures_are_the_run_summary_values():
    """A case's run measures are those of the run's own summary (a 1 s nominal walk: the
    time at the 48 V rating and the time with the actuators limited, which differ: the
    paper preset's voltages reach the rating without the controller relaxing a*)."""
    names = ["status", "time_at_voltage_limit_s", "actuator_limited_s", "min_normal_force_N"]
    spec = spec_from_dict(
        {"config": "paper", "controllers": ["fuzzy"], "duration": 1.0, "measures": names}
    )
    row = run_case(spec.cases()[0])
    s = fq.simulate("paper", "fuzzy", 1.0).summary()
    assert row["status"] == s["status"] == "ok"
    for m in names[1:]:
        assert row[m] == s[m], m
    assert row["time_at_voltage_limit_s"] > 0.0 and row["actuator_limited_s"] == 0.0


def test_wilson_interval_against_its_closed_form():
    """Wilson (1927): centre (k + z^2/2)/(n + z^2), half-width z sqrt(k(n-k)/n + z^2/4)/(n + z^2);
    for k = 0 the upper end is z^2/(n + z^2) = 0.0713 at n = 50."""
    import math

    from fuzzyquad.sweep.summary import wilson_interval

    z = 1.959963984540054
    for k, n in ((0, 50), (8, 10), (37, 50), (50, 50)):
        centre = (k + z * z / 2) / (n + z * z)
        half = z * math.sqrt(k * (n - k) / n + z * z / 4) / (n + z * z)
        assert wilson_interval(k, n) == pytest.approx((centre - half, centre + half), abs=1e-12)
    assert wilson_interval(0, 50)[1] == pytest.approx(z * z / (50 + z * z), abs=1e-12)
    with pytest.raises(fq.InputError, match="trials"):
        wilson_interval(0, 0)


def test_ctrl_c_stops_the_sweep_at_once_and_the_same_command_resumes(tmp_path):
    """SIGINT to the sweep's process group (what Ctrl-C sends): the command exits 130 soon,
    with the queued cases dropped and every finished row kept; the same command then runs
    only the rest. (SIGINT is reset to its default in the child: a shell's background job
    would otherwise inherit it ignored.)"""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "s.toml"
    path.write_text(
        'name = "c"\nduration = 20.0\nseeds = 30\n[perturbation]\nkind = "noise"\nvalues = [0.0]\n'
    )
    out = tmp_path / "o"
    cmd = [
        sys.executable,
        "-m",
        "fuzzyquad",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--json",
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("parts/*.json"))) < 3:
        time.sleep(0.05)
    at_signal = len(list(out.glob("parts/*.json")))
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=600)  # a hang guard, not a speed check
    assert proc.returncode == 130
    done = len(list((out / "parts").glob("*.json")))
    # at once: at most the two cases in flight finish after the signal (each takes ~0.2 s,
    # so the 27 or so queued ones would all finish within seconds if it were not honoured)
    assert 3 <= at_signal <= done <= at_signal + 2
    assert f"{done} of 30 cases done" in err and "resumes" in err
    again = subprocess.run(cmd, check=True, capture_output=True, text=True)
    assert json.loads(again.stdout)["ran"] == 30 - done and sweep_status(out)["done"] == 30


def _busy_sweep(tmp_path, name, **popen):
    """A sweep command started with two workers on cases of a few seconds each (20 s walks
    at 16 steps a sample), returned once both workers run a case: (command, process,
    folder, the worker pids). Skips where Linux's /proc is not there."""
    import os
    import subprocess
    import sys
    import time

    from test_cores import _alive, _descendants

    if not os.path.exists("/proc/self/task"):
        pytest.skip("reads the process tree from Linux's /proc")
    path = tmp_path / "s.toml"
    path.write_text(
        f'name = "{name}"\nduration = 20.0\nseeds = 2\ncontrollers = ["fuzzy"]\n'
        '[overrides]\n"simulation.substeps" = 16\n'
        '[perturbation]\nkind = "noise"\nvalues = [0.0, 0.001]\n'
    )
    out = tmp_path / "o"
    cmd = [
        sys.executable,
        "-m",
        "fuzzyquad",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--json",
    ]
    proc = subprocess.Popen(cmd, **popen)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "running").glob("*"))) < 2:
        time.sleep(0.05)
    workers = [w for w in _descendants(proc.pid) if _alive(w)]
    if len(workers) < 2:
        proc.kill()
    assert len(workers) >= 2
    return cmd, proc, out, workers


def test_no_worker_outlives_a_killed_driver(tmp_path):
    """SIGKILL the sweep command alone (not its process group) while both workers run
    cases: the workers end within 3 s (they check their parent every 0.2 s), the sweep is
    left incomplete, and a rerun completes it."""
    import os
    import signal
    import subprocess

    from test_cores import _all_end_within

    cmd, proc, out, workers = _busy_sweep(
        tmp_path, "w", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert _all_end_within(workers, 3.0)
    finally:
        proc.kill()
    assert sweep_status(out)["missing"] > 0
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert sweep_status(out)["missing"] == 0


def test_every_shipped_spec_is_valid():
    """Each study in examples/ loads and counts its cases (its values are checked by
    building their configurations)."""
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "examples"
    specs = sorted(folder.glob("*.toml"))
    assert len(specs) >= 5
    for path in specs:
        spec = load_spec(path)
        assert spec.n_cases == len(spec.cases()) > 0, path.name


def test_a_sweep_on_mujoco():
    """``engine = "mujoco"``: the cases run on MuJoCo (a 0.3 s walk: the row's status and
    tracking error are those of fq.simulate(..., engine="mujoco")), their ids differ from
    the native ones, which keep the ids of specs without the key; the native-only
    measures are refused."""
    require_module("mujoco")
    base = {"config": "paper", "controllers": ["fuzzy"], "duration": 0.3}
    native = spec_from_dict(base).cases()[0]
    assert spec_from_dict({**base, "engine": "native"}).cases()[0]["case_id"] == native["case_id"]
    spec = spec_from_dict(
        {**base, "engine": "mujoco", "measures": ["status", "max_tracking_error_rad"]}
    )
    case = spec.cases()[0]
    assert case["engine"] == "mujoco" and case["case_id"] != native["case_id"]
    row = run_case(case)
    r = fq.simulate("paper", "fuzzy", 0.3, engine="mujoco")
    assert row["engine"] == "mujoco" and row["status"] == r.status == "ok"
    assert row["max_tracking_error_rad"] == r.summary()["max_tracking_error_rad"]
    for measure in ("noise_margin", "spectral_radius"):
        with pytest.raises(fq.ConfigError, match="native engine only"):
            spec_from_dict({**base, "engine": "mujoco", "measures": [measure]})
    with pytest.raises(fq.ConfigError, match="engine"):
        spec_from_dict({**base, "engine": "bullet"})


def test_case_ids_of_an_expansion_are_those_of_case_id():
    """cases() serializes each config's part of the ids once (4.5 us a case, a million cases
    in 4.5 s on the machine of docs/performance.md, against 85 us when every id hashed the
    whole resolved config); the ids are those case_id() gives each case alone, all distinct,
    and each field changes them."""
    from fuzzyquad.sweep.spec import case_id

    spec = spec_from_dict(
        {
            "name": "ids",
            "seeds": 3,
            "controllers": ["fuzzy", "backstepping"],
            "baseline": [],
            "perturbation": {"noise": [0.0, 0.001], "push": [0.0, 10.0]},
            "parameters": {"gait.touchdown_speed": [0.02, 0.05]},
        }
    )
    cases = spec.cases()
    resolved = fq.load_config("paper").to_dict()
    assert [c["case_id"] for c in cases] == [case_id(c, resolved) for c in cases]
    assert len({c["case_id"] for c in cases}) == len(cases) == 2 * 2 * 4 * 3
    base = cases[0]
    for field, value in (
        ("seed", 7),
        ("controller", "backstepping"),
        ("baseline", True),
        ("duration", 19.0),
        ("perturbation", {"noise": 0.002, "push": 0.0}),
        ("parameters", {}),
        ("config", "rated"),
        ("measures", ["status"]),
        ("engine", "mujoco"),
    ):
        assert case_id({**base, field: value}, resolved) != base["case_id"], field
    other = dict(resolved, name="other")
    assert case_id(base, other) != base["case_id"]


def test_sigterm_to_the_driver_alone_stops_its_workers_and_the_sweep_resumes(tmp_path):
    """SIGTERM reaches the sweep command only, not its workers (unlike Ctrl-C, sent to the
    process group): the command ends its workers' cases under way (unrecorded) instead of
    waiting for them, and exits 143 within 3 s with its interrupted-sweep line and no
    traceback; no temporary file is left, and the same command completes the sweep. The
    cases take a few seconds each, so waiting for them would take longer."""
    import signal
    import subprocess
    import time

    from test_cores import _alive

    cmd, proc, out, workers = _busy_sweep(
        tmp_path, "t", stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)  # a hang guard; the time is checked below
        elapsed = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 143 and elapsed < 3.0
    assert "Traceback" not in err and "cases done" in err and "(SIGTERM)" in err
    assert not any(_alive(w) for w in workers)
    assert not list(out.rglob("*.tmp"))
    assert sweep_status(out)["missing"] > 0
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert sweep_status(out)["missing"] == 0
