"""The report (fuzzyquad.report): reproduce --quick end to end, its cache, the figures,
the animation, and the pages in a real headless browser."""

from __future__ import annotations

import html
import json

import pytest
from conftest import require_module, require_program

import fuzzyquad as fq
from fuzzyquad.report.reproduce import reproduce


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """``fuzzyquad reproduce --quick --json`` through the command line's main(), in this
    process; the value reproduce() returned to it is kept for the tests (the same run)."""
    import contextlib
    import io

    import fuzzyquad.report.reproduce as module
    from fuzzyquad import cli

    out = tmp_path_factory.mktemp("report")
    returned, real = [], module.reproduce

    def spy(*args, **kwargs):
        returned.append(real(*args, **kwargs))
        return returned[-1]

    stdout = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout):
        mp.setattr(module, "reproduce", spy)
        code = cli.main(["reproduce", "--out", str(out), "--quick", "--json"])
    assert len(returned) == 1, f"exit code {code}"
    return out, returned[0], code, json.loads(stdout.getvalue())


def test_reproduce_exits_0_with_failing_runs_and_lists_them(report):
    """The documented behaviour (cli's docstring, docs/cli.md): runs that end with a failure
    status are results of the study, listed, and the command exits 0. Measured: of the quick
    report's 18 runs, the four at 8% sensor noise (noise-8, baseline-noise-8, each with both
    controllers) end foot_lifted (a landed foot that bounces and does not come back within
    5 ms, at 0.867 s, after hundreds of slides; on the bilateral ground they were slipped
    at 40 ms), the other 14 are ok."""
    out, res, code, printed = report
    failing = {k: s["status"] for k, s in res["scenarios"].items() if s["status"] != "ok"}
    assert code == 0
    assert failing == {
        f"paper/{name}/{controller}": "foot_lifted"
        for name in ("noise-8", "baseline-noise-8")
        for controller in ("fuzzy", "backstepping")
    }
    assert sorted(printed["failed_runs"]) == sorted(failing)
    assert printed["scenarios"] == len(res["scenarios"]) == 18
    assert printed["index"] == f"{out}/index.html" and printed["figures"] == len(res["figures"])


def test_report_files_and_figures(report):
    out, res, *_ = report
    for name in ("index.html", "results.json", "results.csv", "log.txt"):
        assert (out / name).stat().st_size > 0
    expected = {
        "fig01_robot",
        "fig02_robot_phases",
        "fig03_foot_path",
        "fig04_block_diagram",
        "fig05_memberships",
        "fig06_gains",
        "fig07_tracking",
        "fig08a_com",
        "fig08b_feet",
        "fig09_angular_velocities",
        "fig11_phase_planes",
        "fig12_eigenvalues",
        "fig13_zmp_mass40",
        "fig14_eigenvalues_mass42",
        "fig15_zmp_push200",
        "fig16_eigenvalues_push210",
        "fig18_noise",
        "fig19_baseline",
    }
    assert expected <= set(res["figures"])
    for f in res["figures"].values():
        assert (out / f["file"]).stat().st_size > 10_000  # a drawn PNG, not an empty canvas
    assert {"fig10_walk", "fig17_failure"} <= set(res["animations"])
    assert (
        res["animations"]["fig17_failure"]["status"] != "ok"
    )  # Fig 17's analogue is a failing run
    assert len(res["viewers"]) == 18 and all(
        (out / v).stat().st_size > 0 for v in res["viewers"].values()
    )
    total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    assert total < 50e6  # the bound for the full report; quick measured 7.5 MB
    page = (out / "index.html").read_text()
    assert "http://" not in page and "https://" not in page  # nothing from the network


def test_figs_1_and_4_in_the_report_draw_the_paper_preset(report):
    """The report's schematics carry their drawing data (as the docs' do), equal to a fresh
    drawing of the `paper` preset; the page shows them first and fourth, as the paper."""
    import matplotlib.pyplot as plt

    from fuzzyquad.report import schematics as sc

    out, res, *_ = report
    for name, draw in (
        ("fig01_robot", sc.plot_robot_schematic),
        ("fig04_block_diagram", sc.plot_block_diagram),
    ):
        stored = sc.read_drawing_data(out / res["figures"][name]["file"])
        fig = draw("paper")
        assert stored["elements"] == sc.drawing_data(fig), name
        plt.close(fig)
    names = list(res["figures"])
    assert names[0] == "fig01_robot" and names[3] == "fig04_block_diagram"
    stored = json.loads((out / "results.json").read_text())
    assert stored["figures"]["fig01_robot"] == res["figures"]["fig01_robot"]
    page = (out / "index.html").read_text()
    assert page.index("fig01_robot.png") < page.index("fig02_robot_phases.png")


def test_numbers_in_the_page_equal_results_json_and_a_fresh_computation(report):
    out, *_ = report
    stored = json.loads((out / "results.json").read_text())
    page = (out / "index.html").read_text()
    for key, s in stored["scenarios"].items():  # each scenario's row, cell by cell
        cells = (
            s["preset"],
            s["scenario"],
            s["controller"],
            s["paper_outcome"] or "-",
            s["status"],
            f"{s['ended_s']:.3f}",
        )
        row = "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells)
        assert row in page, key
        assert f"<td>{s['max_tracking_error_rad']:.3g}</td>" in page, key
    p = stored["poincare"]["paper/fuzzy/mass+0"]
    assert f"{p['spectral_radius']:.6f}" in page
    # results.json against a fresh computation, outside the cache
    fresh = fq.run_scenario("mass-40", "fuzzy", 4.0).summary()
    assert (
        stored["scenarios"]["paper/mass-40/fuzzy"]["max_tracking_error_rad"]
        == fresh["max_tracking_error_rad"]
    )
    assert stored["scenarios"]["paper/mass-40/fuzzy"]["status"] == fresh["status"]
    P = fq.stability.StrideMap("paper", "fuzzy")
    an = fq.stability.analyze(P, P.initial_guess())
    assert p["spectral_radius"] == pytest.approx(an.spectral_radius, abs=1e-12)


def test_results_record_the_code_that_made_them(report):
    """results.json names the package's source hash and the releases it ran with, those of
    this process (the report was made in it)."""
    import numba
    import numpy as np

    from fuzzyquad import _code

    out, *_ = report
    code = json.loads((out / "results.json").read_text())["code"]
    assert code["source"] == _code.source_hash()
    assert (
        code["versions"]["numba"] == numba.__version__
        and code["versions"]["numpy"] == np.__version__
    )
    assert code["versions"]["python"] and code["versions"]["fuzzyquad"] == fq.__version__


def test_rerun_reuses_and_a_corrupt_or_foreign_cache_is_recomputed(report):
    out, res, *_ = report
    again = reproduce(out, quick=True, quiet=True)
    assert again["cache"] == {
        "reused": res["cache"]["computed"] + res["cache"]["reused"],
        "computed": 0,
    }
    assert again["scenarios"] == res["scenarios"] and again["poincare"] == res["poincare"]
    # the same numbers and runs: the drawn files are reused, not drawn again
    assert "reused the figures, viewers and animations" in (out / "log.txt").read_text()
    for part in ("figures", "viewers", "animations"):
        assert again[part] == res[part]
    # a file that is not as it was written is drawn again, with the same bytes
    png = out / res["figures"]["fig05_memberships"]["file"]
    drawn = png.read_bytes()
    png.write_bytes(drawn[:-1])
    cache = out / "cache"
    runs = sorted(cache.glob("run-*.npz"))
    runs[0].write_bytes(runs[0].read_bytes()[:100])  # truncated
    header = runs[1].with_suffix(".json")
    doc = json.loads(header.read_text())
    doc["meta"]["cache_key"] = "0" * 20  # foreign
    header.write_text(json.dumps(doc))
    # JSON of another shape (it raised AttributeError) and bytes that are not UTF-8: recomputed
    # too (two Poincare analyses, which the two workers compute side by side)
    analyses = sorted(cache.glob("poincare-*.json"))
    assert len(analyses) >= 2
    analyses[0].write_text("[1, 2]")
    analyses[1].write_bytes(b"\xff\xfe")
    third = reproduce(out, quick=True, quiet=True)
    assert third["cache"]["computed"] == 4
    assert third["scenarios"] == res["scenarios"] and third["poincare"] == res["poincare"]
    log = (out / "log.txt").read_text()
    assert "unreadable" in log and "foreign key" in log and "not a cache entry" in log
    assert "missing or changed, drawing the figures again" in log and png.read_bytes() == drawn


def test_animation_frames(tmp_path):
    from PIL import Image

    from fuzzyquad.report.animation import animate, frame_indices

    r = fq.simulate(
        "paper", "fuzzy", 1.0, (fq.TorquePulse(0.5, 0.2, 3000.0),)
    )  # fails: the last frame red
    assert not r.ok
    files = animate(r, tmp_path / "walk.gif", fps=20.0, mp4=False)
    assert files == [tmp_path / "walk.gif"]
    with Image.open(files[0]) as im:
        assert im.n_frames == len(frame_indices(r, 20.0))


def test_animation_mp4(tmp_path):
    """With ffmpeg (Debian's package; .ci/run installs it) the same frames as an MP4 too."""
    import subprocess

    from fuzzyquad.report.animation import animate, frame_indices

    require_program("ffmpeg", install="apt-get install ffmpeg")
    ffprobe = require_program("ffprobe", install="apt-get install ffmpeg")
    r = fq.simulate("paper", "fuzzy", 0.5)
    files = animate(r, tmp_path / "walk.gif", fps=20.0)
    assert files == [tmp_path / "walk.gif", tmp_path / "walk.mp4"]
    probe = subprocess.run(
        [
            ffprobe,
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=nb_read_frames",
            "-of",
            "csv=p=0",
            str(files[1]),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert int(probe.stdout.strip()) == len(frame_indices(r, 20.0))


def _browser():
    """Playwright driving Debian's chromium; missing: a failure under CI=true, else a skip."""
    chromium = require_program("chromium", "chromium-browser", install="apt-get install chromium")
    sync_api = require_module(
        "playwright.sync_api", "playwright, in the test extra: pip install -e '.[test]'"
    )
    return sync_api.sync_playwright, chromium


def test_pages_in_a_headless_browser(report, tmp_path):
    sync_playwright, chromium = _browser()
    out, res, *_ = report
    r = fq.load_result(sorted((out / "cache").glob("run-*.json"))[0])
    from fuzzyquad.report.viewer import write_viewer

    viewer = write_viewer(r, tmp_path / "viewer.html")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1100, "height": 900})
        errors, requests = [], []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda q: requests.append(q.url))
        page.goto((out / "index.html").as_uri())
        page.wait_for_load_state("load")
        sizes = page.eval_on_selector_all(
            "img", "els => els.map(e => [e.complete, e.naturalWidth, e.naturalHeight])"
        )
        assert len(sizes) == len(res["figures"]) + len(res["animations"])
        assert all(c and w > 100 and h > 100 for c, w, h in sizes)
        page.goto(viewer.as_uri())
        first = page.screenshot()
        page.eval_on_selector(
            "#slider", "el => { el.value = el.max; el.dispatchEvent(new Event('input')); }"
        )
        last = page.screenshot()
        assert first != last  # the slider moved the robot
        assert "t = 0.000 s" not in page.inner_text("#info")
        browser.close()
    assert errors == []
    assert all(u.startswith("file://") for u in requests), requests
