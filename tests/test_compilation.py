"""The first compilation split over two processes (fuzzyquad.sim.compilation).

The split only pays if each process compiles its own share: the kernels the helper and
the main process call from Python must have the types the loop gives them, or the loop
compiles them again. The cold test below runs the command line on an empty cache, with
numba's compile events recorded in the main process, and then checks that a later
process compiles nothing and walks bit for bit as this one does (code compiled in two
processes and linked together must not mix up two functions).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.sim import compilation as P

_WARM_SCRIPT = """
import json, sys
import numpy as np
from numba.core import event
with event.install_recorder("numba:compile") as rec:
    import fuzzyquad as fq
    r = fq.run_scenario("nominal")
np.save(sys.argv[1], r.q)
print("COMPILED " + json.dumps({"status": r.status, "compiles": sum(1 for _, ev in rec.buffer if ev.is_start)}))
"""

#: Compiled by the helper (the controller and the derived quantities), never in the main
#: process (``fuzzy_gains_k`` is compiled in both: each builds a controller, whose
#: constructor evaluates the bank at zero).
HELPER_KERNELS = {
    "control_k",
    "reconstruct_base_k",
    "internal_forces_k",
    "limited_voltages_k",
    "minimum_norm_voltages_k",
    "fit_accelerations_k",
    "min_norm_qp_k",
    "_geometry_batch_k",
    "zmp_multibody_k",
}


def _last_json(stdout: str) -> dict:
    line = [x for x in stdout.splitlines() if x.startswith("COMPILED ")][-1]
    return json.loads(line[len("COMPILED ") :])


@pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the helper is forked on Linux only"
)
def test_cold_command_line_compiles_in_two_processes_and_later_runs_load_it(tmp_path):
    """The command line on an empty cache: this session's own first run where it started on
    one (conftest.py), else a run on an empty cache of this test's."""
    import conftest

    from fuzzyquad.cli import _COMPILE_NOTICE

    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    cold = conftest.COLD_RUN
    if cold is None:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
        env.pop("FUZZYQUAD_CACHE_DIR", None)  # it would take precedence over NUMBA_CACHE_DIR
        cold = conftest.cold_command_line(env)
    assert cold.returncode == 0, cold.stderr[-3000:]
    res = _last_json(cold.stdout)
    assert res["code"] == 0
    names = set(res["names"])
    # the main process's share: the projection and impact map, RK4, the loop itself
    assert {
        "project_k",
        "impact_k",
        "rkn4_step_k",
        "reduced_dynamics_k",
        "integrate_sample_k",
        "run_segment_k",
    } <= names
    assert names.isdisjoint(HELPER_KERNELS), sorted(names & HELPER_KERNELS)
    # each once: a kernel called from Python with other types than the loop's would be
    # compiled again when the loop is (the nominal run compiles 71 of the package's kernels,
    # two more than with RK4: stance_accelerations_k and _known_position_k)
    twice = sorted(n for n in names if res["names"].count(n) > 1)
    assert twice == []
    assert (
        cold.stderr.count(_COMPILE_NOTICE) == 1
    )  # said once, by the main process, before the fork

    q_file = tmp_path / "q.npy"
    warm = subprocess.run(
        [sys.executable, "-c", _WARM_SCRIPT, str(q_file)],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert warm.returncode == 0, warm.stderr[-3000:]
    res = _last_json(warm.stdout)
    assert res == {"status": "ok", "compiles": 0}
    # the same walk as this process's, compiled in one process (or by an earlier precompile)
    mine = fq.run_scenario("nominal")
    assert np.array_equal(np.load(q_file), mine.q)


def test_precompile_does_nothing_when_the_loop_is_cached():
    fq.simulate("paper", "fuzzy", 0.01)  # the loop is in this suite's cache now
    assert P.loop_is_cached()
    called = []
    out = P.precompile(on_compile=lambda: called.append(1))
    assert out["compiled"] is False and out["processes"] == 0 and called == []


@pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the helper is forked on Linux only"
)
def test_forced_precompile_on_a_filled_cache_forks_the_helper(monkeypatch):
    """Where this process may fork (forced here: whether the suite has left a thread alive is
    not this test's business), two processes load their shares from the filled cache and the
    helper exits 0 (about a second)."""
    fq.simulate("paper", "fuzzy", 0.01)
    monkeypatch.setattr(P, "_can_fork", lambda: True)
    out = P.precompile(2, force=True)
    assert out["compiled"] is True
    assert out["processes"] == 2 and out["helper_exit"] == 0


def test_forced_precompile_where_it_cannot_fork_loads_in_one_process(monkeypatch):
    """Where it may not fork (not Linux, a daemonic process, another thread), two processes
    asked for are one: no helper, no helper_exit."""
    fq.simulate("paper", "fuzzy", 0.01)
    monkeypatch.setattr(P, "_can_fork", lambda: False)
    out = P.precompile(2, force=True)
    assert out["compiled"] is True and out["processes"] == 1 and "helper_exit" not in out


def test_another_thread_forbids_the_fork():
    """A thread alive could hold a lock the forked helper would wait for: no fork then."""
    import threading

    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert P._can_fork() is False
    finally:
        stop.set()
        thread.join()


@pytest.mark.parametrize(
    "argv, runs",
    [
        (["simulate", "nominal"], True),
        (["walk"], True),
        (["reproduce"], True),
        (["sweep", "spec.toml"], True),
        (["simulate", "nominal", "--engine", "mujoco"], False),
        (["sweep", "--status", "folder"], False),
        (["demo"], False),
        (["export", "robot.xml"], False),
    ],
)
def test_which_commands_compile_the_loop_first(argv, runs):
    from fuzzyquad.cli import _runs_loop, build_parser

    assert _runs_loop(build_parser().parse_args(argv)) is runs


def test_command_line_names_a_bad_process_count_before_running(monkeypatch, capsys):
    from fuzzyquad.cli import EXIT_BAD_INPUT, main

    monkeypatch.setenv(P.PROCESSES_VARIABLE, "3")
    assert main(["simulate", "nominal", "--duration", "0.01"]) == EXIT_BAD_INPUT
    assert f"fuzzyquad: error: {P.PROCESSES_VARIABLE}: expected 1 or 2" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, named",
    [
        (["simulate", "no-such-scenario"], "no-such-scenario"),
        (["simulate", "nominal", "--figures"], "--figures: needs --out"),
        (["simulate", "nominal", "--duration", "-1"], "duration: must be a positive number"),
        (["simulate", "nominal", "--seed", "-1"], "seed: expected a non-negative integer"),
        (
            ["walk", "--controllers", "fuzzy,pid"],
            "--controllers: expected fuzzy and/or backstepping, got 'pid'",
        ),
        (["margin", "--duration", "3"], "duration: must exceed 3.15 s"),
        (["reproduce", "--workers", "0"], "--workers: expected a positive integer"),
        (["sweep"], "give a SPEC.toml"),
        (
            ["sweep", "examples/sweep-mass-push.toml", "--workers", "0"],
            "--workers: expected a positive integer",
        ),
    ],
)
def test_command_line_checks_its_input_before_compiling_or_writing(
    monkeypatch, tmp_path, capsys, argv, named
):
    """Bad input is one error line and exit 2, before the first compilation (which takes
    about half a minute on an empty cache) and before any folder is made."""
    from fuzzyquad import cli

    monkeypatch.chdir(
        Path(__file__).resolve().parents[1] if "examples/" in " ".join(argv) else tmp_path
    )
    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before checking the input")
    )
    before = set(Path.cwd().iterdir())
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err
    assert set(Path.cwd().iterdir()) == before


def test_command_line_names_a_missing_optional_package_before_compiling(
    monkeypatch, tmp_path, capsys
):
    """``--engine mujoco`` without MuJoCo and a sweep without pyarrow: exit 2 at once, saying
    which extra to install (and the library's calls raise the same before running)."""
    import sys

    from fuzzyquad import cli
    from fuzzyquad.sweep import load_spec, run_sweep

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before checking the input")
    )
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert cli.main(["walk", "--engine", "mujoco"]) == cli.EXIT_BAD_INPUT
    assert 'pip install "fuzzyquad[mujoco]"' in capsys.readouterr().err
    with pytest.raises(fq.InputError, match="mujoco"):
        fq.simulate("paper", "fuzzy", 0.01, engine="mujoco")
    spec = str(Path(__file__).resolve().parents[1] / "examples" / "sweep-mass-push.toml")
    assert cli.main(["sweep", spec, "--out", "s"]) == cli.EXIT_BAD_INPUT
    assert 'pip install "fuzzyquad[sweep]"' in capsys.readouterr().err
    with pytest.raises(fq.InputError, match="pyarrow"):
        run_sweep(load_spec(spec), tmp_path / "s")
    assert list(tmp_path.iterdir()) == []


def test_an_analysis_that_cannot_be_carried_out_exits_1(monkeypatch, capsys):
    """A failed analysis (here the stride map's run, simulated by the analysis raising) is not
    bad input: exit 1, the message on stderr."""
    from fuzzyquad import cli, stability

    def failing(*args, **kwargs):
        raise fq.AnalysisError("analyze: the stride map's run failed: fell at t = 1.2 s")

    monkeypatch.setattr(stability, "analyze", failing)
    assert cli.main(["poincare", "--quiet"]) == cli.EXIT_RUN_FAILED
    assert "fuzzyquad: failed: analyze: the stride map's run failed" in capsys.readouterr().err


@pytest.mark.parametrize("processes", [0, 3, True, "2"])
def test_precompile_rejects_a_bad_process_count(processes):
    with pytest.raises(fq.InputError, match="processes"):
        P.precompile(processes)


@pytest.mark.parametrize("value", ["0", "3", "two"])
def test_a_bad_process_count_in_the_environment_is_named(monkeypatch, value):
    monkeypatch.setenv(P.PROCESSES_VARIABLE, value)
    with pytest.raises(fq.InputError, match=P.PROCESSES_VARIABLE):
        P.precompile()


def test_the_private_numba_counter_it_moves_is_there():
    """The forked helper moves numba's process-wide counter of function ids
    (``numba.core.bytecode.FunctionIdentity._unique_ids``, a private attribute; the pins in
    constraints.txt and pyproject.toml say so) so that its functions' names cannot be the
    parent's. On the installed numba it must be there and be moved: after the move the next
    id is the helper's base, 10**12 (in a new process, to leave this one's counter alone)."""
    script = (
        "from numba.core.bytecode import FunctionIdentity as F\n"
        "from fuzzyquad.sim import compilation as P\n"
        "assert P._function_ids() is F\n"
        "assert P._separate_function_ids()\n"
        "print(next(F._unique_ids))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert int(done.stdout) == P._HELPER_ID_BASE == 10**12
