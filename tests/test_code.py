"""What code made a result (fuzzyquad._code, fuzzyquad._jit): the source hash, the
versions, and an edited kernel that invalidates the report cache, the sweep's case ids
and numba's compiled kernels."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import fuzzyquad as fq
from fuzzyquad import _code, _jit

PACKAGE = Path(fq.__file__).resolve().parent

# Run in a copy of the package: the report cache's key and a stored analysis, a sweep's
# case ids and a stored part, and the multibody ZMP, whose kernel (model/zmp.py) calls
# the link directions of another module (model/kinematics.py).
_SCRIPT = r"""
import json, sys
from pathlib import Path
import numpy as np
import fuzzyquad as fq
from fuzzyquad import _code, _jit
from fuzzyquad.report.reproduce import Cache, cache_key
from fuzzyquad.sweep import spec_from_dict
from fuzzyquad.sweep.run import read_rows
from fuzzyquad.model.zmp import zmp_multibody, zmp_multibody_batch_k

work = Path(sys.argv[1])
key = cache_key("run", config=fq.load_config("paper").to_dict(), controller="fuzzy", seed=0)
cache = Cache(work / "report-cache", False, lambda msg: None)
cache.json("poincare nominal", key, lambda: 1.0)
case = spec_from_dict({"duration": 1.0}).cases()[0]
parts = work / "sweep" / "parts"
parts.mkdir(parents=True, exist_ok=True)
reused = read_rows(work / "sweep", [case["case_id"]])
(parts / f"{case['case_id']}.json").write_text(json.dumps({"case_id": case["case_id"], "status": "ok"}))
robot = fq.load_robot("paper")
q = fq.model.standing_pose(robot, 1.05)
x = zmp_multibody(robot, q, np.zeros(11), np.zeros(11))
stats = zmp_multibody_batch_k.stats
print("RESULT " + json.dumps({
    "package": fq.__file__, "source": _code.source_hash(), "kernels": _code.kernel_source_hash(),
    "kernel_dir": str(_jit.kernel_cache_dir()), "cache_key": key, "report_hits": cache.hits,
    "report_misses": cache.misses, "case_id": case["case_id"], "sweep_rows_found": len(reused), "zmp": x,
    "numba_hits": sum(stats.cache_hits.values()), "numba_misses": sum(stats.cache_misses.values())}))
"""


def _run(copy: Path, work: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env.update(PYTHONPATH=str(copy), FUZZYQUAD_CACHE_DIR=str(work / "numba"))
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(work)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(
        next(x for x in out.stdout.splitlines() if x.startswith("RESULT "))[len("RESULT ") :]
    )


def test_an_edited_kernel_misses_every_cache(tmp_path):
    """Three processes on a copy of the package: the first computes and stores, the second
    (the same sources) finds everything; then one kernel of model/kinematics.py is edited
    (the link directions doubled) and the third finds nothing: a new report cache key
    (the stored analysis is computed again), a new sweep case id (its stored row is not
    found), a new folder of compiled kernels (the ZMP kernel in model/zmp.py, which calls
    the edited one, compiled again, and its value the edited code's)."""
    copy = tmp_path / "copy"
    shutil.copytree(PACKAGE, copy / "fuzzyquad", ignore=shutil.ignore_patterns("__pycache__"))
    work = tmp_path / "work"
    first = _run(copy, work)
    assert Path(first["package"]).is_relative_to(copy)
    assert (
        first["report_misses"] == 1
        and first["sweep_rows_found"] == 0
        and first["numba_misses"] >= 1
    )
    assert Path(first["kernel_dir"]).parent == work / "numba"
    same = _run(copy, work)
    assert (same["source"], same["cache_key"], same["case_id"], same["kernel_dir"]) == (
        first["source"],
        first["cache_key"],
        first["case_id"],
        first["kernel_dir"],
    )
    assert same["report_hits"] == 1 and same["report_misses"] == 0
    assert same["sweep_rows_found"] == 1
    assert same["numba_hits"] >= 1 and same["numba_misses"] == 0  # loaded, not compiled
    assert same["zmp"] == first["zmp"]

    kinematics = copy / "fuzzyquad" / "model" / "kinematics.py"
    text = kinematics.read_text()
    edited = text.replace(
        "        d[j, 0] = a * c + b * s\n", "        d[j, 0] = 2.0 * (a * c + b * s)\n"
    )
    assert edited != text
    kinematics.write_text(edited)
    after = _run(copy, work)
    assert after["source"] != first["source"] and after["kernels"] != first["kernels"]
    assert after["cache_key"] != first["cache_key"]
    assert after["report_hits"] == 0 and after["report_misses"] == 1
    assert after["case_id"] != first["case_id"] and after["sweep_rows_found"] == 0
    assert after["kernel_dir"] != first["kernel_dir"]
    assert after["numba_hits"] == 0 and after["numba_misses"] >= 1
    # the caller runs the edited callee: the ZMP of the standing pose moved
    assert abs(after["zmp"] - first["zmp"]) > 1e-3


_CALLEE = "import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return {}\n"
_CALLER = "import numba\nfrom callee import f\n\n@numba.njit(cache=True)\ndef g(x):\n    return f(x) + 1\n"


def test_numba_alone_runs_a_stale_callee(tmp_path):
    """Why the kernels' folder is named by the sources: numba's own cache checks only the
    file a function is defined in, so a caller cached before its callee (in another file)
    was edited still runs the old callee. Two plain modules, no fuzzyquad. (Should a numba
    release track callees, this fails and says so: the reason for the named folder is gone,
    and the package's own guarantee is the test above.)"""
    (tmp_path / "callee.py").write_text(_CALLEE.format("x * 2"))
    (tmp_path / "caller.py").write_text(_CALLER)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_DISABLE_JIT", None)

    def g_of_1():
        out = subprocess.run(
            [sys.executable, "-c", "from caller import g; print(g(1))"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert out.returncode == 0, out.stderr[-2000:]
        return int(out.stdout.split()[-1])

    assert g_of_1() == 3
    (tmp_path / "callee.py").write_text(_CALLEE.format("x * 10"))
    assert g_of_1() == 3  # stale: the edited callee would give 11


def test_the_source_hash_covers_every_source_file():
    """Every .py and preset file of the package enters the hash; the kernels' hash leaves
    out exactly the layers above the simulation (which no kernel imports) and the presets
    (data, which reach the kernels only as arguments)."""
    every = _code._files(None)
    names = {p.relative_to(PACKAGE).as_posix() for p in every}
    assert {
        "sim/loop.py",
        "model/kinematics.py",
        "presets/paper.toml",
        "cli.py",
        "report/reproduce.py",
    } <= names
    kernels = {p.relative_to(PACKAGE).as_posix() for p in _code._files(_code.KERNEL_LAYERS)}
    assert {n.split("/")[0] for n in names - kernels} == {"stability", "report", "sweep", "presets"}
    assert len(_code.source_hash()) == 64 and _code.source_hash() != _code.kernel_source_hash()


def test_versions_are_those_installed():
    import numba
    import numpy as np

    v = _code.versions()
    assert v["numpy"] == np.__version__ and v["numba"] == numba.__version__
    assert v["fuzzyquad"] == fq.__version__
    assert set(_code.code_identity()) == {"source", "versions"}


def test_the_kernel_folder_follows_the_environment(tmp_path, monkeypatch):
    """FUZZYQUAD_CACHE_DIR before NUMBA_CACHE_DIR before the user's cache folder; the
    folder is named by the kernels' hash and the numba release."""
    name = _jit._folder_name()
    assert name.startswith(_code.kernel_source_hash()[:16])
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    monkeypatch.delenv(_jit.CACHE_VARIABLE, raising=False)
    assert _jit.kernel_cache_dir.__wrapped__() == tmp_path / "numba" / name
    monkeypatch.setenv(_jit.CACHE_VARIABLE, str(tmp_path / "mine"))
    assert _jit.kernel_cache_dir.__wrapped__() == tmp_path / "mine" / name
    monkeypatch.delenv(_jit.CACHE_VARIABLE)
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert (
            _jit.kernel_cache_dir.__wrapped__() == tmp_path / "xdg" / "fuzzyquad" / "numba" / name
        )


def test_an_unwritable_cache_folder_falls_back_to_the_temporary_folder(tmp_path, monkeypatch):
    """A base folder that cannot be written (simulated: root can write a read-only one)
    gives the temporary folder's, with the same name."""
    locked = tmp_path / "locked"
    usable = _jit._usable
    monkeypatch.setattr(
        _jit, "_usable", lambda folder: not folder.is_relative_to(locked) and usable(folder)
    )
    monkeypatch.setenv(_jit.CACHE_VARIABLE, str(locked))
    folder = _jit.kernel_cache_dir.__wrapped__()
    assert not folder.is_relative_to(locked) and folder.name == _jit._folder_name()
    assert folder.parent.name.startswith("fuzzyquad-numba-") and (folder / _jit._MARKER).exists()


def test_old_kernel_folders_are_pruned(tmp_path):
    """A new folder removes the siblings unused for KEEP_DAYS days, and no other folder."""
    old, recent, foreign = tmp_path / "old", tmp_path / "recent", tmp_path / "not-ours"
    for folder in (old, recent, foreign):
        folder.mkdir()
    for folder in (old, recent):
        (folder / _jit._MARKER).touch()
    stale = os.stat(old / _jit._MARKER).st_mtime - (_jit.KEEP_DAYS + 1) * 86400
    os.utime(old / _jit._MARKER, (stale, stale))
    _jit._prune(tmp_path, "current")
    assert not old.exists() and recent.exists() and foreign.exists()


def test_package_kernels_only_change_numba_for_themselves():
    """numba's global cache setting is restored after each decoration: other libraries'
    kernels cache where they would without fuzzyquad."""
    import numba

    assert numba.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", "")
    from fuzzyquad.sim.loop import run_segment_k

    assert Path(run_segment_k.stats.cache_path).parent == _jit.kernel_cache_dir()


def test_bounds_checked_kernels_have_a_folder_of_their_own(monkeypatch):
    """numba's cache index does not record NUMBA_BOUNDSCHECK, so checked and unchecked
    machine code must not share a folder."""
    from numba.core import config

    monkeypatch.setattr(config, "BOUNDSCHECK", 1)
    checked = _jit._folder_name()
    monkeypatch.setattr(config, "BOUNDSCHECK", None)
    assert checked == _jit._folder_name() + "-boundscheck"
