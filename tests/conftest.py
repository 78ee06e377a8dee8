"""Shared fixtures: the paper robot, seeded random states; optional components."""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import fuzzyquad as fq

#: The command line's first run on an empty cache, with numba's compile events recorded in
#: its main process: it prints ``COMPILED {"code": exit code, "names": [kernels]}``.
COLD_SCRIPT = """
import json, sys
from numba.core import event
from fuzzyquad import cli
with event.install_recorder("numba:compile") as rec:
    code = cli.main(["simulate", "nominal", "--duration", "0.1", "--json"])
names = [ev.data["dispatcher"].py_func.__qualname__ for _, ev in rec.buffer
         if ev.is_start and ev.data["dispatcher"].py_func.__module__.startswith("fuzzyquad")]
print("COMPILED " + json.dumps({"code": code, "names": names}))
"""

#: What :data:`COLD_SCRIPT` gave when this session started on an empty kernel cache
#: (``subprocess.CompletedProcess``); ``None`` when the cache held the loop.
COLD_RUN = None


def cold_command_line(env: dict) -> subprocess.CompletedProcess:
    """:data:`COLD_SCRIPT` in a new process with environment ``env``."""
    return subprocess.run(
        [sys.executable, "-c", COLD_SCRIPT], capture_output=True, text=True, env=env, timeout=900
    )


def pytest_sessionstart(session):
    """Compile the loop's kernels first (about 45 s on an empty cache instead of 60-70 s
    in the first test that walks; nothing when the cache holds them).

    On an empty cache they are compiled the way a user's first command does it, by the
    command line in a new process (in two processes where the machine has two cores), and
    what it printed is kept for ``test_compilation.py``'s cold test, which otherwise
    runs the same command on a cache of its own.
    """
    global COLD_RUN
    from fuzzyquad.sim import compilation

    if compilation.loop_is_cached() or not sys.platform.startswith("linux"):
        fq.precompile()
        return
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    COLD_RUN = cold_command_line(env)


#: The generated pages rendered in a process of their own while the suite runs: the suite
#: runs on one core, and a 2-core machine has another. Started after collection when their
#: test is selected (and two cores are usable), one after the other in one process held
#: to one core (a page's own worker pool then has one worker); ``{name: (process, output
#: file)}``.
BACKGROUND_PAGES: dict = {}
#: The tests whose page renders in the background, and the page's name, in render order.
_BACKGROUND_TESTS = {
    "test_stability_page_is_up_to_date": "stability",
    "test_scenarios_page_is_up_to_date": "scenarios",
}
_RENDER_SCRIPT = """
import importlib.util, os, sys
os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
for script, target in zip(sys.argv[1::2], sys.argv[2::2]):
    spec = importlib.util.spec_from_file_location("page", script)
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    with open(target + ".part", "w") as out:
        out.write(page.render(with_figures=False))
    os.replace(target + ".part", target)  # whole, or not there
"""


def pytest_collection_modifyitems(session, config, items):
    import tempfile
    from pathlib import Path

    from fuzzyquad._cores import usable_cores

    if usable_cores() < 2 or not hasattr(os, "sched_setaffinity"):
        return
    # their tests last, so that the suite waits for the background as little as it can
    items.sort(key=lambda item: item.name in _BACKGROUND_TESTS)
    docs = Path(__file__).resolve().parents[1] / "docs"
    selected = {_BACKGROUND_TESTS[i.name] for i in items if i.name in _BACKGROUND_TESTS}
    names = [name for name in _BACKGROUND_TESTS.values() if name in selected]
    if not names:
        return
    folder = Path(tempfile.mkdtemp(prefix="fuzzyquad-page-"))
    args = []
    for name in names:
        args += [str(docs / f"{name}.py"), str(folder / f"{name}.md")]
    process = subprocess.Popen(
        [sys.executable, "-c", _RENDER_SCRIPT, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    for name in names:
        BACKGROUND_PAGES[name] = (process, folder / f"{name}.md")


def background_page(name: str) -> str | None:
    """The page ``name`` rendered in the background (waiting for it), or None when it was
    not started; a render that failed is this test's failure, with its stderr."""
    import time

    if name not in BACKGROUND_PAGES:
        return None
    process, out = BACKGROUND_PAGES.pop(name)
    deadline = time.monotonic() + 900
    while not out.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    if not out.exists():
        if process.poll() is None:
            process.kill()
        _, err = process.communicate()
        raise AssertionError(f"rendering docs/{name}.py failed:\n{(err or '')[-3000:]}")
    text = out.read_text()
    if not any(p is process for p, _ in BACKGROUND_PAGES.values()):  # its last page
        process.communicate()
        shutil.rmtree(out.parent, ignore_errors=True)
    return text


def pytest_sessionfinish(session, exitstatus):
    for process, out in BACKGROUND_PAGES.values():  # selected but not reached (-x, Ctrl-C)
        process.kill()
        process.wait()
        shutil.rmtree(out.parent, ignore_errors=True)
    BACKGROUND_PAGES.clear()


@pytest.fixture(scope="session")
def robot():
    return fq.load_robot("paper")


@pytest.fixture(scope="session")
def literal_robot():
    return fq.load_robot("paper-literal")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_state(robot, rng, *, spread=0.3, speed=1.0):
    """A bent-knee pose near standing, perturbed, with random velocities."""
    q = fq.model.standing_pose(robot, 1.0, foot_offsets=(0.05, -0.05, 0.1, -0.1))
    q = q + spread * rng.uniform(-1, 1, size=11)
    qd = speed * rng.normal(size=11)
    return q, qd


def null_space(J):
    """Orthonormal basis of the null space of J (SVD)."""
    if J.size == 0:
        return np.eye(J.shape[1])
    _, s, vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-12 * s.max()))
    return vt[rank:].T


def missing(what: str) -> None:
    """A test's component is missing: a failure under ``CI=true`` (CI installs everything the
    tests use), a skip naming how to install it elsewhere."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"missing under CI=true: {what}")
    pytest.skip(what, allow_module_level=True)


def require_module(name: str, install: str = "the test extra: pip install -e '.[test]'"):
    """Import ``name`` (a test dependency) or report it as :func:`missing`."""
    try:
        return importlib.import_module(name)
    except ImportError:
        missing(f"needs the module {name} ({install})")


def require_program(*names: str, install: str) -> str:
    """The path of the first of ``names`` on PATH, or report it as :func:`missing`."""
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    missing(f"needs {' or '.join(names)} ({install})")
