"""The command line on bad input: one message naming what is wrong, exit code 2, no traceback.

Each case goes through ``fuzzyquad.cli.main`` as a user would. Unless a test says otherwise,
compiling the kernels fails the test: bad input is reported before anything is compiled,
run or written.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import fuzzyquad as fq
import fuzzyquad.cli as cli
from fuzzyquad.cli import main

NOT_UTF8 = (
    b"\xff\xfe"  # a UTF-16 byte-order mark: what an editor saving "Unicode" on Windows writes
)
TINY_SPEC = 'name = "tiny"\nduration = 0.5\n[perturbation]\nkind = "noise"\nvalues = [0.0, 0.001]\n'


@pytest.fixture(autouse=True)
def no_compiling(monkeypatch):
    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before the input was checked")
    )


def one_error(capsys, argv, *fragments) -> str:
    """Run ``argv``: exit code 2, one line on stderr starting ``fuzzyquad: error:`` with every
    fragment in it, no traceback, nothing on stdout; returns the line."""
    assert main([str(a) for a in argv]) == cli.EXIT_BAD_INPUT == 2
    out, err = capsys.readouterr()
    assert "Traceback" not in err and out == ""
    assert err.count("\n") == 1 and err.startswith("fuzzyquad: error: "), err
    for f in fragments:
        assert str(f) in err, (f, err)
    return err


def _record(tmp_path) -> str:
    """A real sweep folder's spec.json text (from the tiny spec; no case is run)."""
    from fuzzyquad.sweep import load_spec
    from fuzzyquad.sweep.run import spec_record

    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SPEC)
    spec = load_spec(path)
    return json.dumps(spec_record(spec, spec.cases()), indent=1)


# ---------------------------------------------------------------- 1. files that are not UTF-8
def test_a_preset_that_is_not_utf8_is_named(tmp_path, capsys):
    """A parameter file, also one reached through another's ``base``: the file at fault is named."""
    bad = tmp_path / "robot.toml"
    bad.write_bytes(b'name = "x"\n' + NOT_UTF8)
    one_error(capsys, ["demo", "--config", bad], f"{bad}: not UTF-8 text (byte 0xff at offset 11)")
    child = tmp_path / "child.toml"
    child.write_text('base = "robot.toml"\n')
    one_error(capsys, ["demo", "--config", child], f"{bad}: not UTF-8 text")


def test_a_sweep_spec_that_is_not_utf8_is_named(tmp_path, capsys):
    bad = tmp_path / "spec.toml"
    bad.write_bytes(NOT_UTF8)
    one_error(
        capsys, ["sweep", bad, "--out", tmp_path / "o"], f"{bad}: not UTF-8 text", "sweep spec"
    )
    assert not (tmp_path / "o").exists()


def test_a_result_json_that_is_not_utf8_is_named(tmp_path, capsys):
    """The .json is read first; the .npz beside it is never opened (its bytes do not matter)."""
    (tmp_path / "run.npz").write_bytes(b"whatever")
    (tmp_path / "run.json").write_bytes(NOT_UTF8)
    for command in ("view", "animate"):
        one_error(
            capsys, [command, tmp_path / "run.npz"], f"{tmp_path / 'run.json'}: not UTF-8 text"
        )


def test_a_sweep_record_that_is_not_utf8_is_named(tmp_path, capsys):
    folder = tmp_path / "sweep"
    folder.mkdir()
    (folder / "spec.json").write_bytes(NOT_UTF8)
    one_error(capsys, ["sweep", "--status", folder], f"{folder / 'spec.json'}: not UTF-8 text")
    one_error(capsys, ["sweep-plot", folder], f"{folder / 'spec.json'}: not UTF-8 text")


def test_a_part_file_that_is_not_utf8_counts_as_missing(tmp_path, capsys):
    """A part file is the sweep's own output, rewritten on resume: one that is not UTF-8 is a
    case not done (as a torn one is), not an error."""
    folder = tmp_path / "sweep"
    (folder / "parts").mkdir(parents=True)
    (folder / "spec.json").write_text(_record(tmp_path))
    ids = json.loads((folder / "spec.json").read_text())["case_ids"]
    (folder / "parts" / f"{ids[0]}.json").write_bytes(NOT_UTF8)
    assert main(["sweep", "--status", str(folder), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["done"] == 0 and status["missing"] == len(ids) == 2


@pytest.mark.parametrize("command", [["demo", "--config"], ["sweep"]], ids=["preset", "spec"])
def test_a_folder_given_as_a_file_is_named(command, tmp_path, capsys):
    """It said "no such parameter file" of a folder that exists."""
    one_error(capsys, [*command, tmp_path], f"{tmp_path}: a folder, not a")


# ---------------------------------------------------------------- 2. values of mixed types
@pytest.mark.parametrize(
    "table, message",
    [
        (
            '[parameters]\n"gait.touchdown_speed" = [0.02, "fast"]',
            'parameters.gait.touchdown_speed: values of mixed types: "fast" (string) among numbers [0.02, "fast"]',
        ),
        (
            '[parameters]\n"gait.touchdown_speed" = [0.02, true]',
            "parameters.gait.touchdown_speed: values of mixed types: true (boolean)",
        ),
        (
            "[perturbation]\nmass = [0.0, true]",
            "perturbation.mass: values of mixed types: true (boolean)",
        ),
        (
            '[perturbation]\nkind = "push"\nvalues = [0.0, "50"]',
            'perturbation.values: values of mixed types: "50"',
        ),
        ("[perturbation]\nmass = [true]", "perturbation.mass: expected a finite number, got True"),
        ('duration = "20"', "duration: expected a finite number, got '20'"),
    ],
    ids=[
        "number-string",
        "number-bool",
        "mass-bool",
        "values-string",
        "bool-only",
        "duration-string",
    ],
)
def test_a_spec_value_of_the_wrong_type_is_refused_at_load(table, message, tmp_path, capsys):
    """Spelled as in the file (true, "fast"), since that is what the user looks for in it."""
    spec = tmp_path / "s.toml"
    spec.write_text(
        f'name = "s"\n{table}\n'
        if table.startswith("duration")
        else f'name = "s"\nduration = 5.0\n{table}\n'
    )
    one_error(capsys, ["sweep", spec, "--out", tmp_path / "o"], f"{spec}: {message}")
    assert not (tmp_path / "o").exists()


def test_ints_where_floats_are_expected_are_accepted():
    """TOML writes 1 for 1.0: a grid of ints and floats is one of numbers, and a preset's int a float."""
    from fuzzyquad.sweep import spec_from_dict

    spec = spec_from_dict(
        {
            "duration": 5.0,
            "parameters": {"gait.touchdown_speed": [0, 0.05]},
            "perturbation": {"mass": [0, 0.5]},
        }
    )
    assert dict(spec.perturbation)["mass"] == (0.0, 0.5)
    R_a = fq.load_config("paper").with_overrides({"motor.R_a": 5}).robot.motors.R_a
    assert R_a == (5.0,) * 8 and all(type(r) is float for r in R_a)


@pytest.mark.parametrize(
    "line, replacement, message",
    [
        (
            "mass   = [3.0,  7.0,",
            'mass   = [3.0,  "7.0",',
            "links.mass[1]: expected a number, got str '7.0'",
        ),
        (
            "mass   = [3.0,  7.0,",
            "mass   = [3.0,  true,",
            "links.mass[1]: expected a number, got bool True",
        ),
        ("gravity = 9.81", "gravity = true", "gravity: expected a number, got bool True"),
        ("saturate = false", "saturate = 0", "motor.saturate: expected true or false, got 0"),
    ],
    ids=["string-in-list", "bool-in-list", "bool-number", "int-bool"],
)
def test_a_preset_field_of_the_wrong_type_is_refused(line, replacement, message, tmp_path, capsys):
    from importlib import resources

    text = (resources.files("fuzzyquad") / "presets" / "paper.toml").read_text(encoding="utf-8")
    assert line in text
    path = tmp_path / "robot.toml"
    path.write_text(text.replace(line, replacement, 1))
    one_error(capsys, ["demo", "--config", path], f"{path}: {message}")


# ---------------------------------------------------------------- 3. corrupt sweep folders
CORRUPT = [
    (lambda good: good[: len(good) // 2], "not a sweep record: not JSON"),
    (lambda good: "hello", "not a sweep record: not JSON"),
    (lambda good: "[1, 2]", "not a sweep record: expected a JSON object, got list"),
    (lambda good: '{"name": "x"}', "no 'cases'"),
    (
        lambda good: json.dumps({**json.loads(good), "cases": "2"}),
        "not a sweep record: cases is '2'",
    ),
    (lambda good: json.dumps({**json.loads(good), "cases": 3}), "case_ids are not 3 case ids"),
    (
        lambda good: json.dumps({**json.loads(good), "perturbation": {"noise": 1}}),
        "perturbation is",
    ),
]


@pytest.mark.parametrize(
    "corrupt, message",
    CORRUPT,
    ids=["truncated", "not-json", "list", "missing-keys", "wrong-type", "ids", "axis"],
)
def test_a_corrupt_spec_json_is_one_error_naming_it(corrupt, message, tmp_path, capsys):
    """--status, sweep-plot and a resumed sweep: the record is what says which cases the
    folder should hold, so it is refused, not guessed at; a resumed sweep leaves it as it is
    (it may be another program's file) and says how to go on."""
    folder = tmp_path / "sweep"
    folder.mkdir()
    text = corrupt(_record(tmp_path))
    (folder / "spec.json").write_text(text)
    named = f"{folder / 'spec.json'}: "
    one_error(capsys, ["sweep", "--status", folder], named, message)
    one_error(capsys, ["sweep-plot", folder], named, message)
    one_error(
        capsys,
        ["sweep", tmp_path / "tiny.toml", "--out", folder],
        named,
        message,
        "remove the file, or choose another --out",
    )
    assert (folder / "spec.json").read_text() == text
    assert sorted(p.name for p in folder.iterdir()) == ["spec.json"]


def test_a_folder_that_is_missing_is_a_file_or_holds_a_folder_spec_json(tmp_path, capsys):
    one_error(
        capsys,
        ["sweep", "--status", tmp_path / "none"],
        f"{tmp_path / 'none'}: no such sweep folder",
    )
    one_error(
        capsys, ["sweep-plot", tmp_path / "none"], f"{tmp_path / 'none'}: no such sweep folder"
    )
    assert not (tmp_path / "none").exists()
    file = tmp_path / "f"
    file.write_text("x")
    one_error(capsys, ["sweep", "--status", file], f"{file}: a file, not a sweep folder")
    one_error(capsys, ["sweep-plot", file], f"{file}: a file, not a sweep folder")
    (tmp_path / "d" / "spec.json").mkdir(parents=True)
    one_error(
        capsys,
        ["sweep", "--status", tmp_path / "d"],
        f"{tmp_path / 'd' / 'spec.json'}: a folder, not a",
    )


# ---------------------------------------------------------------- 4. perturbations after the run
@pytest.mark.parametrize(
    "perturbation",
    [
        fq.MassChange(5.0, 1.2),
        fq.MassChange(2.0, 1.2),
        fq.TorquePulse(2.0, 0.15, 100.0),
        fq.TorquePulse(7.0, 0.15, 100.0),
        fq.ForcePulse(2.0, 0.15, 100.0),
    ],
    ids=["mass-after", "mass-at-end", "push-at-end", "push-after", "shove-at-end"],
)
def test_a_perturbation_that_starts_after_the_run_is_refused(perturbation, monkeypatch):
    """Run as asked it would be the unperturbed walk, saved as the perturbed one. Refused
    before anything runs."""
    from fuzzyquad.sim import driver

    monkeypatch.setattr(driver, "_run_native", lambda *a: pytest.fail("the run started"))
    with pytest.raises(
        fq.InputError,
        match=r"starts at t = \S+ s, at or after the end of the run "
        r"\(duration 2 s\): it would never act",
    ):
        fq.simulate("paper", "fuzzy", 2.0, (perturbation,))


def test_a_perturbation_inside_the_run_is_accepted():
    """Just before the end it acts on the last samples, and noise acts from the start."""
    r = fq.simulate("paper", "fuzzy", 0.5, (fq.MassChange(0.45, 1.1), fq.SensorNoise(0.0)))
    assert r.ok and len(r.perturbations) == 2


@pytest.mark.parametrize(
    "command", [["simulate", "mass-40"], ["walk", "--scenario", "push-200", "--output", "o"]]
)
def test_a_scenario_shorter_than_its_perturbation_is_bad_input(
    command, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    one_error(
        capsys,
        [*command, "--duration", "2"],
        "--duration: scenario",
        "starts at t = 3 s",
        "(duration 2 s)",
    )
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- 5. SIGTERM
def test_sigterm_in_process_exits_143_cleans_up_and_restores_the_handler(
    tmp_path, monkeypatch, capsys
):
    """A SIGTERM while a file is being written: the atomic writer removes its temporary file
    (the KeyboardInterrupt path), main returns 143 with one line, and the handler the caller
    had is back (tests call main in this process)."""
    from fuzzyquad._files import write_atomic

    def killed_midway(args):
        def write(fh):
            fh.write(b"half")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises here
            pytest.fail("SIGTERM did not stop the command")

        write_atomic(tmp_path / "out.bin", write)

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(cli, "cmd_demo", killed_midway)
    assert main(["demo"]) == cli.EXIT_TERMINATED == 143
    err = capsys.readouterr().err
    assert err == "fuzzyquad: demo terminated (SIGTERM)\n"
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is before


def test_sigterm_stops_a_margin_search_with_143_and_no_traceback():
    """``margin`` is seconds of work: SIGTERM once its first trial is reported ends it within
    2 s (a run stops between chunks of its loop, the other searches before their next
    trial), with exit code 143 and a line on stderr, no traceback."""
    env = {**os.environ, "PYTHONPATH": str(Path(fq.__file__).parents[1])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "fuzzyquad", "margin", "--json", "--verbose"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = []
        for line in proc.stderr:  # blocks until the search is under way (after any compiling)
            lines.append(line)
            if line.startswith("margin fuzzy"):
                break
        assert lines and lines[-1].startswith("margin fuzzy"), "".join(lines)
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        proc.wait(timeout=10)
        elapsed = time.monotonic() - t0
        rest = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143
    assert elapsed < 2.0
    assert "Traceback" not in rest and "fuzzyquad: margin terminated (SIGTERM)" in rest
    assert proc.stdout.read() == ""  # no margins printed: the command did not finish


# ---------------------------------------------------------------- 6. other bad input
@pytest.mark.parametrize(
    "argv, fragments",
    [
        (["demo", "--config", "nope"], ["unknown preset 'nope'; shipped presets: paper"]),
        (
            ["demo", "--height", "-1"],
            ["--height: expected the rear hip's height above the ground", "got -1.0"],
        ),
        (["demo", "--height", "nan"], ["--height:", "got nan"]),
        (
            ["simulate", "nominal", "--seed", "-1"],
            ["seed: expected a non-negative integer, got -1"],
        ),
        (
            ["simulate", "nominal", "--duration", "0.0001"],
            ["duration: at least one control sample (0.001 s)"],
        ),
        (
            ["reproduce", "--workers", "0", "--out", "r"],
            ["--workers: expected a positive integer, got 0"],
        ),
    ],
    ids=[
        "unknown-preset",
        "height-negative",
        "height-nan",
        "seed-negative",
        "duration-no-sample",
        "workers-0",
    ],
)
def test_bad_options(argv, fragments, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    one_error(capsys, argv, *fragments)
    assert list(tmp_path.iterdir()) == []


def test_an_empty_preset_names_its_first_missing_field(tmp_path, capsys):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    one_error(capsys, ["demo", "--config", empty], f"{empty}: name: missing required key")


def test_sweep_workers_zero_is_bad_input(tmp_path, capsys):
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY_SPEC)
    one_error(
        capsys,
        ["sweep", spec, "--out", tmp_path / "o", "--workers", "0"],
        "--workers: expected a positive",
    )
    assert not (tmp_path / "o").exists()


def test_export_to_a_folder_or_below_a_file(tmp_path, capsys):
    """It said "format: expected 'mjcf' ... got ''" of a folder, and "File exists" below a file."""
    one_error(
        capsys,
        ["export", tmp_path],
        f"output: {str(tmp_path)!r} is a folder; give a file name ending in .xml",
    )
    (tmp_path / "f").write_text("x")
    one_error(
        capsys,
        ["export", tmp_path / "f" / "robot.xml"],
        f"output: {str(tmp_path / 'f')!r} is a file",
    )


def test_a_seed_that_is_not_an_integer_is_an_argparse_error(capsys):
    """argparse's own report (its usage, then one error line), exit code 2, no traceback."""
    with pytest.raises(SystemExit) as exit_info:
        main(["simulate", "nominal", "--seed", "1.5"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (
        err.splitlines()[-1]
        == "fuzzyquad simulate: error: argument --seed: invalid int value: '1.5'"
    )


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("meta", 5, "meta: expected a table"),
        ("events", 5, "events: expected a list"),
        ("seed", "x", "seed: expected a non-negative integer"),
        ("perturbations", [5], "perturbations[0]: expected a table with type"),
        ("meta", {"decimated": "x"}, "meta.decimated: expected a positive integer"),
    ],
    ids=["meta", "events", "seed", "perturbations", "decimated"],
)
def test_a_result_json_with_a_field_of_another_type_is_named(
    field, value, message, tmp_path, capsys
):
    """An edited or foreign result file: these raised TypeError, ValueError or AttributeError
    from deep in the loading, with a traceback and no file named."""
    (tmp_path / "run.npz").write_bytes(
        b"whatever"
    )  # the JSON is checked before the arrays are used
    meta = {
        "format": "fuzzyquad-result-1",
        "status": "ok",
        "controller": "fuzzy",
        "scenario": "custom",
        "seed": 0,
        "params": {},
        "events": [],
        "perturbations": [],
        "meta": {},
    }
    (tmp_path / "run.json").write_text(json.dumps({**meta, field: value}))
    for command in ("view", "animate"):
        one_error(capsys, [command, tmp_path / "run"], f"{tmp_path / 'run.json'}: {message}")


@pytest.mark.parametrize(
    "table, message",
    [
        ("[gait]\nswing_time = 1e300", "gait.swing_time: must be <= 3600, got 1e+300"),
        ("[gait]\nsupport_time = 3600.5", "gait.support_time: must be <= 3600, got 3600.5"),
        (
            "[control]\nsample_time = 1e-300",
            "simulation.violation_window: spans 5e+298 control samples, at most 4096 "
            "allowed (a shorter window or a longer control.sample_time)",
        ),
    ],
    ids=["swing-overflow", "support-beyond-an-hour", "window-of-1e298-samples"],
)
def test_absurd_times_in_a_preset_are_named_with_the_file(table, message, tmp_path, capsys):
    """A swing of 1e300 s overflowed the swing's polynomial (OverflowError, exit 1) once the run
    began; a phase longer than the longest run (an hour) never ends in it. The window check
    printed a 299-digit count and no file, and advised the opposite of what fixes it."""
    path = tmp_path / "robot.toml"
    path.write_text(f'base = "paper"\n{table}\n')
    one_error(
        capsys, ["simulate", "nominal", "--config", path, "--duration", "0.1"], f"{path}: {message}"
    )


# ---------------------------------------------------------------- more of the tester's probes
def test_a_gear_ratio_of_infinities_is_refused():
    """W = "inf:inf" was accepted: inf/inf is NaN, and NaN is not 'inconsistent' with any N."""
    with pytest.raises(
        fq.ConfigError, match=r"motor\.W: both sides of 'inf:inf' must be finite numbers > 0"
    ):
        fq.load_robot("paper", overrides={"motor.W": "inf:inf"})


def test_base_chains(tmp_path):
    """A chain of twelve distinct files loads (it was called circular past nine); a real
    cycle names its files; a missing base names the file that names it and where it was
    looked for; a relative base is looked for beside its file, not in the working
    directory."""
    for i in range(11):
        (tmp_path / f"c{i}.toml").write_text(f'base = "c{i + 1}.toml"\n')
    (tmp_path / "c11.toml").write_text('base = "paper"\nname = "end of the chain"\n')
    assert fq.load_robot(tmp_path / "c0.toml").name == "end of the chain"
    (tmp_path / "a.toml").write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(
        fq.ConfigError,
        match=r"b.toml: base: circular chain of base files: .*a.toml -> .*b.toml "
        r"-> a.toml",
    ):
        fq.load_robot(tmp_path / "a.toml")
    (tmp_path / "m.toml").write_text('base = "missing.toml"\n')
    with pytest.raises(
        fq.ConfigError, match=r"m.toml: base: no such parameter file 'missing.toml'"
    ):
        fq.load_robot(tmp_path / "m.toml")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "rel.toml").write_text('base = "c11.toml"\n')  # c11.toml is one folder up
    with pytest.raises(
        fq.ConfigError, match=r"rel.toml: base: no such parameter file 'c11.toml' \(looked for "
    ):
        fq.load_robot(tmp_path / "sub" / "rel.toml")
    (tmp_path / "sub" / "up.toml").write_text('base = "../c11.toml"\n')
    assert fq.load_robot(tmp_path / "sub" / "up.toml").name == "end of the chain"
    deep = tmp_path / "deep"
    deep.mkdir()
    for i in range(40):
        (deep / f"d{i}.toml").write_text(f'base = "d{i + 1}.toml"\n')
    (deep / "d40.toml").write_text('base = "paper"\n')
    with pytest.raises(fq.ConfigError, match="a chain of more than 32 base files"):
        fq.load_robot(deep / "d0.toml")


def test_a_mass_change_that_breaks_the_plant_names_the_perturbation(monkeypatch):
    """MassChange(factor=1e308) failed part way through the run, naming the preset; now it is
    refused before the loop starts (the loop is made to fail if it runs)."""
    from fuzzyquad.sim import driver

    monkeypatch.setattr(driver, "run_segment_k", lambda *a: pytest.fail("the loop ran"))
    with pytest.raises(
        fq.InputError,
        match=r"perturbations: MassChange\(time=3.0, factor=1e\+308.*makes the plant "
        r"invalid: .*links.mass\[8\]: must be finite",
    ):
        fq.simulate("paper", "fuzzy", 4.0, (fq.MassChange(3.0, 1e308),))


def test_reach_error_prints_ends_that_differ():
    """A thigh of 1e6 m and a shank of 1 mm: the reach's two ends printed as '1e+06 m and
    1e+06 m'; they get as many digits as tell them apart."""
    lengths = list(fq.load_robot("paper").links.length)
    lengths[1], lengths[0] = 1e6, 1e-3  # leg A: thigh link 1, shank link 0 (model.layout.LEG_LINKS)
    robot = fq.load_robot("paper", overrides={"links.length": lengths})
    with pytest.raises(fq.ReachError, match=r"strictly between 999999\.999 m and 1000000 m"):
        fq.model.leg_ik(robot, "A", (0.0, 1.0), (0.0, 0.0))


def test_a_scheduler_address_is_checked_before_anything_is_written(tmp_path, capsys, monkeypatch):
    """'not a url' raised ValueError after the sweep's folder was written; an unreachable
    scheduler said 'error: : Timed out'. Both are one message naming the address, and no
    folder is left: the address is checked with the other input, the connection tried
    before the folder is made (after the kernels are loaded; Dask's connect timeout set to
    1 s here)."""
    from conftest import require_module

    require_module("dask.distributed")
    import dask

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(TINY_SPEC)
    one_error(
        capsys,
        ["sweep", "s.toml", "--scheduler", "not a url"],
        "--scheduler: 'not a url' is not a Dask scheduler address",
    )
    monkeypatch.setattr(cli, "_compile_first", lambda quiet: None)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["sweep", "s.toml", "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert (
        "--scheduler tcp://127.0.0.1:9: no Dask scheduler answers there" in err
        and "Traceback" not in err
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.parametrize("command", ["animate", "view"])
def test_an_output_below_a_file_is_refused_before_rendering(command, tmp_path, capsys, monkeypatch):
    """animate rendered every frame before it failed on its output path; both commands now
    check the path with the other input (rendering is made to fail if it starts)."""
    from fuzzyquad.report import animation, viewer

    monkeypatch.setattr(animation, "animate", lambda *a, **k: pytest.fail("rendered"))
    monkeypatch.setattr(viewer, "write_viewer", lambda *a, **k: pytest.fail("rendered"))
    (tmp_path / "afile").write_text("")
    one_error(
        capsys,
        [command, tmp_path / "run", "--output", tmp_path / "afile" / "x.gif"],
        "--output: ",
        "is a file, not a folder",
    )
    one_error(
        capsys, [command, tmp_path / "run", "--output", tmp_path], "--output: ", "is a folder"
    )
