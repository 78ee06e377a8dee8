"""The command line: the demo's numbers and JSON, export, every command through main(), the
checks of every option, the exit codes, and docs/cli.md against the parser."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.cli import main


def test_demo_json(capsys):
    assert main(["demo", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["total_mass_kg"] == pytest.approx(54.0)
    feet = np.array(list(res["standing_pose"]["foot_positions_m"].values()))
    np.testing.assert_allclose(feet[:, 1], 0.0, atol=1e-12)  # all feet on the ground
    np.testing.assert_allclose(feet[:, 0], [0, 0, 1, 1], atol=1e-12)  # under the hips
    # cond(M) of the standing pose at 1.05 m: 231.08 links only, 224.05 with the rotors (measured
    # with this preset; a change of the model's inertia or of the pose moves them)
    assert res["mass_matrix_condition_number"] == pytest.approx(231.083, rel=1e-5)
    assert res["mass_matrix_with_rotors_condition_number"] == pytest.approx(224.050, rel=1e-5)
    assert sum(res["holding_normal_forces_N"].values()) == pytest.approx(54.0 * 9.81, rel=1e-9)


def test_demo_text_and_module_entry_point():
    out = subprocess.run(
        [sys.executable, "-m", "fuzzyquad", "demo"], capture_output=True, text=True, check=True
    )
    assert "total mass        : 54.000 kg" in out.stdout and "cond(M)" in out.stdout


def test_export_and_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path / "r.xml")]) == 0
    assert (tmp_path / "r.xml").read_text().startswith("<mujoco")
    assert main(["demo", "--preset", "nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err


# ---------------------------------------------------------------- walk: the main job
def _size(folder):
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def test_walk_writes_compact_results_and_exits_zero(tmp_path, capsys):
    """`fuzzyquad walk`: both controllers, 20 s, the results (npz + json), a summary and
    the figures, all prefixed by the scenario; no CSV by default; under 30 MB (measured
    21 MB: the recorded arrays only, the derived ones are recomputed on loading)."""
    out = tmp_path / "out"
    assert main(["walk", "--output", str(out), "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir())
    for stem in ("nominal_fuzzy", "nominal_backstepping"):
        assert f"{stem}.npz" in names and f"{stem}.json" in names
    assert "nominal_summary.json" in names
    assert not [n for n in names if n.endswith(".csv")]
    figures = [n for n in names if n.endswith(".png")]
    assert len(figures) == 6 and all(n.startswith("nominal_") for n in figures)
    assert _size(out) < 30e6
    summary = json.loads((out / "nominal_summary.json").read_text())
    assert summary["failed"] == [] and summary["runs"]["fuzzy"]["status"] == "ok"
    assert "status ok" in capsys.readouterr().out


def test_walk_on_a_failing_configuration_exits_nonzero(tmp_path, capsys):
    """A TOML config whose run fails (minimum-norm internal forces slip at 1.4 s): exit code
    1, the failing results still written, the failure named on stderr; --csv writes the
    time series with nine significant digits and the stance as 0/1."""
    toml = tmp_path / "min-norm.toml"
    toml.write_text('base = "paper"\nname = "min-norm"\n[control]\ninternal_forces = "min_norm"\n')
    out = tmp_path / "out"
    code = main(
        [
            "walk",
            "--config",
            str(toml),
            "--duration",
            "2",
            "--controllers",
            "fuzzy",
            "--csv",
            "--output",
            str(out),
            "--quiet",
        ]
    )
    assert code == 1
    captured = capsys.readouterr()
    assert "run failed: fuzzy" in captured.err and "FAILED" in captured.out
    r = fq.load_result(out / "nominal_fuzzy")
    assert r.status == "slipped" and r.t[-1] < 2.0
    header, first = (out / "nominal_fuzzy.csv").read_text().splitlines()[:2]
    cols = header.split(",")
    values = first.split(",")
    assert cols[-4:] == ["stance_A", "stance_B", "stance_C", "stance_D"] and values[-4:] == [
        "1",
        "1",
        "1",
        "1",
    ]
    digits = [v.lstrip("-").split("e")[0].replace(".", "").lstrip("0") for v in values[:-4]]
    assert max(len(d) for d in digits) == 9  # %.9g


def test_config_option_and_its_alias(tmp_path, capsys):
    assert main(["demo", "--config", "paper-literal", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["config"] == "paper-literal"
    assert main(["demo", "--preset", "paper-literal", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["config"] == "paper-literal"
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper"\n[simulation]\nviolation_time = -1\n')
    assert main(["walk", "--config", str(bad), "--output", str(tmp_path / "o")]) == 2
    assert "simulation.violation_time" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # rejected before anything ran
    assert main(["walk", "--scenario", "mass-99", "--output", str(tmp_path / "o")]) == 2


# ---------------------------------------------------------------- stability commands
@pytest.mark.parametrize(
    "option, value", [("--step", "0"), ("--step", "nan"), ("--mass", "-1.5"), ("--mass", "inf")]
)
def test_poincare_options_are_checked_before_compiling(option, value, monkeypatch, capsys):
    import fuzzyquad.cli as cli

    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before checking the input")
    )
    assert main(["poincare", option, value, "--quiet"]) == 2
    assert option in capsys.readouterr().err


def test_poincare_json(capsys):
    assert main(["poincare", "--json", "--controller", "backstepping"]) == 0
    res = json.loads(capsys.readouterr().out)
    for key in (
        "dimension",
        "fixed_point",
        "fixed_point_residual",
        "eigenvalues",
        "spectral_radius",
        "jacobian_max_rel_diff",
        "fd_step_sweep",
    ):
        assert key in res, key
    assert (
        res["dimension"] == 9 and len(res["eigenvalues"]) == 9 and len(res["eigenvalues"][0]) == 2
    )
    assert res["fixed_point_residual"] < 1e-8 and res["spectral_radius"] == pytest.approx(
        0.1703, abs=1e-3
    )
    assert len(res["fd_step_sweep"]) >= 4


def test_margin_json(capsys):
    """The margins of fixed-gain backstepping, bracketed by bisection: mass +560.5% / +561.5%
    (foot_lifted at 5.137 s), push 285.2 / 289.1 N m (slipped at 3.057 s), noise 0.0625 /
    0.0664 (foot_lifted at 6.007 s), measured on the unilateral ground (on the bilateral
    one: +462.9% / +463.9%, the same push bracket, noise 0.0195 / 0.0234, each slipped).

    Asserted exactly: a bisection on [0, bound] only halves intervals, so every point it
    tries is bound * k / 2**n, a binary fraction computed without round-off, and the runs are
    deterministic. The only way these numbers move is a trial whose verdict changes, which
    moves a bracket end by at least the final bracket's width (0.0098, 3.9 N m, 0.0039):
    the change this test is here to see."""
    argv = ["margin", "--json", "--controller", "backstepping", "--phases", "0", "--seeds", "0"]
    # the paper's point: the push at t = 3 s in the scenarios' direction, the noise of seed 0;
    # bisection alone (the levels checked below the brackets: test_margins.py)
    assert main([*argv, "--signs", "1", "--checks", "0"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["controller"] == "backstepping" and res["config"] == "paper"
    got = {
        kind: (res[kind]["survived"], res[kind]["failed"], res[kind]["reason"])
        for kind in ("mass", "push", "noise")
    }
    assert got == {
        "mass": (10.0 * 574 / 1024, 10.0 * 575 / 1024, "foot_lifted at t = 5.137 s"),
        "push": (1000.0 * 73 / 256, 1000.0 * 74 / 256, "slipped at t = 3.057 s"),
        "noise": (0.5 * 16 / 128, 0.5 * 17 / 128, "foot_lifted at t = 6.007 s"),
    }
    for kind in ("mass", "push", "noise"):  # each bracket within its search's tolerance
        m = res[kind]
        assert m["failed"] - m["survived"] <= m["tolerance"] and not m["bound_reached"]
        assert m["margin"] == m["survived"] and m["checks"] == 0
    assert res["push"]["points"][0]["onset"] == 3.0 and res["push"]["points"][0]["phase"] is None


def test_margin_of_one_quantity_by_phase_json(capsys):
    """``fuzzyquad margin --quantity push --phases N --json``: the margin, the quantity,
    one point per onset and sign (phase, survived, failed, reason), the worst phase,
    whether every point was monotone, and the run settings. One onset per cycle (the
    third cycle's start), both signs: 210.9 N m with the scenarios' sign, 93.75 N m
    against it (195.3 and 74.2 N m on the bilateral ground; test_margins.py has the
    two-onset case)."""
    assert main(["margin", "--quantity", "push", "--phases", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"margin", "quantity", "points", "worst_phase", "monotone"} <= set(res)
    assert {"config", "controller", "phases", "signs", "pulse_s", "after_s", "tolerance"} <= set(
        res
    )
    assert res["quantity"] == "push" and res["phases"] == 1 and res["monotone"] is True
    assert res["kind"] == "torque" and res["unit"] == "N m"
    assert [(p["phase"], p["sign"]) for p in res["points"]] == [(0.0, 1.0), (0.0, -1.0)]
    for p in res["points"]:
        assert {"phase", "survived", "failed", "reason"} <= set(p)
    assert [p["survived"] for p in res["points"]] == [210.9375, 93.75]
    assert res["margin"] == 93.75 and res["worst_phase"] == 0.0
    assert res["signs"] == [1.0, -1.0]
    assert main(["margin", "--quantity", "mass", "--phases", "4"]) == 2
    assert "--phases" in capsys.readouterr().err
    assert main(["margin", "--quantity", "push", "--phases", "-1"]) == 2
    assert main(["margin", "--quantity", "push", "--signs", "2"]) == 2
    assert "--signs" in capsys.readouterr().err
    assert main(["margin", "--quantity", "noise", "--kind", "force"]) == 2
    assert "--kind" in capsys.readouterr().err
    assert main(["margin", "--quantity", "push", "--checks", "-1"]) == 2
    assert "--checks" in capsys.readouterr().err


def test_margin_push_over_16_phases_prints_the_listed_keys(capsys, monkeypatch):
    """``fuzzyquad margin --quantity push --phases 16 --json`` (the issue's command, the
    API's defaults): ``margin``, ``quantity``, ``points`` (objects with ``phase``,
    ``survived``, ``failed``, ``reason``), ``worst_phase``, ``monotone`` and the run
    settings. A stand-in plant that fails pushes above 100 + 10 j N m at the j-th onset
    (the scenarios' sign) and half that against it, so that the keys and the choice of
    the worst point are checked, not the model (test_margins.py checks the model)."""
    import importlib

    margins_module = importlib.import_module("fuzzyquad.stability.margins")
    cycle = fq.load_config("paper").gait.cycle_time

    class Run:
        def __init__(self, ok, t):
            self.ok, self.status, self.t = ok, "ok" if ok else "slipped", np.array([t])

    def fake(cfg, controller, duration, perturbations=(), seed=0):
        if not perturbations:
            return Run(True, duration)
        (pulse,) = perturbations
        j = round((pulse.start / cycle - 2) * 16)
        limit = (100.0 + 10.0 * j) * (1.0 if pulse.torque > 0 else 0.5)
        return Run(abs(pulse.torque) <= limit, pulse.start + 0.1)

    monkeypatch.setattr(margins_module, "simulate", fake)
    argv = ["margin", "--quantity", "push", "--phases", "16", "--kind", "torque", "--json"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"margin", "quantity", "points", "worst_phase", "monotone"} <= set(res)
    assert {"config", "controller", "kind", "phases", "signs", "pulse_s", "after_s"} <= set(res)
    assert {"tolerance", "bound", "evaluations", "settle_cycles", "checks", "unit"} <= set(res)
    assert len(res["points"]) == 32 and res["phases"] == 16 and res["quantity"] == "push"
    for p in res["points"]:
        assert {"phase", "survived", "failed", "reason"} <= set(p)
    assert [p["phase"] for p in res["points"][:16]] == [j / 16 for j in range(16)]
    # the worst: the first onset against the scenarios' sign, 50 N m (to the 5 N m tolerance)
    assert res["worst_phase"] == 0.0 and res["worst"]["sign"] == -1.0
    assert 45.0 <= res["margin"] <= 50.0 < res["failed"] <= 55.0 and res["monotone"] is True


_NOTICE_SCRIPT = """
import sys
from pathlib import Path
import numba as nb
from fuzzyquad import cli
cli.announce_compilation()
cli.announce_compilation()  # registering twice must not print twice
if sys.argv[1] == "compile":
    @nb.njit
    def first(x):
        return x + 1

    @nb.njit
    def second(x):
        return x * 2

    assert first(1) == 2 and second(2) == 4
"""


@pytest.mark.parametrize("what, expected", [("compile", 1), ("nothing", 0)])
def test_compilation_notice_once_per_process_and_only_when_compiling(what, expected):
    # The first run after install compiles for tens of seconds with no output; numba's first
    # compile event in a process is announced on stderr, once (two functions compiled here),
    # and a process that compiles nothing says nothing.
    from fuzzyquad.cli import _COMPILE_NOTICE

    run = subprocess.run(
        [sys.executable, "-c", _NOTICE_SCRIPT, what], capture_output=True, text=True, check=True
    )
    assert run.stderr.count(_COMPILE_NOTICE) == expected


def _main_json(argv):
    """``main(argv)`` with --json outside a test's capsys (module fixtures): code, output."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, json.loads(out.getvalue())


@pytest.fixture(scope="module")
def saved_walk(tmp_path_factory):
    """``simulate nominal --duration 0.5 --out DIR``: 0.5 s of the walk, saved (the result
    the animate and view tests read)."""
    out = tmp_path_factory.mktemp("simulate") / "o"
    code, res = _main_json(
        ["simulate", "nominal", "--duration", "0.5", "--out", str(out), "--json"]
    )
    return out, code, res


def test_simulate_out_lists_every_file_it_writes(saved_walk):
    """simulate --out writes the result (npz + json) and the summary, and names all three."""
    out, code, res = saved_walk
    assert code == 0 and res["status"] == "ok" and res["ended_s"] == 0.5
    assert (
        sorted(Path(w).name for w in res["written"])
        == sorted(p.name for p in out.iterdir())
        == ["nominal_fuzzy.json", "nominal_fuzzy.npz", "nominal_fuzzy_summary.json"]
    )


def test_animate_and_view_a_saved_result(saved_walk, tmp_path, capsys):
    """animate and view through main(): by default beside the result, the GIF with one frame
    per 1/fps s of simulated time (0.5 s at 4 fps: t = 0, 0.25, 0.5), the viewer a page
    that needs nothing from the network; with --output where it says."""
    from PIL import Image

    from fuzzyquad.report.animation import frame_indices

    out, _, _ = saved_walk
    stem = out / "nominal_fuzzy"
    assert main(["animate", str(stem) + ".npz", "--fps", "4", "--json"]) == 0
    written = json.loads(capsys.readouterr().out)["written"]
    assert written[0] == str(stem) + ".gif" and set(written) <= {
        str(stem) + ".gif",
        str(stem) + ".mp4",  # with ffmpeg
    }
    r = fq.load_result(stem)
    assert frame_indices(r, 4.0).tolist() == [0, 250, 500]
    with Image.open(written[0]) as im:
        assert im.n_frames == 3
    assert main(["view", str(stem), "--output", str(tmp_path / "v" / "walk.html")]) == 0
    assert capsys.readouterr().out == f"wrote {tmp_path / 'v' / 'walk.html'}\n"
    page = (tmp_path / "v" / "walk.html").read_text()
    assert page.lstrip().lower().startswith("<!doctype html") and "https://" not in page
    assert main(["view", str(stem) + ".json", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["written"] == [str(stem) + ".html"]


def test_ctrl_c_in_any_command_exits_130(monkeypatch, capsys):
    """A KeyboardInterrupt that no command turns into its own message ends main() with
    130 (128 + SIGINT) and a line on stderr, not a traceback."""
    import fuzzyquad.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_demo", interrupted)
    assert main(["demo", "--json"]) == cli.EXIT_INTERRUPTED == 130
    assert "demo interrupted" in capsys.readouterr().err


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"fuzzyquad {fq.__version__}"


@pytest.mark.parametrize("fps", ["-1", "0", "nan", "inf", "1e6", "100.5"])
def test_animate_fps_is_checked_before_anything_is_read_or_drawn(
    fps, tmp_path, monkeypatch, capsys
):
    """A negative rate drew one frame per sample, zero divided by zero; above 100 frames per
    simulated second a GIF cannot play them (its delays are hundredths of a second). The
    result named does not exist: the message is about --fps, so the rate was checked first."""
    import fuzzyquad.report.animation as animation

    monkeypatch.setattr(animation, "_draw", lambda *a, **k: pytest.fail("drew a frame"))
    assert main(["animate", str(tmp_path / "none.npz"), "--fps", fps]) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        "fuzzyquad: error: --fps: expected frames per simulated second above 0 and at most 100"
    )
    assert err.count("\n") == 1
    with pytest.raises(
        fq.InputError, match=r"^fps: expected frames"
    ):  # the API: before the result is touched
        animation.animate(None, tmp_path / "x.gif", fps=float(fps))
    from fuzzyquad.report.viewer import write_viewer

    with pytest.raises(fq.InputError, match=r"^fps: expected frames"):
        write_viewer(None, tmp_path / "x.html", fps=float(fps))
    assert list(tmp_path.iterdir()) == []


def test_walk_duration_beyond_an_hour_is_bad_input(tmp_path, monkeypatch, capsys):
    import fuzzyquad.cli as cli

    monkeypatch.setattr(
        cli, "_compile_first", lambda quiet: pytest.fail("compiled before checking the input")
    )
    assert main(["walk", "--duration", "1e9", "--output", str(tmp_path / "o")]) == 2
    assert "duration: at most 3600 s" in capsys.readouterr().err
    assert main(["simulate", "nominal", "--duration", "3601", "--config", "paper"]) == 2
    assert "duration: at most 3600 s" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- every option checked first
#: A file where the tests below give a folder (a path "under" it cannot be made either).
FILE = "a-file"

#: (argv, the start of the message): every command's numeric and path options with a bad
#: value; {tmp} is the test's folder, which holds only FILE.
BAD_OPTIONS = [
    (["walk", "--duration", "0"], "--duration: must be a positive number"),
    (["walk", "--duration", "nan"], "--duration: must be a positive number"),
    (["walk", "--duration", "3601"], "--duration: at most 3600 s"),
    (["walk", "--seed", "-1"], "--seed: expected a non-negative integer"),
    (["walk", "--controllers", "fuzzy,fuzzy"], "--controllers: fuzzy given twice"),
    (["walk", "--controllers", ""], "--controllers: expected fuzzy and/or backstepping"),
    (["walk", "--output", "{tmp}/a-file"], "--output: '{tmp}/a-file' is a file"),
    (["walk", "--output", "{tmp}/a-file/o"], "--output: '{tmp}/a-file' is a file"),
    (["walk", "--scenario", "nope"], "--scenario: unknown 'nope'; known: nominal"),
    (["walk", "--config", "{tmp}/a-file"], "{tmp}/a-file"),
    (["simulate", "nominal", "--duration", "inf"], "--duration: must be a positive number"),
    (["simulate", "nominal", "--duration", "1e-5"], "--duration: at least one control sample"),
    (["simulate", "mass-40", "--duration", "2"], "--duration: scenario mass-40"),
    (["simulate", "nominal", "--seed", "-2"], "--seed: expected a non-negative integer"),
    (["simulate", "nominal", "--out", "{tmp}/a-file"], "--out: '{tmp}/a-file' is a file"),
    (["bench", "--config", "nope"], "unknown preset 'nope'"),
    (["demo", "--height", "0"], "--height: expected the rear hip's height"),
    (["demo", "--height", "nan"], "--height: expected the rear hip's height"),
    (["export", "{tmp}"], "output: '{tmp}' is a folder"),
    (["export", "{tmp}/robot.txt"], "output: '{tmp}/robot.txt': expected a name ending in .xml"),
    (["export", "{tmp}/a-file/robot.xml"], "output: '{tmp}/a-file' is a file"),
    (["poincare", "--step=-1e-6"], "--step: expected a positive finite step"),
    (["poincare", "--mass", "-1"], "--mass: expected a fraction above -1"),
    (["margin", "--duration", "3.15"], "--duration: must exceed 3.15 s"),
    (["margin", "--duration", "nan"], "--duration:"),
    (["margin", "--duration", "4000"], "--duration: at most 3600 s"),
    (["reproduce", "--workers", "0"], "--workers: expected a positive integer"),
    (["reproduce", "--workers", "100000"], "--workers: at most 4 per usable core"),
    (["reproduce", "--out", "{tmp}/a-file"], "--out: '{tmp}/a-file' is a file"),
    (["sweep", "{spec}", "--workers", "100000"], "--workers: at most 4 per usable core"),
    (["sweep", "{spec}", "--out", "{tmp}/a-file"], "--out: '{tmp}/a-file' is a file"),
    (["sweep", "{spec}", "--scheduler", "nowhere"], "scheduler"),
    (["sweep", "{spec}", "--status", "{tmp}"], "--status: summarizes a sweep folder"),
    (["sweep", "{tmp}/a-file"], "{tmp}/a-file"),
    (["sweep", "--status", "{tmp}/none"], "{tmp}/none: no such sweep folder"),
    (["sweep-plot", "{tmp}/none"], "{tmp}/none: no such sweep folder"),
    (["animate", "{tmp}/r", "--output", "{tmp}"], "--output: '{tmp}' is a folder"),
    (["animate", "{tmp}/r", "--output", "{tmp}/a-file/w.gif"], "--output: '{tmp}/a-file' is a"),
    (["animate", "{tmp}/r"], "{tmp}/r: no saved result"),
    (["view", "{tmp}/r", "--output", "{tmp}/a-file/w.html"], "--output: '{tmp}/a-file' is a"),
    (["view", "{tmp}/r"], "{tmp}/r: no saved result"),
]


@pytest.mark.parametrize("argv, message", BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_every_bad_option_exits_2_with_one_line_before_any_work(
    argv, message, tmp_path, monkeypatch, capsys
):
    """Exit 2 and one line, ``fuzzyquad: error: `` and the option (or the file), before any
    compilation and before the command's work starts (every command's function is replaced by
    one that fails the test; animate, view and sweep --status read their input first, which
    writes nothing); nothing is written."""
    import fuzzyquad.cli as cli

    spec = str(Path(__file__).resolve().parents[1] / "examples" / "sweep-mass-push.toml")
    (tmp_path / FILE).write_text("not a folder")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli, "_compile_first", lambda quiet: pytest.fail("compiled"))
    if argv[0] not in ("animate", "view") and "--status" not in argv:  # these read first
        for name in dir(cli):
            if name.startswith("cmd_"):
                monkeypatch.setattr(cli, name, lambda args: pytest.fail("the command ran"))
    argv = [a.format(tmp=tmp_path, spec=spec) for a in argv]
    assert main(argv) == cli.EXIT_BAD_INPUT == 2
    err = capsys.readouterr().err
    assert err.startswith("fuzzyquad: error: ") and err.count("\n") == 1, err
    assert message.format(tmp=tmp_path) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [FILE]


@pytest.mark.parametrize(
    "argv", [["walk", "--duration", "abc"], ["simulate"], ["demo", "--json", "x"], ["nope"]]
)
def test_usage_errors_exit_2(argv, capsys):
    """argparse's own errors: SystemExit(2), its usage and message on stderr."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2 and "usage: fuzzyquad" in capsys.readouterr().err


# ---------------------------------------------------------------- exit codes
def _raising(exc):
    def command(args):
        raise exc

    return command


def test_an_unexpected_exception_is_an_internal_error_exit_70(monkeypatch, capsys):
    """A bug (any exception that is not one of fuzzyquad's errors) exits 70, not 1 as a failed
    run does: one line naming the exception and its message's first line, pointing to
    --debug; with --debug the traceback comes first, down to the raise."""
    import fuzzyquad.cli as cli

    monkeypatch.setattr(cli, "cmd_demo", _raising(RuntimeError("boom\nsecond line")))
    assert main(["demo"]) == cli.EXIT_INTERNAL == 70
    err = capsys.readouterr().err
    assert err == (
        "fuzzyquad: internal error in demo: RuntimeError: boom (a bug in fuzzyquad; rerun with "
        "--debug for the traceback)\n"
    )
    assert main(["--debug", "demo"]) == 70
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):\n")
    assert "raise exc" in err and "RuntimeError: boom\nsecond line\n" in err
    assert err.endswith(
        "fuzzyquad: internal error in demo: RuntimeError: boom (a bug in fuzzyquad)\n"
    )
    # an exception of a module is named with it; one while printing the outcome is caught too
    monkeypatch.setattr(cli, "cmd_demo", _raising(json.JSONDecodeError("bad", "x", 0)))
    assert main(["demo"]) == 70
    assert "json.decoder.JSONDecodeError: bad: line 1 column 1" in capsys.readouterr().err
    monkeypatch.setattr(cli, "cmd_demo", lambda args: {"x": object()})
    assert main(["demo", "--json"]) == 70
    assert "TypeError: Object of type object is not JSON serializable" in capsys.readouterr().err


@pytest.mark.parametrize(
    "exc, code",
    [
        (fq.InputError("x: bad"), 2),
        (fq.ConfigError("paper.toml: motor.R_a: must be > 0"), 2),
        (FileNotFoundError(2, "No such file or directory", "f.toml"), 2),
        (fq.AnalysisError("analyze: no fixed point"), 1),
        (fq.SimulationFailed("fell", None), 1),
        (ValueError("not one of ours"), 70),
        (ZeroDivisionError("float division by zero"), 70),
    ],
)
def test_documented_errors_keep_their_codes_and_debug_shows_their_traceback(
    exc, code, monkeypatch, capsys
):
    import fuzzyquad.cli as cli

    monkeypatch.setattr(cli, "cmd_demo", _raising(exc))
    assert main(["demo"]) == code
    plain = capsys.readouterr().err
    assert plain.count("\n") == 1 and "Traceback" not in plain
    assert main(["--debug", "demo"]) == code
    debug = capsys.readouterr().err
    assert debug.startswith("Traceback (most recent call last):\n")
    assert debug.splitlines()[-1] == plain.replace(
        "; rerun with --debug for the traceback", ""
    ).rstrip("\n")


def test_exit_codes_in_the_docstring_are_the_table():
    """The module docstring lists EXIT_CODES, each code with its meaning word for word."""
    import re

    import fuzzyquad.cli as cli

    doc = re.sub(r"\s+", " ", cli.__doc__.replace("``", "`"))
    assert sorted(cli.EXIT_CODES) == [0, 1, 2, 70, 130, 143]
    for code, meaning in cli.EXIT_CODES.items():
        assert f"* `{code}`: {meaning}." in doc, code


# ---------------------------------------------------------------- docs/cli.md
def test_cli_page_is_generated_from_the_parser():
    """docs/cli.md is cli.synopsis(): every command with every option (value, choices,
    default, help) and the exit codes. Regenerate it with python docs/cli.py."""
    import argparse

    import fuzzyquad.cli as cli

    page = Path(__file__).resolve().parents[1] / "docs" / "cli.md"
    assert page.read_text() == cli.synopsis(), "docs/cli.md is stale: python docs/cli.py"
    # what the page must hold: every option of every command, each with a help text
    parser = cli.build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sections = cli.synopsis().split("\n## ")
    for name, sub in commands.choices.items():
        section = next(s for s in sections if s.startswith(name + "\n"))
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, (name, action.dest)
            for option in action.option_strings or [action.metavar]:
                assert f"`{option}`" in section, (name, option)
    for code in cli.EXIT_CODES:
        assert f"\n| {code} | " in sections[-1]


def test_margin_of_noise_over_seeds_json(capsys, monkeypatch):
    """``fuzzyquad margin --quantity noise --seeds N --json``: one point per seed (seed,
    survived, failed, reason), the margin the asked fraction of them survive, its Wilson
    interval and the settings. A stand-in plant whose seed s fails above 0.01 (s + 1), so
    that the keys and the choice are checked, not the model (test_margins.py checks the
    search; test_margin_json the model)."""
    import importlib

    margins_module = importlib.import_module("fuzzyquad.stability.margins")

    class Run:
        def __init__(self, ok, t):
            self.ok, self.status, self.t = ok, "ok" if ok else "slipped", np.array([t])

    def fake(cfg, controller, duration, perturbations=(), seed=0):
        level = perturbations[0].level if perturbations else 0.0
        return Run(level <= 0.01 * (seed + 1), duration)

    monkeypatch.setattr(margins_module, "simulate", fake)
    argv = ["margin", "--quantity", "noise", "--seeds", "4", "--fraction", "0.75", "--json"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"margin", "quantity", "points", "monotone", "seeds", "fraction", "interval"} <= set(res)
    assert [p["seed"] for p in res["points"]] == [0, 1, 2, 3]
    assert all({"seed", "survived", "failed", "reason"} <= set(p) for p in res["points"])
    assert res["margin"] == res["points"][1]["threshold"] and res["survivors"] == 3
    assert res["quantity"] == "noise" and res["fraction"] == 0.75 and res["monotone"] is True
    assert main(["margin", "--quantity", "noise", "--seeds", "2"]) == 0  # the text form
    text = capsys.readouterr().out
    assert "seed 1: threshold" in text and "2 of 2 seeds reach it (at least 0.9 asked" in text
    assert main(["margin", "--quantity", "push", "--seeds", "4"]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert main(["margin", "--quantity", "noise", "--fraction", "0"]) == 2
    assert "--fraction" in capsys.readouterr().err
    assert main(["margin", "--quantity", "noise", "--seeds", "3", "--fraction", "1.5"]) == 2
