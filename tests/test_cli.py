"""The command line: the demo's numbers and JSON, export, errors."""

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
    """The README's main job: both controllers, 20 s, the results (npz + json), a summary
    and the figures, all prefixed by the scenario; no CSV by default; under 30 MB
    (measured 21 MB: the recorded arrays only, the derived ones are recomputed on loading)."""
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
    """The margins of fixed-gain backstepping, bracketed by bisection: mass +540.0% / +541.0%
    (foot lifted at 7.721 s), push 285.2 / 289.1 N m (slipped at 3.024 s), noise 0.0078 /
    0.0117 (control failed at 3.092 s), measured.

    Asserted exactly: a bisection on [0, bound] only halves intervals, so every point it
    tries is bound * k / 2**n, a binary fraction computed without round-off, and the runs are
    deterministic. The only way these numbers move is a trial whose verdict changes, which
    moves a bracket end by at least the final bracket's width (0.0098, 3.9 N m, 0.0039):
    the change this test is here to see."""
    assert main(["margin", "--json", "--controller", "backstepping"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["controller"] == "backstepping" and res["config"] == "paper"
    got = {
        kind: (res[kind]["survived"], res[kind]["failed"], res[kind]["reason"])
        for kind in ("mass", "push", "noise")
    }
    assert got == {
        "mass": (10.0 * 553 / 1024, 10.0 * 554 / 1024, "foot_lifted at t = 7.721 s"),
        "push": (1000.0 * 73 / 256, 1000.0 * 74 / 256, "slipped at t = 3.024 s"),
        "noise": (0.5 * 1 / 64, 0.5 * 3 / 128, "control_failed at t = 3.092 s"),
    }
    for kind in ("mass", "push", "noise"):  # each bracket within its search's tolerance
        m = res[kind]
        assert m["failed"] - m["survived"] <= m["tolerance"] and not m["bound_reached"]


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


def test_simulate_out_lists_every_file_it_writes(tmp_path, capsys):
    """simulate --out writes the result (npz + json) and the summary, and names all three."""
    out = tmp_path / "o"
    assert main(["simulate", "nominal", "--duration", "0.5", "--out", str(out), "--json"]) == 0
    written = json.loads(capsys.readouterr().out)["written"]
    assert (
        sorted(Path(w).name for w in written)
        == sorted(p.name for p in out.iterdir())
        == ["nominal_fuzzy.json", "nominal_fuzzy.npz", "nominal_fuzzy_summary.json"]
    )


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
